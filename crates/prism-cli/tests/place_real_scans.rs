//! Place recognition frame to frame on real laser scans (the Intel excerpt, large odometry
//! noise), by the protocol of `bench place-logs`: the ORB feature votes find the old place
//! among their first five frames far more often than a random pick does, and more often than
//! the descriptor; re-ranked by their geometric support, they put it first more often. The
//! scan odometry that places the scans fused into a frame's description follows the
//! reference better than the noisy odometry.

mod common;

use prism_cli::run_log::{self, OdometrySource};
use prism_eval::place_recognition_logs::{
    Fusion, LogQueries, Placement, Retrieval, evaluate_log, scan_odometry,
};
use prism_io::LogKind;
use prism_topomap::matching::ScanMatcher;
use prism_topomap::odometry_noise::NoiseLevel;
use prism_topomap::{Config, Pose2};

/// The Intel excerpt with large odometry noise synthesized from its reference poses (seed 0).
fn intel_excerpt_with_large_noise(config: &Config) -> run_log::LoadedLog {
    let source = OdometrySource {
        kind: LogKind::Corrected,
        noise: NoiseLevel::Large,
        seed: 0,
    };
    run_log::load(&common::intel_excerpt(), source, &config.clock).unwrap()
}

/// The votes of the ORB features at the configured distance, their best `verified` frames
/// re-ranked by geometric support (0: none).
fn feature_votes<'a>(
    config: &'a Config,
    matcher: &'a ScanMatcher,
    verified: usize,
) -> Retrieval<'a> {
    Retrieval::Votes {
        grid: &config.grid,
        matcher,
        max_distance: config.place_recognition.vote_distance,
        verified,
    }
}

#[test]
fn feature_votes_find_old_places_in_real_scans() {
    let config = Config::default();
    let log = intel_excerpt_with_large_noise(&config);
    let matcher = ScanMatcher::new(config.scan_matching.clone());
    let votes = feature_votes(&config, &matcher, 0);
    let one_scan = Fusion {
        path: 0.0,
        placement: Placement::Odometry,
    };
    let queries = LogQueries::new(log.in_memory(), &one_scan);
    let voted = evaluate_log(&queries, &votes);
    let verified = evaluate_log(&queries, &feature_votes(&config, &matcher, 25));
    let recognizer = prism_topomap::place::recognizer(&config);
    let described = evaluate_log(&queries, &Retrieval::Descriptor(recognizer.as_ref()));
    assert!(voted.queries > 100, "{} revisit queries", voted.queries);
    assert_eq!(voted.queries, described.queries);
    // Each query's outcome agrees with the recalls.
    assert_eq!(voted.outcomes.len(), voted.queries);
    let in_first_five = voted
        .outcomes
        .iter()
        .filter(|o| o.first_hit.is_some_and(|rank| rank < 5))
        .count();
    assert!((in_first_five as f64 / voted.queries as f64 - voted.recall[1]).abs() < 1e-12);
    assert!(voted.outcomes.iter().all(|o| o.positives > 0
        && o.nearest_positive <= prism_eval::place_recognition_logs::MATCH_DISTANCE));
    let (ar5, chance) = (voted.recall[1], voted.random_recall[1]);
    assert!(
        ar5 >= 0.8 && ar5 >= chance + 0.25,
        "votes AR@5 {ar5:.3}, chance {chance:.3}"
    );
    assert!(
        ar5 > described.recall[1],
        "votes AR@5 {ar5:.3}, descriptor {:.3}",
        described.recall[1]
    );
    // Matches that one rigid motion explains tell the old place from one that only looks
    // alike: the first frame is right more often. (The first five hold about as many right
    // ones: the re-ranking only reorders the votes' first 25.)
    let (ar1, verified_ar1) = (voted.recall[0], verified.recall[0]);
    assert!(
        verified_ar1 >= ar1 + 0.02,
        "AR@1: votes {ar1:.3}, verified {verified_ar1:.3}"
    );
}

/// Scan odometry places the fused scans better than the noisy odometry does: the pose of each
/// frame seen from the frame [`FUSED_TRAVEL`] metres of travel before it (what fusing that
/// stretch of scans relies on) is nearer the reference's, in position and in heading.
#[test]
fn scan_odometry_places_fused_scans_closer_to_the_reference_than_noisy_odometry() {
    const FUSED_TRAVEL: f64 = 5.0;
    let config = Config::default();
    let log = intel_excerpt_with_large_noise(&config);
    let frames: Vec<&prism_topomap::Frame> = log.in_memory().iter().collect();
    let truth: Vec<Pose2> = frames.iter().map(|f| f.truth.unwrap()).collect();
    let matcher = ScanMatcher::new(config.scan_matching_along_edge.clone());
    let corrected = scan_odometry(&frames, &config.grid, &matcher);
    let odometry: Vec<Pose2> = frames.iter().map(|f| f.odom_from_base).collect();
    let mut travelled = vec![0.0; frames.len()];
    for k in 1..frames.len() {
        travelled[k] = travelled[k - 1] + truth[k - 1].distance_to(&truth[k]);
    }
    let stretch_errors = |poses: &[Pose2]| {
        let (mut position, mut heading, mut stretches) = (0.0, 0.0, 0usize);
        for k in 0..frames.len() {
            let Some(j) = (0..k)
                .rev()
                .find(|j| travelled[k] - travelled[*j] >= FUSED_TRAVEL)
            else {
                continue;
            };
            let reference = truth[j].between(&truth[k]);
            let estimate = poses[j].between(&poses[k]);
            position += estimate.distance_to(&reference);
            heading += estimate.angle_to(&reference);
            stretches += 1;
        }
        assert!(stretches > 100, "{stretches} stretches of {FUSED_TRAVEL} m");
        (position / stretches as f64, heading / stretches as f64)
    };
    let (odometry_position, odometry_heading) = stretch_errors(&odometry);
    let (scan_position, scan_heading) = stretch_errors(&corrected);
    assert!(
        scan_position < odometry_position && scan_heading < odometry_heading,
        "mean error over {FUSED_TRAVEL} m: odometry {odometry_position:.3} m, {:.2}°; scan \
         odometry {scan_position:.3} m, {:.2}°",
        odometry_heading.to_degrees(),
        scan_heading.to_degrees()
    );
}
