//! Stage 4 on a real excerpt where the robot leaves its location whenever a match fails:
//! every new location is a scan of its own.

mod common;

use prism_cli::metrics::log_metrics;
use prism_cli::run_log::{self, OdometrySource};
use prism_io::LogKind;
use prism_topomap::odometry_noise::NoiseLevel;
use prism_topomap::{Config, Mapper};
use std::collections::BTreeMap;

/// With `max_unverified_time` below the excerpt's time between scans, one failed match leaves
/// the location, often at the frame right after the one that created it. A new location at
/// the last verified frame must then not be made at that creating frame: it would be a copy
/// of the current location, linked to it by the identity.
#[test]
fn no_two_locations_come_from_one_frame() {
    let mut config = Config::default();
    config.topomap.max_unverified_time = 0.05;
    let source = OdometrySource {
        kind: LogKind::Corrected,
        noise: NoiseLevel::Large,
        seed: 0,
    };
    let loaded = run_log::load(&common::intel_excerpt(), source, &config.clock).unwrap();
    let mut mapper = Mapper::new(config);
    let record = run_log::run(&mut mapper, loaded.frames(), loaded.len(), false, |_, _| {
        Ok(())
    })
    .unwrap();
    let map = mapper.map();
    let mut by_frame: BTreeMap<u64, Vec<usize>> = BTreeMap::new();
    for id in 0..map.len() {
        let location = map.location(id).unwrap();
        by_frame.entry(location.created_at_frame).or_default().push(id);
    }
    let copies: Vec<_> = by_frame.values().filter(|ids| ids.len() > 1).collect();
    assert!(copies.is_empty(), "locations made from one frame: {copies:?}");
    let figures = log_metrics(map, &record.frames, &record.reference().unwrap());
    assert_eq!(figures.components, 1, "{figures:?}");
    assert!(map.len() > 10, "{} locations", map.len());
}
