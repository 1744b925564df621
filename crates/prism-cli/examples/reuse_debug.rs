use prism_cli::run_log::{self, OdometrySource};
use prism_io::LogKind;
use prism_topomap::odometry_noise::NoiseLevel;
use prism_topomap::{Config, Mapper};

fn main() {
    let path = std::path::PathBuf::from(std::env::args().nth(1).unwrap());
    let loaded = run_log::load(
        &path,
        OdometrySource {
            kind: LogKind::Corrected,
            noise: NoiseLevel::Large,
            seed: 0,
        },
    )
    .unwrap();
    let reference = loaded.reference.unwrap();
    let mut odometer = vec![0.0; reference.len()];
    for k in 1..reference.len() {
        odometer[k] = odometer[k - 1] + reference[k].distance_to(&reference[k - 1]);
    }
    let mut mapper = Mapper::new(Config::default());
    let (mut revisits, mut reused, mut old_retrieved, mut old_matched, mut old_exists) =
        (0, 0, 0, 0, 0);
    for (f, frame) in loaded.frames.iter().enumerate() {
        let report = mapper.update(frame).unwrap();
        let is_revisit = (0..f)
            .take_while(|k| odometer[f] - odometer[*k] >= 10.0)
            .any(|k| reference[k].distance_to(&reference[f]) <= 1.0);
        if !is_revisit {
            continue;
        }
        revisits += 1;
        let map = mapper.map();
        let old = |id: usize| {
            let c = map.location(id).unwrap().created_at_frame as usize;
            odometer[f] - odometer[c] >= 10.0
        };
        let near_old = |id: usize| {
            old(id)
                && map
                    .location(id)
                    .unwrap()
                    .truth
                    .unwrap()
                    .distance_to(&reference[f])
                    <= 3.0
        };
        if report.location.is_some_and(old) {
            reused += 1;
        }
        if (0..map.len()).any(near_old) {
            old_exists += 1;
        }
        if let Some(l) = mapper.last_localization() {
            if l.retrieved.iter().any(|id| near_old(*id)) {
                old_retrieved += 1;
            }
            if l.matched.iter().any(|c| near_old(c.location)) {
                old_matched += 1;
            }
        }
    }
    println!(
        "revisits {revisits}, reused {reused}, old location within 3 m exists {old_exists}, retrieved {old_retrieved}, matched {old_matched}"
    );
}
