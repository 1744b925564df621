use prism_cli::run_log::{self, OdometrySource};
use prism_io::LogKind;
use prism_topomap::Config;
use prism_topomap::odometry_noise::NoiseLevel;
use prism_topomap::place::{PlaceRecognizer, ScanContext};

fn main() {
    let path = std::path::PathBuf::from(std::env::args().nth(1).unwrap());
    let loaded = run_log::load(
        &path,
        OdometrySource {
            kind: LogKind::Corrected,
            noise: NoiseLevel::Zero,
            seed: 0,
        },
    )
    .unwrap();
    let reference = loaded.reference.unwrap();
    let mut odometer = vec![0.0; reference.len()];
    for k in 1..reference.len() {
        odometer[k] = odometer[k - 1] + reference[k].distance_to(&reference[k - 1]);
    }
    let config = Config::default();
    let sc = ScanContext::new(&config.place_recognition);
    let variant = std::env::args().nth(2).unwrap_or_default();
    let descriptors: Vec<Vec<f32>> = loaded
        .frames
        .iter()
        .map(|f| describe(&variant, &sc, &f.range))
        .collect();
    let stride = 3;
    let (mut queries, mut hits1, mut hits5) = (0, 0, 0);
    for f in 0..reference.len() {
        let db: Vec<usize> = (0..f)
            .step_by(stride)
            .take_while(|k| odometer[f] - odometer[*k] >= 10.0)
            .collect();
        let has_near = db
            .iter()
            .any(|k| reference[*k].distance_to(&reference[f]) <= 3.0);
        if !has_near {
            continue;
        }
        queries += 1;
        let mut scored: Vec<(f32, usize)> = db
            .iter()
            .map(|k| {
                (
                    descriptors[*k]
                        .iter()
                        .zip(&descriptors[f])
                        .map(|(a, b)| (a - b) * (a - b))
                        .sum(),
                    *k,
                )
            })
            .collect();
        scored.sort_by(|a, b| a.0.total_cmp(&b.0));
        if scored
            .iter()
            .take(1)
            .any(|(_, k)| reference[*k].distance_to(&reference[f]) <= 3.0)
        {
            hits1 += 1;
        }
        if scored
            .iter()
            .take(5)
            .any(|(_, k)| reference[*k].distance_to(&reference[f]) <= 3.0)
        {
            hits5 += 1;
        }
    }
    println!(
        "queries {queries}: recall@1 {:.3}, recall@5 {:.3}",
        hits1 as f64 / queries as f64,
        hits5 as f64 / queries as f64
    );
}

fn ranges(range: &prism_topomap::RangeData) -> Vec<f32> {
    match range {
        prism_topomap::RangeData::Scan(s) => s
            .ranges
            .iter()
            .map(|r| {
                if r.is_finite() && *r > 0.0 && *r < 15.0 {
                    *r
                } else {
                    15.0
                }
            })
            .collect(),
        _ => vec![],
    }
}

fn normalize(mut v: Vec<f32>) -> Vec<f32> {
    let n = v.iter().map(|x| x * x).sum::<f32>().sqrt();
    if n > 0.0 {
        v.iter_mut().for_each(|x| *x /= n);
    }
    v
}

fn describe(variant: &str, sc: &ScanContext, range: &prism_topomap::RangeData) -> Vec<f32> {
    let r = ranges(range);
    match variant {
        "scan" => {
            // min range over 36 sectors of 5°, as a profile
            let bins = 36;
            let per = r.len().div_ceil(bins);
            normalize(
                r.chunks(per)
                    .map(|c| c.iter().copied().fold(15.0f32, f32::min))
                    .collect(),
            )
        }
        "hist" => {
            let mut h = vec![0f32; 30];
            for x in &r {
                h[((x / 15.0) * 29.0) as usize] += 1.0;
            }
            normalize(h)
        }
        "combo" => {
            let mut a = sc.describe(range, &[]);
            let bins = 36;
            let per = r.len().div_ceil(bins);
            let prof = normalize(
                r.chunks(per)
                    .map(|c| c.iter().copied().fold(15.0f32, f32::min))
                    .collect(),
            );
            a.extend(prof);
            normalize(a)
        }
        "sorted" => {
            let mut s = r.clone();
            s.sort_by(f32::total_cmp);
            let n = s.len();
            normalize((0..32).map(|k| s[k * n / 32]).collect())
        }
        _ => sc.describe(range, &[]),
    }
}
