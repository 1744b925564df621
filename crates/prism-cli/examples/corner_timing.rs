//! The along-edge matcher's corner features (wall image, Harris corners, BRIEF descriptors) of
//! real scans, the step that every match along a guess runs on the frame: the best of five
//! passes over up to 400 scans of each log (every third frame), microseconds a scan.
//!
//! ```text
//! cargo run --release -p prism-cli --example corner_timing -- LOG [LOG...]
//! ```
//!
//! With `--turned`, each scan is first warped by (1 m, 0.5 m, 0.5 rad), as a match along a
//! guess warps it.

use prism_cli::run_log::{self, OdometrySource};
use prism_io::carmen::LogKind;
use prism_topomap::matching::ScanMatcher;
use prism_topomap::odometry_noise::NoiseLevel;
use prism_topomap::{Config, LocalGrid, Pose2};
use std::path::Path;
use std::time::Instant;

/// Scans timed per log.
const SCANS: usize = 400;
/// Passes over them; the fastest counts.
const PASSES: usize = 5;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let turned = args.iter().any(|a| a == "--turned");
    let logs: Vec<&String> = args.iter().filter(|a| *a != "--turned").collect();
    if logs.is_empty() {
        eprintln!("usage: corner_timing [--turned] LOG [LOG...]");
        std::process::exit(2);
    }
    let config = Config::default();
    let matcher = ScanMatcher::new(config.scan_matching_along_edge.clone());
    let source = OdometrySource {
        kind: LogKind::Corrected,
        noise: NoiseLevel::Large,
        seed: 0,
    };
    for log in logs {
        let loaded = run_log::load(Path::new(log), source, &config.clock)?;
        let grids: Vec<LocalGrid> = loaded
            .in_memory()
            .iter()
            .step_by(3)
            .take(SCANS)
            .map(|frame| LocalGrid::from_range(&frame.range, &config.grid))
            .map(|grid| match turned {
                true => grid.warped(Pose2::new(1.0, 0.5, 0.5)),
                false => grid,
            })
            .collect();
        let mut best = f64::INFINITY;
        let mut corners = 0;
        for _ in 0..PASSES {
            let started = Instant::now();
            corners = grids.iter().map(|grid| matcher.features(grid).len()).sum();
            best = best.min(started.elapsed().as_secs_f64() * 1e6 / grids.len().max(1) as f64);
        }
        println!(
            "{log}: corner features {best:.1} µs a scan ({} scans, {corners} corners)",
            grids.len()
        );
    }
    Ok(())
}
