//! Locating `../shared/data` for tests: a user's clone has none and the tests skip with a
//! notice; under CI (`CI=true`) a missing data folder is a failure.

use std::path::PathBuf;

/// The CARMEN log of that name, or `None` (after a notice) when the shared data is absent.
#[allow(dead_code)]
pub fn carmen_log(name: &str) -> Option<PathBuf> {
    shared_data(&format!("carmen/{name}"))
}

/// `../shared/data/<relative>`, or `None` (after a notice) when the shared data is absent.
pub fn shared_data(relative: &str) -> Option<PathBuf> {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../../shared/data")
        .join(relative);
    if path.exists() {
        return Some(path);
    }
    if std::env::var("CI").is_ok_and(|v| v == "true") {
        panic!("CI=true but {} is missing", path.display());
    }
    eprintln!(
        "skipping: {} not found (the shared data sits beside the project root)",
        path.display()
    );
    None
}
