//! The scan matcher on real laser scans of real buildings: known transforms are recovered
//! and pairs from different places are rejected.

mod common;

use prism_io::{CarmenLog, LogKind};
use prism_topomap::config::{Config, GridConfig};
use prism_topomap::matching::ScanMatcher;
use prism_topomap::odometry_noise::{NoiseLevel, OdometryNoiser};
use prism_topomap::{Frame, LocalGrid, Pose2};

fn frames(name: &str) -> Option<Vec<Frame>> {
    let path = common::carmen_log(name)?;
    let log = CarmenLog::read(&path).expect("log reads");
    Some(log.frames(LogKind::Corrected, &mut OdometryNoiser::new(NoiseLevel::Zero, 0)))
}

fn grid(frame: &Frame, config: &GridConfig) -> LocalGrid {
    LocalGrid::from_range(&frame.range, config)
}

/// Pairs `(i, j)` whose reference poses are between `min` and `max` metres apart.
fn pairs(frames: &[Frame], min: f64, max: f64, stride: usize) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    for i in (0..frames.len()).step_by(stride) {
        for j in i + 1..frames.len().min(i + 60) {
            let d = frames[i].truth.unwrap().distance_to(&frames[j].truth.unwrap());
            if d >= min && d <= max {
                out.push((i, j));
                break;
            }
        }
    }
    out
}

#[test]
fn orb_recovers_reference_transforms_of_real_scan_pairs() {
    let Some(frames) = frames("freiburg-079-corrected.log.gz") else { return };
    let config = Config::default();
    let matcher = ScanMatcher::new(config.scan_matching.clone());
    let pairs = pairs(&frames, 1.0, 3.0, 97);
    let (mut correct, mut accepted_wrong, mut tried) = (0, 0, 0);
    for (i, j) in &pairs {
        let (location, robot) = (&frames[*i], &frames[*j]);
        let truth = location.truth.unwrap().between(&robot.truth.unwrap());
        tried += 1;
        let alignment = match matcher.align(&grid(robot, &config.grid), &grid(location, &config.grid)) {
            Ok(alignment) => alignment,
            Err(failure) => {
                eprintln!("pair {i}-{j}: failed {failure:?}");
                continue;
            }
        };
        let error = alignment.candidate_from_reference.distance_to(&truth);
        let angle = prism_topomap::pose::wrap_angle(alignment.candidate_from_reference.theta - truth.theta).abs();
        if error < 0.1 && angle < 1f64.to_radians() {
            correct += 1;
        } else if error > 0.5 {
            accepted_wrong += 1;
        }
        eprintln!("pair {i}-{j}: error {error:.3} m {:.2}° score {:.2} inliers {}", angle.to_degrees(), alignment.score, alignment.inliers);
    }
    eprintln!("{correct}/{tried} within 0.1 m / 1°, {accepted_wrong} accepted wrong");
    assert_eq!(accepted_wrong, 0);
    assert!(correct as f64 >= 0.8 * tried as f64, "{correct}/{tried}");
}

#[test]
fn corner_matcher_corrects_an_odometry_guess() {
    let Some(frames) = frames("intel-corrected.log.gz") else { return };
    let config = Config::default();
    let matcher = ScanMatcher::new(config.scan_matching_along_edge.clone());
    let pairs = pairs(&frames, 0.5, 2.0, 23);
    let (mut correct, mut tried) = (0, 0);
    for (k, (i, j)) in pairs.iter().enumerate() {
        let (location, robot) = (&frames[*i], &frames[*j]);
        let truth = location.truth.unwrap().between(&robot.truth.unwrap());
        // A guess off by up to 0.4 m and 4°.
        let sign = if k % 2 == 0 { 1.0 } else { -1.0 };
        let guess = truth * Pose2::new(0.3 * sign, -0.25 * sign, 0.07 * sign);
        let location_grid = grid(location, &config.grid);
        let features = matcher.features(&location_grid);
        tried += 1;
        let Ok(alignment) = matcher.align_with_guess(&grid(robot, &config.grid), &location_grid, &features, guess) else {
            continue;
        };
        let error = alignment.candidate_from_reference.distance_to(&truth);
        let angle = prism_topomap::pose::wrap_angle(alignment.candidate_from_reference.theta - truth.theta).abs();
        eprintln!("pair {i}-{j}: error {error:.3} m {:.2}° score {:.2} inliers {}", angle.to_degrees(), alignment.score, alignment.inliers);
        if error < 0.1 && angle < 1f64.to_radians() {
            correct += 1;
        }
    }
    eprintln!("{correct}/{tried} within 0.1 m / 1°");
    assert!(correct as f64 >= 0.8 * tried as f64, "{correct}/{tried}");
}
