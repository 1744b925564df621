//! Place recognition frame to frame on real laser scans (the Intel excerpt, large odometry
//! noise), by the protocol of `bench place-logs`: the ORB feature votes find the old place
//! among their first five frames far more often than a random pick does, and more often than
//! the descriptor.

mod common;

use prism_cli::run_log::{self, OdometrySource};
use prism_eval::place_recognition_logs::{Retrieval, evaluate_log};
use prism_io::LogKind;
use prism_topomap::Config;
use prism_topomap::matching::ScanMatcher;
use prism_topomap::odometry_noise::NoiseLevel;

#[test]
fn feature_votes_find_old_places_in_real_scans() {
    let config = Config::default();
    let source = OdometrySource {
        kind: LogKind::Corrected,
        noise: NoiseLevel::Large,
        seed: 0,
    };
    let log = run_log::load(&common::intel_excerpt(), source, &config.clock).unwrap();
    let matcher = ScanMatcher::new(config.scan_matching.clone());
    let votes = Retrieval::Votes {
        grid: &config.grid,
        matcher: &matcher,
        max_distance: config.place_recognition.vote_distance,
    };
    let voted = evaluate_log(log.in_memory(), &votes, 0.0);
    let recognizer = prism_topomap::place::recognizer(&config);
    let described = evaluate_log(
        log.in_memory(),
        &Retrieval::Descriptor(recognizer.as_ref()),
        0.0,
    );
    assert!(voted.queries > 100, "{} revisit queries", voted.queries);
    assert_eq!(voted.queries, described.queries);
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
}
