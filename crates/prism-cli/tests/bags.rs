//! ROS bags written by third-party tools (`scripts/make_bag_fixtures.py`: rosbags for ROS 1
//! and ROS 2, the mcap library's ROS 2 writer) read as the CARMEN log they were made from.

mod common;

use prism_cli::run_log::{self, LoadedLog, OdometrySource};
use prism_io::{BagOptions, LogKind};
use prism_topomap::odometry_noise::NoiseLevel;
use prism_topomap::graph::TopoMap;
use prism_topomap::{Config, Frame, Mapper, RangeData};
use std::path::PathBuf;

/// The three fixture bags.
fn bags() -> [PathBuf; 3] {
    [
        common::fixture("intel-excerpt.bag"),
        common::fixture("intel-excerpt-ros2"),
        common::fixture("intel-excerpt-mcap-py.mcap"),
    ]
}

fn with_reference() -> BagOptions {
    BagOptions {
        reference_topic: Some("/ground_truth".into()),
        ..BagOptions::default()
    }
}

/// The excerpt with its poses as odometry (no noise), as the bags hold it.
fn source_log() -> LoadedLog {
    let source = OdometrySource {
        kind: LogKind::Corrected,
        noise: NoiseLevel::Zero,
        seed: 0,
    };
    run_log::load(&common::intel_excerpt(), source, &Config::default().clock).unwrap()
}

fn load_bag(path: &PathBuf, options: &BagOptions) -> LoadedLog {
    let source = OdometrySource {
        kind: LogKind::Raw,
        noise: NoiseLevel::Zero,
        seed: 0,
    };
    run_log::load_input(path, source, options, &Config::default().clock).unwrap()
}

fn scan(frame: &Frame) -> &prism_topomap::LaserScan {
    match &frame.range {
        RangeData::Scan(scan) => scan,
        RangeData::Cloud(_) => panic!("a cloud where a scan was expected"),
    }
}

#[test]
fn every_bag_holds_the_frames_of_its_log() {
    let log: Vec<Frame> = source_log().frames().map(|f| f.into_owned()).collect();
    for bag in bags() {
        let frames: Vec<Frame> = load_bag(&bag, &with_reference()).frames().map(|f| f.into_owned()).collect();
        assert_eq!(frames.len(), log.len(), "{}", bag.display());
        let mut worst = [0.0f64; 5];
        for (a, b) in frames.iter().zip(&log) {
            let (sa, sb) = (scan(a), scan(b));
            assert_eq!(sa.ranges, sb.ranges);
            worst[0] = worst[0].max((a.stamp - b.stamp).abs());
            worst[1] = worst[1].max(a.odom_from_base.distance_to(&b.odom_from_base));
            worst[2] = worst[2].max(a.odom_from_base.angle_to(&b.odom_from_base));
            worst[3] = worst[3].max((sa.angle_min - sb.angle_min).abs() + (sa.angle_increment - sb.angle_increment).abs());
            worst[4] = worst[4].max(a.truth.unwrap().distance_to(&b.truth.unwrap()));
            assert_eq!(sa.range_max, sb.range_max);
        }
        eprintln!("{}: stamp, odom m, odom rad, angles, truth m: {worst:?}", bag.display());
    }
}

/// The log's frames as a bag stores them: beam angles in `float32`, the pose itself as the
/// odometry.
fn as_stored_in_a_bag(mut frame: Frame) -> Frame {
    if let RangeData::Scan(scan) = &mut frame.range {
        scan.angle_min = f64::from(scan.angle_min as f32);
        scan.angle_increment = f64::from(scan.angle_increment as f32);
    }
    frame.odom_from_base = frame.truth.unwrap();
    frame
}

fn map(frames: impl Iterator<Item = Frame>) -> Mapper {
    let mut mapper = Mapper::new(Config::default());
    run_log::run(&mut mapper, frames, 0, false, |_, _| Ok(())).unwrap();
    mapper
}

/// Locations and edges the same, edge poses to a micrometre.
fn assert_same_graph(a: &TopoMap, b: &TopoMap, what: &str) {
    assert_eq!(a.len(), b.len(), "{what}: locations");
    let (ea, eb) = (a.edges(), b.edges());
    assert_eq!(ea.len(), eb.len(), "{what}: edges");
    for (x, y) in ea.iter().zip(&eb) {
        assert_eq!((x.u, x.v), (y.u, y.v), "{what}");
        assert!(
            x.u_from_v.distance_to(&y.u_from_v) < 1e-6 && x.u_from_v.angle_to(&y.u_from_v) < 1e-6,
            "{what}: edge {}-{}",
            x.u,
            x.v
        );
    }
}

#[test]
fn mapping_a_bag_gives_the_graph_of_its_log() {
    let log = map(source_log().frames().map(|f| as_stored_in_a_bag(f.into_owned())));
    for bag in bags() {
        let options = BagOptions {
            odom_topic: Some("/odom".into()),
            ..BagOptions::default()
        };
        let mapped = map(load_bag(&bag, &options).frames().map(|f| f.into_owned()));
        assert_same_graph(mapped.map(), log.map(), &bag.display().to_string());
    }
}
