//! `prism-topomap bench soak`: a long simulated run with a planar laser on the large
//! procedural building of `bench scaling`, the exploration tour driven there and back for
//! a given number of frames. Every tenth of the run prints the map's size, the median and
//! p95 update time over that tenth and the process's peak RSS, so that growth in memory or
//! time shows.

use crate::benchmarks::{large_building, there_and_back};
use anyhow::Result;
use prism_sim::sensors::RangeSensor;
use prism_sim::{SimConfig, Simulation, Tour};
use prism_topomap::{Config, Mapper};
use std::time::Instant;

/// One tenth of the run.
struct Row {
    frames: usize,
    locations: usize,
    edges: usize,
    median_ms: f64,
    p95_ms: f64,
    peak_rss_mb: f64,
    elapsed_s: f64,
}

/// Runs `frames` frames and returns the table (Markdown).
pub fn soak_table(config: &Config, frames: usize) -> Result<String> {
    let world = large_building();
    let tour = there_and_back(&Tour::explore(&world)?, |_, poses| poses < frames);
    let mut sim = SimConfig::default();
    sim.sensors.range_sensor = RangeSensor::Laser;
    let mut mapper = Mapper::new(config.clone());
    let tenth = frames.div_ceil(10).max(1);
    let (mut rows, mut window) = (Vec::new(), Vec::with_capacity(tenth));
    let started = Instant::now();
    for (k, frame) in Simulation::new(&world, &tour, sim).enumerate() {
        if let Ok(report) = mapper.update(&frame) {
            window.push((report.update_seconds + report.localization_seconds.unwrap_or(0.0)) * 1e3);
        }
        if (k + 1) % tenth == 0 || k + 1 == frames {
            let row = Row {
                frames: k + 1,
                locations: mapper.map().len(),
                edges: mapper.map().edge_count(),
                median_ms: prism_eval::run::percentile(&window, 0.5),
                p95_ms: prism_eval::run::percentile(&window, 0.95),
                peak_rss_mb: crate::run_log::peak_rss_mb(),
                elapsed_s: started.elapsed().as_secs_f64(),
            };
            eprintln!(
                "soak: {} of {frames} frames, {} locations, peak RSS {:.1} MB",
                row.frames, row.locations, row.peak_rss_mb
            );
            rows.push(row);
            window.clear();
        }
    }
    let mut text = format!(
        "{} ({:.0} m of tour, planar laser, {frames} frames)\n\n| frames | locations | edges | update ms (median, this tenth) | update ms (p95) | peak RSS MB | wall s |\n|---|---|---|---|---|---|---|\n",
        world.name(),
        tour.length(),
    );
    for r in &rows {
        text += &format!(
            "| {} | {} | {} | {:.2} | {:.2} | {:.1} | {:.0} |\n",
            r.frames, r.locations, r.edges, r.median_ms, r.p95_ms, r.peak_rss_mb, r.elapsed_s
        );
    }
    Ok(text)
}
