//! Localization runs in a worker thread, collected at a fixed point of the update whatever the
//! threads' timing: two runs of the same input give the same map and the same pose at every
//! frame, and those of the localization run inside the update.

mod common;

use prism_cli::run_log::{self, OdometrySource};
use prism_io::LogKind;
use prism_topomap::odometry_noise::NoiseLevel;
use prism_topomap::{Config, Mapper};

/// Edges and, per frame, the location and pose of a run of the Intel excerpt.
fn run(config: &Config) -> (Vec<prism_topomap::graph::Edge>, Vec<String>) {
    let source = OdometrySource {
        kind: LogKind::Corrected,
        noise: NoiseLevel::Large,
        seed: 2,
    };
    let loaded = run_log::load(&common::intel_excerpt(), source, &config.clock).unwrap();
    let mut mapper = Mapper::new(config.clone());
    let mut frames = Vec::new();
    let mut localized = 0;
    for frame in loaded.frames() {
        let report = mapper.update(&frame).unwrap();
        localized += usize::from(report.localization_seconds.is_some());
        frames.push(format!(
            "{:?} {:?}",
            report.location, report.location_from_base
        ));
    }
    assert!(localized > 100, "{localized} localizations");
    let mut edges = mapper.map().edges();
    edges.sort_by_key(|e| (e.u, e.v));
    (edges, frames)
}

#[test]
fn runs_with_the_localization_thread_are_identical() {
    let mut config = Config::default();
    config.topomap.localization_thread = true;
    let first = run(&config);
    let second = run(&config);
    assert!(first.0 == second.0, "the maps differ");
    assert!(first.1 == second.1, "the tracked poses differ");
    config.topomap.localization_thread = false;
    let inline = run(&config);
    assert!(
        first.0 == inline.0,
        "the map differs from the inline localization's"
    );
    assert!(
        first.1 == inline.1,
        "the poses differ from the inline localization's"
    );
}
