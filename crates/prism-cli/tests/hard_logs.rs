//! The core mapper targets (components, false edges, localized share, revisit reuse, as
//! `eval-log` and `tools/check_log_run.py` define them) on the two shared logs the mapper
//! found hardest, one seed each at large odometry noise, so that the figures cannot slip back
//! unnoticed: freiburg-campus (outdoors, no usable stamps, a location every few frames, where
//! dead-reckoned odometry links are the usual false edge) and fhw (where localization in a
//! saved map once failed and revisit reuse has the least margin indoors).

mod common;

use prism_cli::metrics::{LogMetrics, log_metrics};
use prism_cli::run_log;
use prism_topomap::graph::TopoMap;
use prism_topomap::{Config, Mapper};

/// The figures of mapping a shared CARMEN log with the default configuration.
fn mapped(name: &str, seed: u64) -> LogMetrics {
    let config = Config::default();
    let source = common::large_noise(seed);
    let loaded = run_log::load(&common::carmen_log(name), source, &config.clock).unwrap();
    let mut mapper = Mapper::new(config);
    let record = run_log::run(&mut mapper, loaded.frames(), loaded.len(), false, |_, _| {
        Ok(())
    })
    .unwrap();
    let figures = log_metrics(mapper.map(), &record.frames, &record.reference().unwrap());
    eprintln!("{name} seed {seed}: {figures:?}");
    assert_no_copies(mapper.map());
    figures
}

/// No location is a copy of another: each was made at its own frame.
fn assert_no_copies(map: &TopoMap) {
    let mut frames: Vec<u64> = map.locations().iter().map(|l| l.created_at_frame).collect();
    frames.sort_unstable();
    let copies = frames.windows(2).filter(|pair| pair[0] == pair[1]).count();
    assert_eq!(copies, 0, "{copies} locations made at the frame of another");
}

/// One connected graph, no false edge, nearly every frame placed, and at least
/// `revisit_reuse` of the revisit frames in an old location.
fn assert_meets_targets(figures: &LogMetrics, revisit_reuse: f64) {
    assert_eq!(figures.components, 1, "{figures:?}");
    assert_eq!(figures.false_edges, 0, "{figures:?}");
    assert!(figures.localized_fraction >= 0.95, "{figures:?}");
    assert!(figures.revisit_reuse >= revisit_reuse, "{figures:?}");
}

#[test]
#[cfg_attr(not(shared_data), ignore = "needs ../shared/data")]
fn freiburg_campus_meets_the_outdoor_targets() {
    let figures = mapped("freiburg-campus-corrected.log.gz", 0);
    assert_meets_targets(&figures, 0.60);
}

#[test]
#[cfg_attr(not(shared_data), ignore = "needs ../shared/data")]
fn fhw_meets_the_indoor_targets() {
    let figures = mapped("fhw-corrected.log.gz", 0);
    assert_meets_targets(&figures, 0.80);
}
