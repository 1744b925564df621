//! Test data: the small real-log excerpt committed under `tests/fixtures` (every clone has
//! it), and `../shared/data` beside the project root for the long checks on whole logs. Those
//! are marked `#[cfg_attr(not(shared_data), ignore = …)]` (see `build.rs`): without the
//! shared data they are reported as ignored; under CI (`CI=true`) they run and fail when it is
//! missing.

#[allow(dead_code)]
pub mod mutation;

use prism_cli::run_log::OdometrySource;
use prism_io::LogKind;
use prism_topomap::odometry_noise::NoiseLevel;
use prism_topomap::{LaserScan, Pose2};
use std::path::PathBuf;

/// Odometry synthesized for a corrected log at the paper's large noise, with `seed`.
#[allow(dead_code)]
pub fn large_noise(seed: u64) -> OdometrySource {
    OdometrySource {
        kind: LogKind::Corrected,
        noise: NoiseLevel::Large,
        seed,
    }
}

/// A 180° scan (1° steps) in a corridor 2 m to each side with a wall `to_end` m ahead.
#[allow(dead_code)]
pub fn corridor_scan(to_end: f64) -> LaserScan {
    let ranges = (0..180)
        .map(|k| {
            let angle = -std::f64::consts::FRAC_PI_2 + k as f64 * std::f64::consts::PI / 180.0;
            let to_side = 2.0 / angle.sin().abs().max(1e-6);
            to_side.min(to_end / angle.cos().max(1e-6)) as f32
        })
        .collect();
    LaserScan {
        angle_min: -std::f64::consts::FRAC_PI_2,
        angle_increment: std::f64::consts::PI / 180.0,
        ranges,
        range_max: 80.0,
        base_from_laser: Pose2::IDENTITY,
    }
}

/// A committed fixture (`tests/fixtures/<name>`).
#[allow(dead_code)]
pub fn fixture(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures")
        .join(name)
}

/// The first 300 scans of the Intel Research Lab log (`tests/fixtures/README.md`).
#[allow(dead_code)]
pub fn intel_excerpt() -> PathBuf {
    fixture("intel-excerpt-corrected.log.gz")
}

/// The shared CARMEN log of that name.
#[allow(dead_code)]
pub fn carmen_log(name: &str) -> PathBuf {
    shared_data(&format!("carmen/{name}"))
}

/// `../shared/data/<relative>`; panics when it is missing (the test is only run with the
/// shared data or under CI).
pub fn shared_data(relative: &str) -> PathBuf {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../../shared/data")
        .join(relative);
    assert!(
        path.exists(),
        "{} is missing (the shared data sits beside the project root)",
        path.display()
    );
    path
}
