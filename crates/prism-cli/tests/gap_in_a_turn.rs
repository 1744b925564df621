//! A gap in a real log during a turn in place: the dead reckoning across it comes back turned
//! by more than a match along the tracked pose may correct (the tracking jump's cap), and the
//! mapper must find the heading again (a sweep over the heading, global matching, relocalizing
//! in the current location) instead of settling in the nearest local optimum of the wall fit,
//! which would make a false odometry link.

mod common;

use prism_cli::metrics::log_metrics;
use prism_cli::run_log::{self, OdometrySource};
use prism_io::LogKind;
use prism_topomap::odometry_noise::NoiseLevel;
use prism_topomap::pose::{Pose2, wrap_angle};
use prism_topomap::{Config, Mapper};
use std::borrow::Cow;

/// Seconds the log is cut for.
const GAP: f64 = 60.0;
/// Heading error the dead reckoning brings back from the gap, radians: about 2.3 standard
/// deviations of the default model's heading random walk over [`GAP`] (0.025 rad/√s).
const TURN: f64 = 0.45;

/// Runs the Intel excerpt with exact odometry, except that from `gap_at` on the stamps are
/// [`GAP`] seconds later and the odometry increment into `gap_at` is turned by [`TURN`].
/// Returns the mapper's heading error at each frame from `gap_at` on (its pose in its location
/// against the reference pose relative to the location's creation frame) and the figures.
fn run_with_gap(gap_at: usize) -> (Vec<f64>, prism_cli::metrics::LogMetrics) {
    let config = Config::default();
    let source = OdometrySource {
        kind: LogKind::Corrected,
        noise: NoiseLevel::Zero,
        seed: 0,
    };
    let loaded = run_log::load(&common::intel_excerpt(), source, &config.clock).unwrap();
    let mut frames = loaded.in_memory().to_vec();
    let before = frames[gap_at - 1].odom_from_base;
    for frame in &mut frames[gap_at..] {
        frame.stamp += GAP;
        let since = before.between(&frame.odom_from_base);
        frame.odom_from_base = before * Pose2::new(0.0, 0.0, TURN) * since;
    }
    let mut mapper = Mapper::new(config);
    let record = run_log::run(
        &mut mapper,
        frames.iter().map(Cow::Borrowed),
        frames.len(),
        false,
        |_, _| Ok(()),
    )
    .unwrap();
    let truth = record.reference().unwrap();
    let errors = record.frames[gap_at..]
        .iter()
        .zip(&truth[gap_at..])
        .map(|(frame, world_from_base)| {
            let location = mapper.map().location(frame.location.unwrap()).unwrap();
            let world_from_location = truth[location.created_at_frame as usize];
            let reference = world_from_location.between(world_from_base);
            wrap_angle(frame.location_from_base.theta - reference.theta).abs()
        })
        .collect();
    let figures = log_metrics(mapper.map(), &record.frames, &truth);
    (errors, figures)
}

#[test]
fn a_heading_turned_during_a_gap_is_found_again() {
    // The robot turns in place at frames 41-46 of the excerpt.
    let gap_at = 43;
    let (errors, figures) = run_with_gap(gap_at);
    eprintln!("{:?} {figures:?}", &errors[..10]);
    let worst = errors[..5].iter().copied().fold(0.0, f64::max);
    assert!(worst < 0.1, "heading error after the gap {worst} rad");
    assert_eq!(figures.false_edges, 0, "{figures:?}");
}
