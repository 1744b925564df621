//! Per-pair diagnostics of the global (ORB) matcher on the Table IV pairs of one world, as CSV
//! on standard output: for each pair its true IoU and motion, how many ratio-tested and plain
//! nearest-neighbour matches are correct under the true motion (within 0.5 m), the largest
//! consensus set and its correct share, the fitness at the true motion, and what the matcher
//! returned (error, score, strict agreement, inliers, ambiguity, milliseconds).
//!
//! ```text
//! cargo run --release -p prism-eval --example orb_pairs [WORLD] [SEEDS] [region] > pairs.csv
//! ```
//!
//! `WORLD` is a world spec as `sim` takes it (default `procedural:0`); `SEEDS`, the matcher's
//! `consensus_seeds` (default 0); `region` searches each pair only within the drift region of
//! its odometry guess (`ScanMatcher::align_features_in`). It is how the matcher's
//! failures were sorted into "no correct matches", "correct matches but a wrong seed" and
//! "correct fit but a low score" while the consensus seeds were built.

use prism_eval::matching::world_pairs;
use prism_topomap::config::Config;
use prism_topomap::mapper::gates;
use prism_topomap::matching::correspondences::{Correspondence, orb_matches};
use prism_topomap::matching::{ScanMatcher, consensus, fitness, refine};
use prism_topomap::pose::{Pose2, wrap_angle};
use std::time::Instant;

/// A match within this of the true motion is correct, metres (as in Table IV).
const CORRECT_DISTANCE: f64 = 0.5;
/// Pyramid levels between matching ORB keypoints (as the matcher uses).
const MAX_OCTAVE_GAP: u8 = 2;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let spec = std::env::args()
        .nth(1)
        .unwrap_or_else(|| "procedural:0".into());
    let seeds: usize = std::env::args()
        .nth(2)
        .and_then(|s| s.parse().ok())
        .unwrap_or(0);
    // `region`: search only where odometry allows the robot to be (the drift region).
    let in_region = std::env::args().nth(3).is_some_and(|a| a == "region");
    let mut config = Config::default();
    config.scan_matching.consensus_seeds = seeds;
    let pairs = world_pairs(&spec, &config)?;
    let matcher = ScanMatcher::new(config.scan_matching.clone());
    println!(
        "pair,iou,distance,turn_deg,ratio_matches,ratio_correct,nearest_correct,consensus,consensus_correct,truth_score,truth_strict,guess_error_m,travelled_m,elapsed_s,result,error_m,error_deg,score,strict,inliers,ambiguity,from_guess_m,ms"
    );
    for (k, pair) in pairs.iter().enumerate() {
        let (location, current) = (pair.location.unpack(), pair.current.unpack());
        let location_features = matcher.features(&location);
        let current_features = matcher.features(&current);
        let matches = orb_matches(
            &current_features,
            &location_features,
            config.scan_matching.ratio_test,
            Some(MAX_OCTAVE_GAP),
        );
        let correct = |set: &[Correspondence]| {
            set.iter()
                .filter(|p| {
                    let mapped = pair.truth.transform_point(p.in_reference);
                    let (dx, dy) = (mapped[0] - p.in_candidate[0], mapped[1] - p.in_candidate[1]);
                    dx.hypot(dy) < CORRECT_DISTANCE
                })
                .count()
        };
        let largest = consensus::consistent_sets(&matches.nearest, 1)
            .into_iter()
            .next()
            .unwrap_or_default();
        let at_truth = fitness::fitness(
            &current,
            &location,
            refine::refine(&current, &location, pair.truth),
        );
        let started = Instant::now();
        let region = in_region
            .then(|| gates::region_around(pair.odometry_guess, pair.since, &config.topomap));
        let result = matcher.align_features_in(
            &current,
            &current_features,
            &location,
            &location_features,
            region,
        );
        let ms = started.elapsed().as_secs_f64() * 1e3;
        let outcome = match result {
            Ok(a) => {
                let e = a.candidate_from_reference;
                format!(
                    "ok,{:.3},{:.2},{:.3},{:.3},{},{:.3},{:.3}",
                    e.distance_to(&pair.truth),
                    wrap_angle(e.theta - pair.truth.theta).to_degrees(),
                    a.score,
                    a.strict_agreement,
                    a.inliers,
                    a.ambiguity,
                    e.distance_to(&pair.odometry_guess)
                )
            }
            Err(failure) => format!("{failure:?}").replace(',', ";") + ",,,,,,,",
        };
        println!(
            "{k},{:.3},{:.2},{:.1},{},{},{},{},{},{:.3},{:.3},{:.3},{:.2},{:.1},{outcome},{ms:.2}",
            pair.iou,
            pair.truth.distance_to(&Pose2::IDENTITY),
            pair.truth.theta.to_degrees(),
            matches.ratio_tested.len(),
            correct(&matches.ratio_tested),
            correct(&matches.nearest),
            largest.len(),
            correct(&largest),
            at_truth.score,
            at_truth.strict_agreement,
            pair.odometry_guess.distance_to(&pair.truth),
            pair.since.travelled,
            pair.since.elapsed,
        );
    }
    Ok(())
}
