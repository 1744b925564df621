//! One mapping run of the evaluation matrix: simulate a tour of a world at a noise level and
//! seed, feed the frames to the mapper, and measure the map (Table V) and the run's cost
//! (Table VI).

use crate::mapping_quality::{MappingQuality, evaluate_map};
use prism_sim::world::World;
use prism_sim::{SimConfig, Simulation, Tour};
use prism_topomap::graph::TopoMap;
use prism_topomap::mapper::Event;
use prism_topomap::odometry_noise::NoiseLevel;
use prism_topomap::{Config, Mapper};
use serde::Serialize;
use std::time::Instant;

/// What to run.
#[derive(Clone, Debug, Serialize)]
pub struct RunSpec {
    /// The world's spec (`procedural:0`, a plan path, …).
    pub world: String,
    /// Odometry noise level.
    pub noise: NoiseLevel,
    /// Seed of the odometry and range noise.
    pub seed: u64,
}

/// The figures of one run.
#[derive(Clone, Debug, Serialize)]
pub struct RunResult {
    /// What was run.
    pub spec: RunSpec,
    /// The world's name.
    pub world_name: String,
    /// Table V.
    pub quality: MappingQuality,
    /// Frames mapped.
    pub frames: usize,
    /// Median map update time (without localization), milliseconds.
    pub update_ms_median: f64,
    /// 95th percentile of the update time, milliseconds.
    pub update_ms_p95: f64,
    /// Median time of the frames that closed a loop (update + localization), milliseconds.
    pub loop_closure_ms_median: Option<f64>,
    /// Loop closures.
    pub loop_closures: u64,
    /// Map file size, bytes (the saved map, compressed).
    pub map_bytes: usize,
    /// Mapping frames per second (simulation included).
    pub frames_per_second: f64,
}

/// Runs `spec` in `world` with the mapper configuration `config`; `on_frame(done, total)` is
/// called after every frame (progress). Returns the figures and the map.
pub fn run_mapping(
    spec: &RunSpec,
    world: &World,
    config: &Config,
    spl_pairs: usize,
    mut on_frame: impl FnMut(usize, usize),
) -> Result<(RunResult, TopoMap), prism_sim::tour::TourError> {
    let tour = Tour::explore(world)?;
    let sim_config = SimConfig {
        noise: spec.noise,
        seed: spec.seed,
        ..SimConfig::default()
    };
    let mut mapper = Mapper::new(config.clone());
    let (mut update, mut closures) = (Vec::new(), Vec::new());
    let started = Instant::now();
    let total = tour.poses.len();
    for (done, frame) in Simulation::new(world, &tour, sim_config).enumerate() {
        match mapper.update(&frame) {
            Ok(report) => {
                update.push(report.update_seconds * 1e3);
                if report
                    .events
                    .iter()
                    .any(|e| matches!(e, Event::LoopClosure { .. }))
                {
                    let localization = report.localization_seconds.unwrap_or(0.0);
                    closures.push((report.update_seconds + localization) * 1e3);
                }
            }
            Err(error) => tracing::warn!("{error}; frame skipped"),
        }
        on_frame(done + 1, total);
    }
    let wall = started.elapsed().as_secs_f64();
    let map_bytes = prism_topomap::map_file::encode(&mapper.map_contents())
        .map(|bytes| bytes.len())
        .unwrap_or(0);
    let quality = evaluate_map(mapper.map(), world, &tour.poses, spl_pairs, spec.seed);
    let result = RunResult {
        spec: spec.clone(),
        world_name: world.name().to_string(),
        quality,
        frames: total,
        update_ms_median: percentile(&update, 0.5),
        update_ms_p95: percentile(&update, 0.95),
        loop_closure_ms_median: (!closures.is_empty()).then(|| percentile(&closures, 0.5)),
        loop_closures: mapper.stats().loop_closures,
        map_bytes,
        frames_per_second: total as f64 / wall.max(1e-9),
    };
    Ok((result, mapper.map().clone()))
}

/// The `q`-quantile (nearest rank) of a sample; 0 when empty.
pub fn percentile(values: &[f64], q: f64) -> f64 {
    if values.is_empty() {
        return 0.0;
    }
    let mut sorted = values.to_vec();
    sorted.sort_by(f64::total_cmp);
    let rank = ((q * sorted.len() as f64).ceil() as usize).clamp(1, sorted.len());
    sorted[rank - 1]
}
