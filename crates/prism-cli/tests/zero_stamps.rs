//! Real logs whose stamps are all zero (Örebro, and the Intel excerpt with its stamps
//! removed): the clock falls back on the motion.

mod common;

use prism_cli::metrics::log_metrics;
use prism_cli::run_log::{self, OdometrySource};
use prism_io::LogKind;
use prism_topomap::odometry_noise::NoiseLevel;
use prism_topomap::{Config, Mapper, Mode};
use std::io::Read;
use std::path::{Path, PathBuf};

fn source(seed: u64) -> OdometrySource {
    OdometrySource {
        kind: LogKind::Corrected,
        noise: NoiseLevel::Large,
        seed,
    }
}

/// A copy of the Intel excerpt with every time stamp (IPC and logger) set to zero.
fn intel_excerpt_without_stamps() -> PathBuf {
    let mut text = String::new();
    let file = std::fs::File::open(common::intel_excerpt()).unwrap();
    flate2::read::GzDecoder::new(file)
        .read_to_string(&mut text)
        .unwrap();
    let zeroed: Vec<String> = text
        .lines()
        .map(|line| {
            let mut fields: Vec<&str> = line.split_whitespace().collect();
            let stamped = matches!(fields.first(), Some(&"FLASER" | &"ODOM"));
            if stamped && fields.len() > 3 {
                let n = fields.len();
                fields[n - 1] = "0";
                fields[n - 3] = "0";
            }
            fields.join(" ")
        })
        .collect();
    let dir = std::env::temp_dir().join(format!("prism-zero-stamps-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("intel-excerpt-zero-stamps-corrected.log");
    std::fs::write(&path, zeroed.join("\n")).unwrap();
    path
}

#[test]
fn zero_stamps_of_an_intel_excerpt_are_replaced_by_motion_time() {
    zero_stamps_are_replaced_by_motion_time(&intel_excerpt_without_stamps());
}

#[test]
#[cfg_attr(not(shared_data), ignore = "needs ../shared/data")]
fn zero_stamps_of_orebro_are_replaced_by_motion_time() {
    zero_stamps_are_replaced_by_motion_time(&common::carmen_log("orebro-corrected.log.gz"));
}

/// The clock falls back on the motion, so the odometry noise is synthesized, localization
/// runs every period, and a second run with other noise localizes in the saved map.
fn zero_stamps_are_replaced_by_motion_time(log: &Path) {
    let config = Config::default();
    let loaded = run_log::load(log, source(0), &config.clock).unwrap();
    let frames = loaded.in_memory();
    // Time advances with the motion: strictly, wherever the robot moved.
    assert!(frames.windows(2).all(|pair| pair[1].stamp >= pair[0].stamp));
    let span = frames.last().unwrap().stamp - frames[0].stamp;
    assert!(span > 100.0, "synthesized time span {span} s");
    // The noise model runs on that time: odometry is no longer the reference.
    let drift = frames
        .iter()
        .map(|f| f.truth.unwrap().distance_to(&f.odom_from_base))
        .fold(0.0, f64::max);
    assert!(drift > 0.5, "largest odometry error {drift} m");

    let mut mapper = Mapper::new(config.clone());
    let record = run_log::run(&mut mapper, loaded.frames(), loaded.len(), false, |_, _| {
        Ok(())
    })
    .unwrap();
    let figures = log_metrics(mapper.map(), &record.frames, &record.reference().unwrap());
    eprintln!("{figures:?} {:?}", mapper.stats());
    assert_eq!(figures.components, 1);
    assert!(figures.localized_fraction >= 0.95, "{figures:?}");
    // With every stamp equal, a period in seconds would never come round again.
    assert!(
        mapper.stats().localizations as usize >= frames.len() / 2,
        "{} localizations in {} frames",
        mapper.stats().localizations,
        frames.len()
    );

    let mut localizer =
        Mapper::from_contents(config.clone(), mapper.map_contents(), Mode::Localization).unwrap();
    let second = run_log::load(log, source(3), &config.clock).unwrap();
    let placed = run_log::run(
        &mut localizer,
        second.frames(),
        second.len(),
        false,
        |_, _| Ok(()),
    )
    .unwrap();
    let figures = log_metrics(
        localizer.map(),
        &placed.frames,
        &placed.reference().unwrap(),
    );
    assert!(figures.localized_fraction >= 0.95, "{figures:?}");
}
