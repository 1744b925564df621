//! `prism-topomap bench place|place-logs|matching|scaling`: the paper's Table III (place
//! recognition, on simulated worlds and frame to frame on real logs), Table IV (scan matching against two ICP baselines) and the growth of update time and
//! memory with trajectory length (Table VI), as Markdown.

use crate::run_log::OdometrySource;
use anyhow::{Context, Result};
use prism_eval::matching::{self, MethodResult};
use prism_eval::place_recognition::{self, PlaceRecognitionResult};
use prism_eval::place_recognition_logs::{
    self, Fusion, LogPlaceRecognition, LogQueries, Placement, Retrieval,
};
use prism_io::LogKind;
use prism_sim::world::procedural::{ProceduralConfig, generate};
use prism_sim::{SimConfig, Simulation, Tour};
use prism_topomap::odometry_noise::NoiseLevel;
use prism_topomap::place::ScanContext;
use prism_topomap::{Config, Mapper, Pose2};
use std::path::{Path, PathBuf};

/// The CARMEN logs of a folder, sorted.
pub fn shared_logs(folder: &Path) -> Result<Vec<PathBuf>> {
    let mut logs: Vec<PathBuf> = std::fs::read_dir(folder)
        .with_context(|| format!("listing {}", folder.display()))?
        .filter_map(|entry| entry.ok().map(|e| e.path()))
        .filter(|path| {
            let name = path.file_name().map(|n| n.to_string_lossy().to_string());
            name.is_some_and(|n| {
                [".log", ".log.gz", ".clf", ".clf.gz"]
                    .iter()
                    .any(|e| n.ends_with(e))
            })
        })
        .collect();
    logs.sort();
    Ok(logs)
}

/// The logs `bench place-logs` runs on by default: every log in `../shared/data/carmen`, or,
/// in a checkout without the shared data, the Intel excerpt of the tests.
pub fn default_logs() -> Result<Vec<PathBuf>> {
    let shared = Path::new("../shared/data/carmen");
    if shared.is_dir() {
        return shared_logs(shared);
    }
    let excerpt =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/intel-excerpt-corrected.log.gz");
    eprintln!(
        "note: {} not found; measuring on {}",
        shared.display(),
        excerpt.display()
    );
    Ok(vec![excerpt])
}

/// The best voted frames that `bench place-logs` re-ranks by geometric support.
const VERIFIED_VOTES: usize = 25;

/// Frame-to-frame place recognition on real logs ([`place_recognition_logs`]), for the
/// configured descriptor and for ORB feature votes (`place_recognition.vote_distance`), alone
/// and with their best [`VERIFIED_VOTES`] frames re-ranked by geometric support: one
/// row per log and retrieval, and the pooled figures of each (every query of every log);
/// `fusion_path` > 0 describes each frame fused with the scans of that many metres before it,
/// placed by scan odometry (the along-edge matcher) or, with `by_odometry`, by the odometry
/// alone (large odometry noise, seed 0). With `queries_csv`, each query's outcome is written
/// there too ([`query_outcome_rows`]).
pub fn place_logs_table(
    config: &Config,
    logs: &[PathBuf],
    fusion_path: f64,
    by_odometry: bool,
    queries_csv: Option<&Path>,
) -> Result<String> {
    let recognizer = prism_topomap::place::recognizer(config);
    let matcher = prism_topomap::matching::ScanMatcher::new(config.scan_matching.clone());
    let edge_matcher =
        prism_topomap::matching::ScanMatcher::new(config.scan_matching_along_edge.clone());
    let fusion = Fusion {
        path: fusion_path,
        placement: if by_odometry {
            Placement::Odometry
        } else {
            Placement::ScanOdometry {
                grid: &config.grid,
                matcher: &edge_matcher,
            }
        },
    };
    let retrievals = [
        Retrieval::Descriptor(recognizer.as_ref()),
        Retrieval::Votes {
            grid: &config.grid,
            matcher: &matcher,
            max_distance: config.place_recognition.vote_distance,
            verified: 0,
        },
        Retrieval::Votes {
            grid: &config.grid,
            matcher: &matcher,
            max_distance: config.place_recognition.vote_distance,
            verified: VERIFIED_VOTES,
        },
    ];
    let source = OdometrySource {
        kind: LogKind::Corrected,
        noise: NoiseLevel::Large,
        seed: 0,
    };
    let mut text = String::from(
        "| log | retrieval | queries | AR@1 | AR@5 | AR@25 | AR@5 at random | facing away |\n|---|---|---|---|---|---|---|---|\n",
    );
    let mut pooled = vec![LogPlaceRecognition::default(); retrievals.len()];
    let mut outcomes = String::from(
        "log,retrieval,frame,x,y,theta,first_hit_rank,positives,nearest_positive_m,facing_away\n",
    );
    for log in logs {
        let loaded = crate::run_log::load(log, source, &config.clock)?;
        let name = log
            .file_name()
            .map_or_else(String::new, |n| n.to_string_lossy().to_string());
        let started = std::time::Instant::now();
        let queries = LogQueries::new(loaded.in_memory(), &fusion);
        if fusion_path > 0.0 {
            eprintln!(
                "place recognition on {name}: the scans of the last {fusion_path} m fused, {:.1} s",
                started.elapsed().as_secs_f64()
            );
        }
        for (retrieval, pooled) in retrievals.iter().zip(&mut pooled) {
            let started = std::time::Instant::now();
            let result = place_recognition_logs::evaluate_log(&queries, retrieval);
            eprintln!(
                "place recognition on {name}, {}: {} queries, {:.1} s",
                retrieval.name(),
                result.queries,
                started.elapsed().as_secs_f64()
            );
            text += &place_logs_row(&name, retrieval.name(), &result, false);
            if queries_csv.is_some() {
                outcomes += &query_outcome_rows(&name, retrieval.name(), &result);
            }
            pooled.pool(&result);
        }
    }
    for (retrieval, pooled) in retrievals.iter().zip(&pooled) {
        text += &place_logs_row("**pooled**", retrieval.name(), pooled, true);
    }
    if let Some(path) = queries_csv {
        std::fs::write(path, outcomes).with_context(|| format!("writing {}", path.display()))?;
        eprintln!("each query's outcome written to {}", path.display());
    }
    Ok(text)
}

/// One CSV row per query of `result`: its frame and reference pose, the rank (0: first) of
/// its first matching frame among the 25 retrieved (empty when none), its matching frames, the
/// nearest one's distance and whether it faces away from all of them. The log's name is
/// quoted.
fn query_outcome_rows(log: &str, retrieval: &str, result: &LogPlaceRecognition) -> String {
    result
        .outcomes
        .iter()
        .map(|o| {
            format!(
                "\"{}\",{retrieval},{},{:.4},{:.4},{:.4},{},{},{:.3},{}\n",
                log.replace('"', "\"\""),
                o.frame,
                o.reference.x,
                o.reference.y,
                o.reference.theta,
                o.first_hit
                    .map_or_else(String::new, |rank| rank.to_string()),
                o.positives,
                o.nearest_positive,
                u8::from(o.facing_away)
            )
        })
        .collect()
}

fn place_logs_row(log: &str, retrieval: &str, result: &LogPlaceRecognition, bold: bool) -> String {
    let recall = |value: f64| {
        if bold {
            format!("**{value:.3}**")
        } else {
            format!("{value:.3}")
        }
    };
    format!(
        "| {log} | {retrieval} | {} | {} | {} | {:.3} | {:.3} | {:.2} |\n",
        result.queries,
        recall(result.recall[0]),
        recall(result.recall[1]),
        result.recall[2],
        result.random_recall[1],
        result.facing_away
    )
}

/// A recognizer of Table III and the simulated sensors it is evaluated with.
struct TableRecognizer {
    recognizer: Box<dyn prism_topomap::place::PlaceRecognizer>,
    sensors: prism_sim::sensors::SensorConfig,
    label: String,
}

/// The Table III rows of the learned network in weight file `path`, evaluated with the
/// simulated sensors it was trained with.
fn learned_row(config: &Config, path: &Path) -> Result<TableRecognizer> {
    let bytes = std::fs::read(path).with_context(|| format!("reading {}", path.display()))?;
    let (recognizer, provenance) =
        prism_place_net::LearnedRecognizer::from_weights(&bytes, config.grid.clone())
            .with_context(|| format!("loading {}", path.display()))?;
    let sensors = provenance.sensors.clone();
    let range = match sensors.range_sensor {
        prism_sim::sensors::RangeSensor::Laser => format!("laser {}°", sensors.laser.fov_deg),
        other => format!("{other:?}"),
    };
    let label = format!("{} ({range})", provenance.model.variant.name());
    Ok(TableRecognizer {
        recognizer: Box::new(recognizer),
        sensors,
        label,
    })
}

/// Table III for every world, then the mean: Scan Context with the default sensors (depth
/// cameras), then the network of each weight file in `weights`.
pub fn place_table(
    config: &Config,
    worlds: &[String],
    weights: &[PathBuf],
) -> Result<(String, Vec<PlaceRecognitionResult>)> {
    let mut recognizers = vec![TableRecognizer {
        recognizer: Box::new(ScanContext::new(&config.place_recognition)),
        sensors: SimConfig::default().sensors,
        label: "Scan Context (DepthCameras)".into(),
    }];
    for path in weights {
        recognizers.push(learned_row(config, path)?);
    }
    let mut text = String::from(
        "| world | recognizer | queries | AR@1 | AR@5 | ms per descriptor |\n|---|---|---|---|---|---|\n",
    );
    let mut all = Vec::new();
    for table in &recognizers {
        let mut results = Vec::new();
        for spec in worlds {
            let world = crate::sim_run::load_world(spec, None, &SimConfig::default())?;
            eprintln!("place recognition: {}, {}", world.name(), table.label);
            let mut result =
                place_recognition::evaluate(&world, table.recognizer.as_ref(), &table.sensors, 0);
            result.recognizer = table.label.clone();
            results.push(result);
        }
        for r in &results {
            text += &format!(
                "| {} | {} | {} | {:.3} | {:.3} | {:.2} |\n",
                r.world, r.recognizer, r.queries, r.ar1, r.ar5, r.describe_ms_median
            );
        }
        if !results.is_empty() {
            let n = results.len() as f64;
            let mean =
                |f: fn(&PlaceRecognitionResult) -> f64| results.iter().map(f).sum::<f64>() / n;
            text += &format!(
                "| **mean** | {} | {} | **{:.3}** | **{:.3}** | {:.2} |\n",
                table.label,
                results.iter().map(|r| r.queries).sum::<usize>(),
                mean(|r| r.ar1),
                mean(|r| r.ar5),
                mean(|r| r.describe_ms_median)
            );
        }
        all.extend(results);
    }
    Ok((text, all))
}

/// Table IV over the pairs of every world (large odometry noise, seed 0); exports the pairs
/// when `export` is given.
pub fn matching_table(
    config: &Config,
    worlds: &[String],
    export: Option<&Path>,
) -> Result<(String, Vec<MethodResult>)> {
    let sim = SimConfig::default();
    let mut pairs = Vec::new();
    for spec in worlds {
        let world = crate::sim_run::load_world(spec, None, &SimConfig::default())?;
        let tour = Tour::explore(&world)?;
        let sampled = matching::sample_pairs(&world, &tour, &sim, config);
        eprintln!(
            "scan matching: {} pairs from {}",
            sampled.len(),
            world.name()
        );
        pairs.extend(sampled);
    }
    if let Some(folder) = export {
        matching::export_pairs(&pairs, folder)
            .with_context(|| format!("exporting pairs to {}", folder.display()))?;
        eprintln!("wrote {} pairs to {}", pairs.len(), folder.display());
    }
    let mean_iou = pairs.iter().map(|p| p.iou).sum::<f64>() / pairs.len().max(1) as f64;
    let results = matching::evaluate(&pairs, config);
    let mut text = format!(
        "{} pairs (mean IoU {mean_iou:.2}; {} with IoU > 0.5, {} with IoU > 0.25).\n\n| method | precision | recall@IoU>0.5 | recall@IoU>0.25 | returned | ms per pair (median) |\n|---|---|---|---|---|---|\n",
        pairs.len(),
        pairs.iter().filter(|p| p.iou > 0.5).count(),
        pairs.iter().filter(|p| p.iou > 0.25).count()
    );
    for r in &results {
        text += &format!(
            "| {} | {:.3} | {:.3} | {:.3} | {} | {:.2} |\n",
            r.method, r.precision, r.recall_iou_05, r.recall_iou_025, r.returned, r.ms_median
        );
    }
    Ok((text, results))
}

/// Update time and map memory at 100, 300 and 1000 m of a repeated exploration tour of a
/// large procedural building (two corridors, 28 m long); draws `plot` (PNG).
pub fn scaling_table(config: &Config, plot: &Path) -> Result<String> {
    let world = large_building();
    let long = there_and_back(&Tour::explore(&world)?, |length, _| length < 1000.0);
    let mut mapper = Mapper::new(config.clone());
    let checkpoints = [100.0, 300.0, 1000.0];
    let mut rows = Vec::new();
    let (mut travelled, mut previous, mut window) = (0.0, None::<Pose2>, Vec::new());
    for frame in Simulation::new(&world, &long, SimConfig::default()) {
        let truth = frame.truth.unwrap_or(Pose2::IDENTITY);
        travelled += previous.map_or(0.0, |p| p.distance_to(&truth));
        previous = Some(truth);
        if let Ok(report) = mapper.update(&frame) {
            window.push(report.update_seconds * 1e3);
        }
        if rows.len() < checkpoints.len() && travelled >= checkpoints[rows.len()] - 0.05 {
            let bytes: usize = mapper
                .map()
                .locations()
                .iter()
                .map(|l| l.grid.byte_len() + 4 * l.descriptor.len())
                .sum();
            rows.push((
                checkpoints[rows.len()],
                mapper.map().len(),
                prism_eval::run::percentile(&window, 0.5),
                prism_eval::run::percentile(&window, 0.95),
                bytes as f64 / 1e6,
                crate::run_log::peak_rss_mb(),
            ));
            window.clear();
        }
    }
    let mut text = String::from(
        "| trajectory m | locations | update ms (median, since previous row) | update ms (p95) | map grids MB in memory | peak RSS MB |\n|---|---|---|---|---|---|\n",
    );
    for (length, locations, median, p95, grids, rss) in &rows {
        text += &format!(
            "| {length:.0} | {locations} | {median:.2} | {p95:.2} | {grids:.2} | {rss:.0} |\n"
        );
    }
    crate::plot::line_plot(
        plot,
        "trajectory length (m)",
        &[
            (
                "update ms (median)",
                rows.iter().map(|r| (r.0, r.2)).collect(),
            ),
            ("map grids MB", rows.iter().map(|r| (r.0, r.4)).collect()),
        ],
    )?;
    Ok(text)
}

/// The large procedural building of `bench scaling` and `bench soak`: two 28 m corridors
/// with rooms off them.
pub fn large_building() -> prism_sim::world::World {
    let mut building = ProceduralConfig::new(11);
    building.corridors = Some(2);
    building.corridor_length = [28.0, 28.0];
    generate(&building)
}

/// `tour` driven there and back (turned round at each end) while `keep_going(length,
/// poses)` holds, with the length in metres and the number of poses so far.
pub fn there_and_back(tour: &Tour, mut keep_going: impl FnMut(f64, usize) -> bool) -> Tour {
    let mut poses: Vec<Pose2> = Vec::new();
    let mut forward = true;
    let mut length = 0.0;
    'laps: while !tour.poses.is_empty() {
        let lap: Vec<Pose2> = if forward {
            tour.poses.clone()
        } else {
            tour.poses
                .iter()
                .rev()
                .map(|p| Pose2::new(p.x, p.y, p.theta + std::f64::consts::PI))
                .collect()
        };
        for pose in lap {
            if !keep_going(length, poses.len()) {
                break 'laps;
            }
            if let Some(last) = poses.last() {
                length += last.distance_to(&pose);
            }
            poses.push(pose);
        }
        forward = !forward;
    }
    Tour {
        poses,
        waypoints: tour.waypoints.clone(),
    }
}
