//! A real log whose stamps are all zero (Örebro): the clock falls back on the motion, so the
//! odometry noise is synthesized, localization runs every period, and a second run with
//! other noise localizes in the saved map.

mod common;

use prism_cli::metrics::log_metrics;
use prism_cli::run_log::{self, OdometrySource};
use prism_io::LogKind;
use prism_topomap::odometry_noise::NoiseLevel;
use prism_topomap::{Config, Mapper, Mode};

fn source(seed: u64) -> OdometrySource {
    OdometrySource {
        kind: LogKind::Corrected,
        noise: NoiseLevel::Large,
        seed,
    }
}

#[test]
fn zero_stamps_are_replaced_by_motion_time_for_noise_localization_and_relocalization() {
    let Some(log) = common::carmen_log("orebro-corrected.log.gz") else {
        return;
    };
    let config = Config::default();
    let loaded = run_log::load(&log, source(0), &config.clock).unwrap();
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
    let second = run_log::load(&log, source(3), &config.clock).unwrap();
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
