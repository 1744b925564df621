//! Where the global (ORB) matcher spends its time, step by step, on the first 300 Table IV
//! pairs of one world (medians, milliseconds, one thread per step).
//!
//! ```text
//! cargo run --release -p prism-eval --example orb_timing [WORLD]
//! ```

use prism_eval::matching::world_pairs;
use prism_topomap::config::Config;
use prism_topomap::matching::{
    ScanMatcher, consensus, correspondences, fitness, hypotheses, refine, rigid_fit,
};
use std::time::Instant;

/// Pairs timed.
const PAIRS: usize = 300;
/// As in the matcher.
const MAX_OCTAVE_GAP: u8 = 2;
const CONSENSUS_SEEDS: usize = 8;

const STEPS: [&str; 6] = [
    "ORB features of the current grid",
    "descriptor matching (ratio-tested and nearest)",
    "consensus sets",
    "Algorithm 1 from every seed, wall support",
    "dense refinement",
    "fitness",
];

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let spec = std::env::args()
        .nth(1)
        .unwrap_or_else(|| "procedural:0".into());
    let config = Config::default();
    let matching = &config.scan_matching;
    let pairs = world_pairs(&spec, &config)?;
    let matcher = ScanMatcher::new(matching.clone());
    let mut times: Vec<Vec<f64>> = vec![Vec::new(); STEPS.len()];
    let mut timed = |step: usize, started: Instant| {
        times[step].push(started.elapsed().as_secs_f64() * 1e3);
    };
    for pair in pairs.iter().take(PAIRS) {
        let (location, current) = (pair.location.unpack(), pair.current.unpack());
        let location_features = matcher.features(&location);
        let started = Instant::now();
        let current_features = matcher.features(&current);
        timed(0, started);
        let started = Instant::now();
        let matches = correspondences::orb_matches(
            &current_features,
            &location_features,
            matching.ratio_test,
            Some(MAX_OCTAVE_GAP),
        );
        timed(1, started);
        let started = Instant::now();
        let mut seeds = consensus::consistent_sets(&matches.nearest, CONSENSUS_SEEDS);
        timed(2, started);
        let started = Instant::now();
        let first = matching.outlier_thresholds.first().copied().unwrap_or(2.5);
        seeds.push(rigid_fit::ransac_seed(&matches.ratio_tested, first));
        let fit = hypotheses::best_fit(
            &seeds,
            &matches.ratio_tested,
            &matching.outlier_thresholds,
            matching.min_matches,
            &current,
            &location,
            None,
        );
        timed(3, started);
        let Some((fit, _)) = fit else { continue };
        let started = Instant::now();
        let refined = refine::refine(&current, &location, fit.candidate_from_reference);
        timed(4, started);
        let started = Instant::now();
        let _ = fitness::fitness(&current, &location, refined);
        timed(5, started);
    }
    for (step, mut values) in STEPS.iter().zip(times) {
        values.sort_by(f64::total_cmp);
        let median = values.get(values.len() / 2).copied().unwrap_or(f64::NAN);
        println!("{step}: {median:.2} ms (median of {})", values.len());
    }
    Ok(())
}
