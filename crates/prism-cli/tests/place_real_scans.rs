//! Place recognition frame to frame on real laser scans (the Intel excerpt, large odometry
//! noise), by the protocol of `bench place-logs`: the ORB feature votes find the old place
//! among their first five frames far more often than a random pick does, and more often than
//! the descriptor; re-ranked by their geometric support, they put it first more often.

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
        verified: 0,
    };
    let voted = evaluate_log(log.in_memory(), &votes, 0.0);
    let verified = evaluate_log(
        log.in_memory(),
        &Retrieval::Votes {
            grid: &config.grid,
            matcher: &matcher,
            max_distance: config.place_recognition.vote_distance,
            verified: 25,
        },
        0.0,
    );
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
    // Matches that one rigid motion explains tell the old place from one that only looks
    // alike: the first frame is right more often. (The first five hold about as many right
    // ones: the re-ranking only reorders the votes' first 25.)
    let (ar1, verified_ar1) = (voted.recall[0], verified.recall[0]);
    assert!(
        verified_ar1 >= ar1 + 0.02,
        "AR@1: votes {ar1:.3}, verified {verified_ar1:.3}"
    );
}
