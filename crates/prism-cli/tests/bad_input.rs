//! Bad input gives a clear error or a logged skip, never a panic: truncated and garbage logs,
//! NaN and infinite ranges, empty scans, time going backwards, odometry jumps, corrupt maps.

mod common;

use prism_io::{CarmenLog, LogKind};
use prism_topomap::odometry_noise::{NoiseLevel, OdometryNoiser};
use prism_topomap::{Config, Frame, LaserScan, Mapper, Pose2, RangeData, map_file};
use std::io::Write;

fn scan(ranges: Vec<f32>) -> RangeData {
    RangeData::Scan(LaserScan {
        angle_min: -std::f64::consts::FRAC_PI_2,
        angle_increment: std::f64::consts::PI / 180.0,
        ranges,
        range_max: 80.0,
        base_from_laser: Pose2::IDENTITY,
    })
}

fn room_ranges(offset: f64) -> Vec<f32> {
    // A corridor 2 m to each side with a wall 6 m ahead.
    (0..180)
        .map(|k| {
            let angle = -std::f64::consts::FRAC_PI_2 + k as f64 * std::f64::consts::PI / 180.0;
            let to_side = 2.0 / angle.sin().abs().max(1e-6);
            let ahead = (6.0 - offset) / angle.cos().max(1e-6);
            to_side.min(ahead) as f32
        })
        .collect()
}

#[test]
fn mapper_survives_nan_empty_backwards_and_jumps() {
    let mut mapper = Mapper::new(Config::default());
    let mut frames = Vec::new();
    for k in 0..40 {
        let x = k as f64 * 0.1;
        let mut ranges = room_ranges(x);
        if k % 7 == 3 {
            ranges.iter_mut().step_by(3).for_each(|r| *r = f32::NAN);
            ranges[5] = f32::INFINITY;
            ranges[6] = -1.0;
        }
        if k == 11 {
            ranges.clear(); // an empty scan
        }
        let stamp = if k == 20 { 0.5 } else { k as f64 * 0.2 }; // time goes backwards once
        let odometry = if k == 30 {
            Pose2::new(500.0, 0.0, 0.0)
        } else {
            Pose2::new(x, 0.0, 0.0)
        }; // a jump
        frames.push(Frame {
            stamp,
            odom_from_base: odometry,
            range: scan(ranges),
            images: Vec::new(),
            truth: None,
        });
    }
    frames.push(Frame {
        stamp: f64::NAN,
        odom_from_base: Pose2::new(f64::NAN, 0.0, 0.0),
        range: scan(room_ranges(0.0)),
        images: Vec::new(),
        truth: None,
    });
    let mut errors = 0;
    for frame in &frames {
        match mapper.update(frame) {
            Ok(report) => assert!(report.location_from_base.is_finite()),
            Err(_) => errors += 1,
        }
    }
    assert_eq!(errors, 1, "only the NaN frame is refused");
    assert!(!mapper.map().is_empty());
    assert_eq!(mapper.map().components(), 1);
}

#[test]
fn truncated_and_garbage_logs_are_read_up_to_the_damage() {
    let log_path = common::intel_excerpt();
    let bytes = std::fs::read(&log_path).unwrap();
    let dir = std::env::temp_dir().join(format!("prism-bad-input-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();

    // A gzip stream cut in the middle.
    let cut = dir.join("cut-corrected.log.gz");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    let log = CarmenLog::read(&cut).expect("the part before the cut is usable");
    assert!(log.truncated.is_some());
    assert!(
        log.scans.len() > 50 && log.scans.len() < 300,
        "{}",
        log.scans.len()
    );

    // Garbage lines between good ones.
    let garbage = dir.join("garbage.log");
    let mut file = std::fs::File::create(&garbage).unwrap();
    writeln!(file, "FLASER 180 not numbers at all").unwrap();
    writeln!(file, "\u{0}\u{1}\u{2} binary junk").unwrap();
    let ranges = room_ranges(0.0)
        .iter()
        .map(|r| r.to_string())
        .collect::<Vec<_>>()
        .join(" ");
    writeln!(file, "FLASER 180 {ranges} 0 0 0 0 0 0 1.0 host 1.0").unwrap();
    writeln!(file, "FLASER 180 {ranges} 0.1 0 0 0.1 0 0 1.2 host 1.2").unwrap();
    drop(file);
    let log = CarmenLog::read(&garbage).unwrap();
    assert_eq!(log.scans.len(), 2);
    assert_eq!(log.skipped_lines, 1);
    let frames = log.frames(
        LogKind::Raw,
        &mut OdometryNoiser::new(NoiseLevel::Zero, 0),
        &prism_topomap::clock::ClockConfig::default(),
    );
    let mut mapper = Mapper::new(Config::default());
    for frame in &frames {
        mapper.update(frame).unwrap();
    }

    // Not a log at all.
    let text = dir.join("notes.txt");
    std::fs::write(&text, "just some notes\n").unwrap();
    assert!(
        CarmenLog::read(&text)
            .unwrap_err()
            .to_string()
            .contains("no usable FLASER")
    );
}

#[test]
fn corrupt_map_file_is_a_clear_error_and_does_not_touch_the_saved_map() {
    let dir = std::env::temp_dir().join(format!("prism-corrupt-map-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut mapper = Mapper::new(Config::default());
    for k in 0..5 {
        let frame = Frame {
            stamp: k as f64,
            odom_from_base: Pose2::new(k as f64 * 0.2, 0.0, 0.0),
            range: scan(room_ranges(k as f64 * 0.2)),
            images: Vec::new(),
            truth: None,
        };
        mapper.update(&frame).unwrap();
    }
    let path = dir.join("map.prism");
    map_file::save(&path, &mapper.map_contents()).unwrap();
    let mut bytes = std::fs::read(&path).unwrap();
    let middle = bytes.len() / 2;
    bytes[middle] ^= 0x5a;
    let corrupt = dir.join("corrupt.prism");
    std::fs::write(&corrupt, &bytes).unwrap();
    let error = map_file::load(&corrupt).unwrap_err().to_string();
    assert!(error.contains("corrupt"), "{error}");
    assert!(map_file::load(&dir.join("missing.prism")).is_err());
    assert!(map_file::load(&path).is_ok());
}
