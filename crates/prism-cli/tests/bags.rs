//! ROS bags written by third-party tools (`scripts/make_bag_fixtures.py`: rosbags for ROS 1
//! and ROS 2, the mcap library's ROS 2 writer) read as the CARMEN log they were made from.

mod common;

use prism_cli::run_log::{self, LoadedLog, OdometrySource};
use prism_io::{BagOptions, LogKind};
use prism_topomap::graph::TopoMap;
use prism_topomap::odometry_noise::NoiseLevel;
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

/// A bag opened as `map` opens it (bags carry their own odometry: the source is not used).
fn try_load_bag(path: &std::path::Path, options: &BagOptions) -> anyhow::Result<LoadedLog> {
    let source = OdometrySource {
        kind: LogKind::Raw,
        noise: NoiseLevel::Zero,
        seed: 0,
    };
    run_log::load_input(path, source, options, &Config::default().clock)
}

fn load_bag(path: &std::path::Path, options: &BagOptions) -> LoadedLog {
    try_load_bag(path, options).unwrap()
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
    // The bz2 bag holds the first 50 scans only.
    let with_bz2 = bags().into_iter().map(|bag| (bag, log.len()));
    let all = with_bz2.chain([(common::fixture("intel-excerpt-bz2.bag"), 50)]);
    for (bag, count) in all {
        let frames: Vec<Frame> = load_bag(&bag, &with_reference())
            .frames()
            .map(|f| f.into_owned())
            .collect();
        assert_eq!(frames.len(), count, "{}", bag.display());
        let mut worst = [0.0f64; 5];
        for (a, b) in frames.iter().zip(&log) {
            let (sa, sb) = (scan(a), scan(b));
            assert_eq!(sa.ranges, sb.ranges);
            worst[0] = worst[0].max((a.stamp - b.stamp).abs());
            worst[1] = worst[1].max(a.odom_from_base.distance_to(&b.odom_from_base));
            worst[2] = worst[2].max(a.odom_from_base.angle_to(&b.odom_from_base));
            worst[3] = worst[3].max(
                (sa.angle_min - sb.angle_min).abs()
                    + (sa.angle_increment - sb.angle_increment).abs(),
            );
            worst[4] = worst[4].max(a.truth.unwrap().distance_to(&b.truth.unwrap()));
            assert_eq!(sa.range_max, sb.range_max);
        }
        eprintln!(
            "{}: stamp, odom m, odom rad, angles, truth m: {worst:?}",
            bag.display()
        );
    }
}

/// A frame's beam angles in `float32`, as `sensor_msgs/LaserScan` stores them.
fn angles_as_float32(mut frame: Frame) -> Frame {
    if let RangeData::Scan(scan) = &mut frame.range {
        scan.angle_min = f64::from(scan.angle_min as f32);
        scan.angle_increment = f64::from(scan.angle_increment as f32);
    }
    frame
}

/// The log's frames as the fixture bags store them: beam angles in `float32`, the pose itself
/// as the odometry.
fn as_stored_in_a_bag(frame: Frame) -> Frame {
    let mut frame = angles_as_float32(frame);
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
    let log = map(source_log()
        .frames()
        .map(|f| as_stored_in_a_bag(f.into_owned())));
    for bag in bags() {
        // Detected: /odom is the one Odometry topic in an odometry frame (/ground_truth's
        // poses are in `map`).
        let mapped = map(load_bag(&bag, &BagOptions::default())
            .frames()
            .map(|f| f.into_owned()));
        assert_same_graph(mapped.map(), log.map(), &bag.display().to_string());
    }
}

/// A temporary folder for written bags.
fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("prism-bags-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// A CDR `sensor_msgs/Image` (`rgb8`, 2 × 1 pixels) or, `compressed`, a
/// `sensor_msgs/CompressedImage` of the same pixels as PNG.
fn camera_message(stamp_ns: i64, compressed: bool) -> Vec<u8> {
    let pixels = vec![200, 10, 10, 10, 200, 10];
    let mut encoder = prism_io::bag::wire::Encoder::new();
    encoder.time_ns(stamp_ns);
    encoder.string("camera");
    if compressed {
        let mut png = Vec::new();
        image::RgbImage::from_raw(2, 1, pixels)
            .unwrap()
            .write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)
            .unwrap();
        encoder.string("png");
        encoder.bytes(&png);
    } else {
        encoder.u32(1);
        encoder.u32(2);
        encoder.string("rgb8");
        encoder.u8(0);
        encoder.u32(6);
        encoder.bytes(&pixels);
    }
    encoder.finish()
}

/// An MCAP bag of the excerpt's first 30 scans on each of `scan_topics`, with `/odom` when
/// `odometry` is set and, with `cameras`, `/camera/raw` and `/camera/compressed` images.
fn write_mcap(path: &std::path::Path, scan_topics: &[&str], odometry: bool, cameras: bool) {
    write_mcap_in(path, scan_topics, odometry, cameras, "base_link");
}

/// As [`write_mcap`], the scans in `scan_frame` (with no `/tf_static`).
fn write_mcap_in(
    path: &std::path::Path,
    scan_topics: &[&str],
    odometry: bool,
    cameras: bool,
    scan_frame: &str,
) {
    use prism_io::bag::mcap_write::McapWriter;
    use prism_io::bag::messages::{Header, LaserScanMsg, StampedTransform, Transform3};
    let file = std::fs::File::create(path).unwrap();
    let mut writer = McapWriter::new(std::io::BufWriter::new(file), "ros2").unwrap();
    let scan_schema = writer.add_schema("sensor_msgs/msg/LaserScan", "ros2msg", b"");
    let odom_schema = writer.add_schema("nav_msgs/msg/Odometry", "ros2msg", b"");
    let scans: Vec<u16> = scan_topics
        .iter()
        .map(|topic| writer.add_channel(scan_schema, topic, "cdr"))
        .collect();
    let odom = writer.add_channel(odom_schema, "/odom", "cdr");
    let raw_schema = writer.add_schema("sensor_msgs/msg/Image", "ros2msg", b"");
    let compressed_schema = writer.add_schema("sensor_msgs/msg/CompressedImage", "ros2msg", b"");
    let raw = writer.add_channel(raw_schema, "/camera/raw", "cdr");
    let compressed = writer.add_channel(compressed_schema, "/camera/compressed", "cdr");
    for frame in source_log().frames().take(30) {
        let stamp_ns = (frame.stamp * 1e9) as i64;
        let header = Header {
            stamp_ns,
            frame_id: "base_link".into(),
        };
        let s = scan(&frame);
        let message = LaserScanMsg {
            header: Header {
                frame_id: scan_frame.into(),
                ..header.clone()
            },
            angle_min: s.angle_min as f32,
            angle_max: 0.0,
            angle_increment: s.angle_increment as f32,
            range_min: 0.0,
            range_max: s.range_max,
            ranges: s.ranges.clone(),
        };
        if cameras {
            writer
                .write(raw, stamp_ns as u64, &camera_message(stamp_ns, false))
                .unwrap();
            writer
                .write(compressed, stamp_ns as u64, &camera_message(stamp_ns, true))
                .unwrap();
        }
        for &channel in &scans {
            writer
                .write(channel, stamp_ns as u64, &message.encode())
                .unwrap();
        }
        if odometry {
            let odometry = StampedTransform {
                header: Header {
                    frame_id: "odom".into(),
                    ..header
                },
                child_frame: "base_link".into(),
                transform: Transform3::from_pose2(frame.odom_from_base),
            };
            writer
                .write(odom, stamp_ns as u64, &odometry.encode_odometry())
                .unwrap();
        }
    }
    writer.finish().unwrap();
}

fn open_error(path: &std::path::Path, options: &BagOptions) -> String {
    match try_load_bag(path, options) {
        Ok(_) => panic!("{} opened", path.display()),
        Err(error) => format!("{error:#}"),
    }
}

#[test]
fn a_bag_without_odometry_says_so_and_lists_its_topics() {
    let path = scratch("no-odometry").join("scans.mcap");
    write_mcap(&path, &["/scan"], false, false);
    let error = open_error(&path, &BagOptions::default());
    assert!(error.contains("no odometry"), "{error}");
    assert!(
        error.contains("/scan [sensor_msgs/msg/LaserScan] 30 messages"),
        "{error}"
    );
}

#[test]
fn a_sensor_frame_without_its_mounting_says_so() {
    let path = scratch("no-mount").join("laser.mcap");
    write_mcap_in(&path, &["/scan"], true, false, "laser");
    let error = open_error(&path, &BagOptions::default());
    assert!(
        error.contains("no /tf_static transform from base_link to laser"),
        "{error}"
    );
    let in_laser_frame = BagOptions {
        base_frame: Some("laser".into()),
        ..BagOptions::default()
    };
    assert_eq!(load_bag(&path, &in_laser_frame).frames().count(), 30);
}

#[test]
fn info_says_what_a_bag_holds_and_what_map_would_use() {
    let summary = prism_io::bag::summarize(
        &common::fixture("intel-excerpt.bag"),
        &BagOptions::default(),
    )
    .unwrap();
    assert!(
        summary.contains("/tf_static [tf2_msgs/TFMessage] 1 message\n"),
        "{summary}"
    );
    assert!(
        summary.contains("/tf_static: base_link → laser"),
        "{summary}"
    );
    assert!(
        summary.contains("map would use: scans from /scan (sensor_msgs/LaserScan, 300 messages), odometry from /odom, base frame base_link"),
        "{summary}"
    );
    let path = scratch("info").join("scans.mcap");
    write_mcap(&path, &["/scan"], false, false);
    let summary = prism_io::bag::summarize(&path, &BagOptions::default()).unwrap();
    assert!(
        summary.contains("map cannot use it as it is: no odometry"),
        "{summary}"
    );
}

#[test]
fn two_scan_topics_need_a_choice() {
    let path = scratch("two-scans").join("two.mcap");
    write_mcap(&path, &["/scan_front", "/scan_rear"], true, false);
    let error = open_error(&path, &BagOptions::default());
    assert!(
        error.contains("2 candidate scan topics (/scan_front, /scan_rear)"),
        "{error}"
    );
    assert!(error.contains("--scan-topic"), "{error}");
    let chosen = BagOptions {
        scan_topic: Some("/scan_rear".into()),
        ..BagOptions::default()
    };
    assert_eq!(load_bag(&path, &chosen).frames().count(), 30);
}

#[test]
fn a_topic_of_the_wrong_type_is_refused() {
    let bag = common::fixture("intel-excerpt.bag");
    let wrong_scan = BagOptions {
        scan_topic: Some("/odom".into()),
        ..BagOptions::default()
    };
    let error = open_error(&bag, &wrong_scan);
    assert!(
        error.contains("/odom carries nav_msgs/Odometry, not a scan message"),
        "{error}"
    );
    let wrong_odometry = BagOptions {
        odom_topic: Some("/scan".into()),
        ..BagOptions::default()
    };
    let error = open_error(&bag, &wrong_odometry);
    assert!(
        error.contains("/scan carries sensor_msgs/LaserScan, not a odometry message"),
        "{error}"
    );
    let missing = BagOptions {
        scan_topic: Some("/front_laser".into()),
        ..BagOptions::default()
    };
    assert!(open_error(&bag, &missing).contains("no topic /front_laser"));
    let not_a_bag = scratch("not-a-bag").join("log.bag");
    std::fs::write(&not_a_bag, "FLASER 3 1 2 3\n").unwrap();
    assert!(
        open_error(&not_a_bag, &BagOptions::default())
            .contains("a ROS 1 .bag or a ROS 2 MCAP bag was expected")
    );
}

#[test]
fn a_cut_bag_maps_what_is_readable_and_says_so() {
    for name in [
        "intel-excerpt.bag",
        "intel-excerpt-ros2/intel-excerpt-ros2.mcap",
    ] {
        let bytes = std::fs::read(common::fixture(name)).unwrap();
        let path = scratch("cut").join(name.rsplit('/').next().unwrap());
        std::fs::write(&path, &bytes[..bytes.len() * 7 / 10]).unwrap();
        let loaded = load_bag(&path, &with_reference());
        let run_log::FrameSource::Bag(bag, _) = &loaded.source else {
            panic!("not read as a bag");
        };
        assert!(
            bag.truncated.as_deref().unwrap_or("").contains("cut"),
            "{:?}",
            bag.truncated
        );
        let frames = loaded.frames().count();
        assert!((100..300).contains(&frames), "{name}: {frames} frames");
        let mapper = map(loaded.frames().map(|f| f.into_owned()));
        assert!(mapper.map().len() > 3, "{name}");
    }
    // The mcap library's bag is one zstd chunk: cut, nothing of it is readable, and the error
    // says why.
    let bytes = std::fs::read(common::fixture("intel-excerpt-mcap-py.mcap")).unwrap();
    let path = scratch("cut").join("zstd.mcap");
    std::fs::write(&path, &bytes[..bytes.len() * 7 / 10]).unwrap();
    let error = open_error(&path, &BagOptions::default());
    assert!(
        error.contains("reading stopped early") && error.contains("cut"),
        "{error}"
    );
}

#[test]
fn a_point_cloud_topic_maps_too() {
    let options = BagOptions {
        scan_topic: Some("/points".into()),
        odom_topic: Some("/odom".into()),
        ..BagOptions::default()
    };
    let loaded = load_bag(&common::fixture("intel-excerpt.bag"), &options);
    assert_eq!(loaded.len(), 60);
    let frames: Vec<Frame> = loaded.frames().map(|f| f.into_owned()).collect();
    assert!(
        frames
            .iter()
            .all(|f| matches!(&f.range, RangeData::Cloud(c) if c.points.len() > 50))
    );
    let mapper = map(frames.into_iter());
    assert!(!mapper.map().is_empty());
}

#[test]
fn a_converted_log_reads_back_as_the_log() {
    let source = OdometrySource {
        kind: LogKind::Corrected,
        noise: NoiseLevel::Large,
        seed: 0,
    };
    let log = run_log::load(&common::intel_excerpt(), source, &Config::default().clock).unwrap();
    let path = scratch("convert").join("intel.mcap");
    let written = prism_cli::convert::convert(&log, &path, false).unwrap();
    assert_eq!(written, log.len());
    let bag = load_bag(&path, &with_reference());
    let frames: Vec<Frame> = bag.frames().map(|f| f.into_owned()).collect();
    let expected: Vec<Frame> = log.frames().map(|f| f.into_owned()).collect();
    assert_eq!(frames.len(), expected.len());
    for (a, b) in frames.iter().zip(&expected) {
        assert!((a.stamp - b.stamp).abs() < 1e-6);
        assert!(a.odom_from_base.distance_to(&b.odom_from_base) < 1e-9);
        assert!(a.odom_from_base.angle_to(&b.odom_from_base) < 1e-9);
        assert!(a.truth.unwrap().distance_to(&b.truth.unwrap()) < 1e-9);
        assert_eq!(scan(a).ranges, scan(b).ranges);
    }
    let from_log = map(expected.into_iter().map(angles_as_float32));
    let from_bag = map(frames.into_iter());
    assert_same_graph(from_bag.map(), from_log.map(), "converted");
}

#[test]
fn a_bag_localizes_in_the_map_of_its_log() {
    let mapper = map(source_log()
        .frames()
        .map(|f| as_stored_in_a_bag(f.into_owned())));
    let contents = mapper.map_contents();
    let mut localizer = Mapper::from_contents(
        Config::default(),
        contents,
        prism_topomap::Mode::Localization,
    )
    .unwrap();
    let bag = load_bag(&common::fixture("intel-excerpt-ros2"), &with_reference());
    let record = run_log::run(
        &mut localizer,
        bag.frames(),
        bag.len(),
        false,
        |_, _| Ok(()),
    )
    .unwrap();
    let reference = record.reference().unwrap();
    // Placed within 1 m of the reference: the location's reference pose composed with the
    // tracked pose in it.
    let placed = record
        .frames
        .iter()
        .zip(&reference)
        .filter(|(f, truth)| {
            f.location.is_some_and(|l| {
                let world_from_location = localizer.map().locations()[l].truth.unwrap();
                (world_from_location * f.location_from_base).distance_to(truth) < 1.0
            })
        })
        .count();
    assert_eq!(
        localizer.map().len(),
        mapper.map().len(),
        "localization adds no location"
    );
    assert!(
        placed as f64 >= 0.95 * record.frames.len() as f64,
        "{placed} of {}",
        record.frames.len()
    );
}

#[test]
fn camera_topics_attach_their_images_to_the_frames() {
    let path = scratch("cameras").join("cameras.mcap");
    write_mcap(&path, &["/scan"], true, true);
    let without = load_bag(&path, &BagOptions::default());
    assert!(
        without.frames().all(|f| f.images.is_empty()),
        "no image unless asked for"
    );
    let options = BagOptions {
        image_topics: vec!["/camera/raw".into(), "/camera/compressed".into()],
        ..BagOptions::default()
    };
    let frames: Vec<Frame> = load_bag(&path, &options)
        .frames()
        .map(|f| f.into_owned())
        .collect();
    assert_eq!(frames.len(), 30);
    for frame in &frames {
        let names: Vec<&str> = frame.images.iter().map(|i| i.name.as_str()).collect();
        assert_eq!(names, ["/camera/compressed", "/camera/raw"]);
        assert!(
            frame
                .images
                .iter()
                .all(|i| i.rgb == [200, 10, 10, 10, 200, 10])
        );
    }
    let wrong = BagOptions {
        image_topics: vec!["/odom".into()],
        ..BagOptions::default()
    };
    assert!(open_error(&path, &wrong).contains("not a camera message"));
}

#[test]
fn a_laser_mounted_upside_down_sweeps_the_other_way() {
    use prism_io::bag::mcap_write::McapWriter;
    use prism_io::bag::messages::{Header, LaserScanMsg, StampedTransform, Transform3};
    let path = scratch("upside-down").join("flipped.mcap");
    let file = std::fs::File::create(&path).unwrap();
    let mut writer = McapWriter::new(std::io::BufWriter::new(file), "ros2").unwrap();
    let scan_schema = writer.add_schema("sensor_msgs/msg/LaserScan", "ros2msg", b"");
    let odom_schema = writer.add_schema("nav_msgs/msg/Odometry", "ros2msg", b"");
    let tf_schema = writer.add_schema("tf2_msgs/msg/TFMessage", "ros2msg", b"");
    let (scans, odom) = (
        writer.add_channel(scan_schema, "/scan", "cdr"),
        writer.add_channel(odom_schema, "/odom", "cdr"),
    );
    let tf_static = writer.add_channel(tf_schema, "/tf_static", "cdr");
    let header = |stamp_ns: i64, frame: &str| Header {
        stamp_ns,
        frame_id: frame.into(),
    };
    // Rolled by π about x: the quaternion (1, 0, 0, 0), mounted 0.2 m ahead, 0.3 m up.
    let mount = StampedTransform {
        header: header(1, "base_link"),
        child_frame: "/laser".into(),
        transform: Transform3 {
            translation: [0.2, 0.0, 0.3],
            rotation: [1.0, 0.0, 0.0, 0.0],
        },
    };
    writer
        .write(tf_static, 1, &StampedTransform::encode_tf(&[mount]))
        .unwrap();
    for k in 1..=3i64 {
        let stamp = k * 100_000_000;
        let scan = LaserScanMsg {
            header: header(stamp, "/laser"),
            angle_min: -1.5,
            angle_increment: 0.5,
            range_max: 30.0,
            ranges: vec![1.0; 7],
            ..LaserScanMsg::default()
        };
        let odometry = StampedTransform {
            header: header(stamp, "odom"),
            child_frame: "base_link".into(),
            transform: Transform3::default(),
        };
        writer.write(scans, stamp as u64, &scan.encode()).unwrap();
        writer
            .write(odom, stamp as u64, &odometry.encode_odometry())
            .unwrap();
    }
    writer.finish().unwrap();
    let frames: Vec<Frame> = load_bag(&path, &BagOptions::default())
        .frames()
        .map(|f| f.into_owned())
        .collect();
    assert_eq!(frames.len(), 3);
    let s = scan(&frames[0]);
    // Beam k at −1.5 + 0.5·k in the laser's frame points at 1.5 − 0.5·k in the base frame.
    assert_eq!((s.angle_min, s.angle_increment), (1.5, -0.5));
    assert!(
        s.base_from_laser
            .distance_to(&prism_topomap::Pose2::new(0.2, 0.0, 0.0))
            < 1e-12
    );
    assert!(s.base_from_laser.theta.abs() < 1e-12);
}
