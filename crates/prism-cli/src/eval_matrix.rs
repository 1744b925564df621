//! `prism-topomap eval`: the mapping-quality matrix (worlds × noise levels × seeds) run in
//! parallel, printed as the paper's Table V (Markdown) and saved as JSON, with one picture per
//! run (the graph over the true plan).

use crate::plan_picture::draw_over_plan;
use anyhow::{Context, Result};
use indicatif::{ProgressBar, ProgressStyle};
use prism_eval::{RunResult, RunSpec, run_mapping};
use prism_topomap::Config;
use prism_topomap::odometry_noise::NoiseLevel;
use std::path::Path;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};

/// The default evaluation worlds: procedural seeds 0–2 and the two built-in HouseExpo plans
/// (`prism_sim::world::house_expo::BUILT_IN`), so that every clone and installed binary
/// evaluates the same five.
pub fn default_worlds() -> Vec<String> {
    let procedural = (0..3).map(|s| format!("procedural:{s}"));
    let built_in = prism_sim::world::house_expo::BUILT_IN
        .iter()
        .map(|(id, _)| format!("house_expo:{id}"));
    procedural.chain(built_in).collect()
}

/// A run's result or error, `None` until it has run.
type Outcome = Option<Result<RunResult, String>>;

/// Runs every combination on `jobs` threads; writes `out/results.json` and one picture per
/// run; returns the results in matrix order.
pub fn run_matrix(
    config: &Config,
    worlds: &[String],
    noises: &[NoiseLevel],
    seeds: &[u64],
    spl_pairs: usize,
    jobs: usize,
    out: &Path,
) -> Result<Vec<RunResult>> {
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let mut specs = Vec::new();
    for world in worlds {
        for &noise in noises {
            for &seed in seeds {
                specs.push(RunSpec {
                    world: world.clone(),
                    noise,
                    seed,
                });
            }
        }
    }
    let bar = ProgressBar::new(specs.len() as u64);
    bar.set_style(
        ProgressStyle::with_template(
            "{spinner} [{elapsed_precise}] {bar:40} {pos}/{len} runs {msg}",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let frames_done = Arc::new(AtomicU64::new(0));
    let next = Arc::new(Mutex::new(0usize));
    let results: Arc<Mutex<Vec<Outcome>>> = Arc::new(Mutex::new(vec![None; specs.len()]));
    std::thread::scope(|scope| {
        for _ in 0..jobs.max(1) {
            scope.spawn(|| {
                loop {
                    let index = {
                        let mut next = next.lock().unwrap_or_else(|e| e.into_inner());
                        let index = *next;
                        *next += 1;
                        index
                    };
                    let Some(spec) = specs.get(index) else {
                        break;
                    };
                    let outcome = run_one(config, spec, spl_pairs, out, &frames_done, &bar);
                    results.lock().unwrap_or_else(|e| e.into_inner())[index] =
                        Some(outcome.map_err(|e| format!("{e:#}")));
                    bar.inc(1);
                }
            });
        }
    });
    bar.finish_and_clear();
    let results = Arc::try_unwrap(results)
        .map_err(|_| anyhow::anyhow!("worker threads still hold the results"))?
        .into_inner()
        .unwrap_or_else(|e| e.into_inner());
    let mut finished = Vec::new();
    for (spec, result) in specs.iter().zip(results) {
        match result {
            Some(Ok(result)) => finished.push(result),
            Some(Err(error)) => eprintln!(
                "{} {:?} seed {}: {error}",
                spec.world, spec.noise, spec.seed
            ),
            None => eprintln!(
                "{} {:?} seed {}: not run",
                spec.world, spec.noise, spec.seed
            ),
        }
    }
    let path = out.join("results.json");
    std::fs::write(&path, serde_json::to_string_pretty(&finished)?)
        .with_context(|| format!("writing {}", path.display()))?;
    Ok(finished)
}

fn run_one(
    config: &Config,
    spec: &RunSpec,
    spl_pairs: usize,
    out: &Path,
    frames_done: &AtomicU64,
    bar: &ProgressBar,
) -> Result<RunResult> {
    let sim = prism_sim::SimConfig {
        seed: spec.seed,
        ..prism_sim::SimConfig::default()
    };
    let world = crate::sim_run::load_world(&spec.world, None, &sim)?;
    let (result, map) = run_mapping(spec, &world, config, spl_pairs, |_, _| {
        let done = frames_done.fetch_add(1, Ordering::Relaxed) + 1;
        if done.is_multiple_of(200) {
            bar.set_message(format!("{done} frames mapped"));
        }
    })?;
    let picture = out.join(format!(
        "{}-{}-{}.png",
        world.name(),
        noise_name(spec.noise),
        spec.seed
    ));
    draw_over_plan(&map, &world, &picture)?;
    Ok(result)
}

/// `zero`, `medium` or `large`.
pub fn noise_name(noise: NoiseLevel) -> &'static str {
    match noise {
        NoiseLevel::Zero => "zero",
        NoiseLevel::Medium => "medium",
        NoiseLevel::Large => "large",
    }
}

/// Table V as Markdown: one row per run, then the mean per noise level.
pub fn quality_table(results: &[RunResult]) -> String {
    let mut text = String::from(
        "| world | noise | seed | N_comp | coverage | SPL | inconsistent edges | locations | locations / 100 m | trajectory m |\n|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for r in results {
        let q = &r.quality;
        text += &format!(
            "| {} | {} | {} | {} | {:.3} | {:.3} | {} | {} | {:.1} | {:.0} |\n",
            r.world_name,
            noise_name(r.spec.noise),
            r.spec.seed,
            q.n_comp,
            q.coverage,
            q.spl,
            q.inconsistent_edges,
            q.locations,
            q.locations_per_100m,
            q.trajectory_length
        );
    }
    text += "\n| noise | runs | N_comp (mean) | coverage (mean) | SPL (mean) | inconsistent edges (total) |\n|---|---|---|---|---|---|\n";
    for noise in [NoiseLevel::Zero, NoiseLevel::Medium, NoiseLevel::Large] {
        let rows: Vec<_> = results.iter().filter(|r| r.spec.noise == noise).collect();
        if rows.is_empty() {
            continue;
        }
        let mean = |f: &dyn Fn(&RunResult) -> f64| {
            rows.iter().map(|r| f(r)).sum::<f64>() / rows.len() as f64
        };
        text += &format!(
            "| {} | {} | {:.2} | {:.3} | {:.3} | {} |\n",
            noise_name(noise),
            rows.len(),
            mean(&|r| r.quality.n_comp as f64),
            mean(&|r| r.quality.coverage),
            mean(&|r| r.quality.spl),
            rows.iter()
                .map(|r| r.quality.inconsistent_edges)
                .sum::<usize>()
        );
    }
    text
}

/// Table VI as Markdown: the cost of each run.
pub fn performance_table(results: &[RunResult], peak_rss_mb: f64) -> String {
    let mut text = format!(
        "Peak RSS of the whole evaluation process: {peak_rss_mb:.0} MB.\n\n| world | noise | seed | frames | update ms (median) | update ms (p95) | loop closure ms (median) | map size kB | frames/s |\n|---|---|---|---|---|---|---|---|---|\n"
    );
    for r in results {
        text += &format!(
            "| {} | {} | {} | {} | {:.2} | {:.2} | {} | {:.1} | {:.0} |\n",
            r.world_name,
            noise_name(r.spec.noise),
            r.spec.seed,
            r.frames,
            r.update_ms_median,
            r.update_ms_p95,
            r.loop_closure_ms_median
                .map_or("–".to_string(), |v| format!("{v:.1}")),
            r.map_bytes as f64 / 1e3,
            r.frames_per_second
        );
    }
    text
}
