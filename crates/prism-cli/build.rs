//! Tells the tests whether the shared real data (`../shared/data`, beside the project root) is
//! here. The long checks on whole real logs need it and are compiled as ignored tests without
//! it (`cfg(shared_data)`), so that a user's clone reports them as ignored rather than passing
//! them. Under CI (`CI=true`) they always run, and missing data fails them.

use std::path::Path;

fn main() {
    println!("cargo::rustc-check-cfg=cfg(shared_data)");
    println!("cargo::rerun-if-env-changed=CI");
    let manifest = std::env::var("CARGO_MANIFEST_DIR").unwrap_or_default();
    let data = Path::new(&manifest).join("../../../shared/data");
    println!("cargo::rerun-if-changed={}", data.display());
    let ci = std::env::var("CI").is_ok_and(|v| v == "true");
    if ci || data.is_dir() {
        println!("cargo::rustc-cfg=shared_data");
    }
}
