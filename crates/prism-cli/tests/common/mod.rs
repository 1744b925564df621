//! Test data: the small real-log excerpt committed under `tests/fixtures` (every clone has
//! it), and `../shared/data` beside the project root for the long checks on whole logs. Those
//! are marked `#[cfg_attr(not(shared_data), ignore = …)]` (see `build.rs`): without the
//! shared data they are reported as ignored; under CI (`CI=true`) they run and fail when it is
//! missing.

use std::path::PathBuf;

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
