//! The scan matcher on real laser scans of real buildings: reference transforms of nearby
//! scan pairs are recovered, and pairs from different places are rejected.

mod common;

use prism_io::{CarmenLog, LogKind};
use prism_topomap::clock::ClockConfig;
use prism_topomap::config::Config;
use prism_topomap::matching::{Alignment, ScanMatcher};
use prism_topomap::odometry_noise::{NoiseLevel, OdometryNoiser};
use prism_topomap::pose::wrap_angle;
use prism_topomap::{Frame, LocalGrid, Pose2};
use std::path::Path;

fn frames(path: &Path) -> Vec<Frame> {
    let log = CarmenLog::read(path).expect("log reads");
    log.frames(
        LogKind::Corrected,
        &mut OdometryNoiser::new(NoiseLevel::Zero, 0),
        &ClockConfig::default(),
    )
}

fn truth(frame: &Frame) -> Pose2 {
    frame.truth.expect("corrected logs have reference poses")
}

/// Pairs `(location, robot)` of frames whose reference poses are `min..max` metres apart.
fn nearby_pairs(frames: &[Frame], min: f64, max: f64, stride: usize) -> Vec<(usize, usize)> {
    (0..frames.len())
        .step_by(stride)
        .filter_map(|i| {
            (i + 1..frames.len().min(i + 60))
                .find(|j| (min..=max).contains(&truth(&frames[i]).distance_to(&truth(&frames[*j]))))
                .map(|j| (i, j))
        })
        .collect()
}

struct Tally {
    tried: usize,
    accepted: usize,
    precise: usize,
    wrong: usize,
}

fn tally(
    frames: &[Frame],
    pairs: &[(usize, usize)],
    align: impl Fn(&LocalGrid, &LocalGrid, Pose2) -> Option<Alignment>,
) -> Tally {
    let config = Config::default();
    let mut tally = Tally {
        tried: 0,
        accepted: 0,
        precise: 0,
        wrong: 0,
    };
    for (i, j) in pairs {
        let location = LocalGrid::from_range(&frames[*i].range, &config.grid);
        let robot = LocalGrid::from_range(&frames[*j].range, &config.grid);
        let expected = truth(&frames[*i]).between(&truth(&frames[*j]));
        tally.tried += 1;
        let Some(alignment) = align(&robot, &location, expected) else {
            continue;
        };
        tally.accepted += 1;
        let error = alignment.candidate_from_reference.distance_to(&expected);
        let angle = wrap_angle(alignment.candidate_from_reference.theta - expected.theta).abs();
        if error <= 0.1 && angle <= 1f64.to_radians() {
            tally.precise += 1;
        }
        if error > 0.5 {
            tally.wrong += 1;
        }
    }
    eprintln!(
        "{} pairs: {} accepted, {} within 0.1 m / 1°, {} off by > 0.5 m",
        tally.tried, tally.accepted, tally.precise, tally.wrong
    );
    tally
}

#[test]
fn orb_recovers_reference_transforms_of_real_scan_pairs() {
    let frames = frames(&common::intel_excerpt());
    let matcher = ScanMatcher::new(Config::default().scan_matching);
    let pairs = nearby_pairs(&frames, 0.5, 2.0, 11);
    let result = tally(&frames, &pairs, |robot, location, _| {
        matcher.align(robot, location).ok()
    });
    // The reference poses are themselves SLAM estimates: "precise" allows for their error.
    assert!(
        result.accepted as f64 >= 0.5 * result.tried as f64,
        "recall too low"
    );
    assert!(
        result.precise as f64 >= 0.8 * result.accepted as f64,
        "precision of the pose too low"
    );
}

#[test]
#[cfg_attr(not(shared_data), ignore = "needs ../shared/data")]
fn corner_matcher_corrects_an_odometry_guess() {
    let frames = frames(&common::carmen_log("freiburg-079-corrected.log.gz"));
    let matcher = ScanMatcher::new(Config::default().scan_matching_along_edge);
    let pairs = nearby_pairs(&frames, 0.5, 3.0, 53);
    let result = tally(&frames, &pairs, |robot, location, expected| {
        // A guess off by 0.3 m and 3°, as odometry between two locations would be.
        let guess = expected * Pose2::new(0.25, -0.15, 0.05);
        let features = matcher.features(location);
        matcher
            .align_with_guess(robot, location, &features, guess)
            .ok()
    });
    assert!(
        result.accepted as f64 >= 0.8 * result.tried as f64,
        "recall too low"
    );
    assert!(
        result.precise as f64 >= 0.65 * result.accepted as f64,
        "precision of the pose too low"
    );
    assert_eq!(result.wrong, 0);
}

#[test]
fn pairs_from_different_places_are_rejected_for_loop_closure() {
    let frames = frames(&common::intel_excerpt());
    let config = Config::default();
    let matcher = ScanMatcher::new(config.scan_matching.clone());
    let mut pairs = Vec::new();
    for i in (0..frames.len()).step_by(13) {
        let far = (0..frames.len())
            .step_by(7)
            .find(|j| truth(&frames[i]).distance_to(&truth(&frames[*j])) > 15.0);
        pairs.extend(far.map(|j| (i, j)));
    }
    let loop_grade = |a: &Alignment| {
        a.score >= config.topomap.loop_score_threshold
            && a.strict_agreement >= config.topomap.loop_strict_agreement
    };
    let result = tally(&frames, &pairs, |robot, location, _| {
        matcher.align(robot, location).ok().filter(loop_grade)
    });
    // Every acceptance here is wrong; the mapper's gates and confirmation must catch the rest.
    assert!(
        result.accepted as f64 <= 0.05 * result.tried as f64,
        "{} of {} far pairs accepted",
        result.accepted,
        result.tried
    );
}
