use prism_cli::run_log::{self, OdometrySource};
use prism_io::LogKind;
use prism_topomap::odometry_noise::NoiseLevel;
use prism_topomap::pose::wrap_angle;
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
    let mut mapper = Mapper::new(Config::default());
    let mut previous = (0.0, 0.0);
    for (f, frame) in loaded.frames.iter().enumerate() {
        let report = mapper.update(frame).unwrap();
        let Some(location) = report.location else {
            continue;
        };
        let truth = mapper
            .map()
            .location(location)
            .unwrap()
            .truth
            .unwrap()
            .between(&reference[f]);
        let error = (
            truth.distance_to(&report.location_from_base),
            wrap_angle(truth.theta - report.location_from_base.theta).to_degrees(),
        );
        if (error.1 - previous.1).abs() > 4.0 || (error.0 - previous.0).abs() > 0.4 {
            println!(
                "frame {f} loc {location}: error {:.2} m {:.1}° (was {:.2} m {:.1}°) events {:?}",
                error.0, error.1, previous.0, previous.1, report.events
            );
        }
        previous = error;
    }
}
