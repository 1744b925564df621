//! Scan matching, the paper's Table IV (Sec. V-B), on pairs sampled as during mapping.
//!
//! Along a tour, a frame becomes a "location" when it is 2.5 m or more from the last one (the
//! mapper's spacing); every [`QUERY_STRIDE`]-th frame queries the earlier locations by place
//! recognition and each of its `top_k` candidates gives a pair (current grid, location grid),
//! with its true transform `location_from_current`, the IoU of the two grids under it, and the
//! odometry guess. Candidates are often several metres away, and some are false. A method is
//! correct on a pair when it returns a transform within 0.5 m of the truth; precision is the
//! share of correct among returned transforms; recall at IoU > τ is the share of pairs with
//! IoU > τ that it gets right.

mod icp;
mod nearest;
mod ransac;

use nearest::NearestPoints;
use prism_sim::world::World;
use prism_sim::{SimConfig, Simulation, Tour};
use prism_topomap::config::{Config, MatcherConfig};
use prism_topomap::mapper::gates::{self, Drift};
use prism_topomap::matching::{Alignment, PoseRegion, ScanMatcher};
use prism_topomap::place::{FlatIndex, PlaceRecognizer, ScanContext};
use prism_topomap::{Cell, LocalGrid, PackedGrid, Pose2};
use serde::Serialize;
use std::path::Path;
use std::sync::Arc;
use std::time::Instant;

/// Frames between two queries.
const QUERY_STRIDE: usize = 15;
/// Spacing of the locations, metres.
const LOCATION_SPACING: f64 = 2.5;
/// A returned transform within this of the truth is correct, metres.
const CORRECT_DISTANCE: f64 = 0.5;

/// One pair: a current frame's grid and a candidate location's grid.
#[derive(Clone)]
pub struct MatchPair {
    /// The location's grid.
    pub location: Arc<PackedGrid>,
    /// The current frame's grid.
    pub current: Arc<PackedGrid>,
    /// True `location_from_current`.
    pub truth: Pose2,
    /// `location_from_current` by odometry.
    pub odometry_guess: Pose2,
    /// IoU of the two grids under the true transform.
    pub iou: f64,
    /// Odometry run between the two frames (what the mapper's drift gate allows for).
    pub since: Drift,
}

/// Samples pairs along `tour` in `world`.
pub fn sample_pairs(
    world: &World,
    tour: &Tour,
    sim: &SimConfig,
    config: &Config,
) -> Vec<MatchPair> {
    let recognizer = ScanContext::new(&config.place_recognition);
    let mut index = FlatIndex::new(recognizer.dimension());
    // Each location's grid, true pose, odometry pose, odometer and stamp.
    let mut locations: Vec<(Arc<PackedGrid>, Pose2, Pose2, f64, f64)> = Vec::new();
    let mut pairs = Vec::new();
    let mut odometer = 0.0;
    let mut previous_odometry: Option<Pose2> = None;
    for (k, frame) in Simulation::new(world, tour, sim.clone()).enumerate() {
        let truth = frame.truth.unwrap_or(Pose2::IDENTITY);
        odometer += previous_odometry.map_or(0.0, |p| p.distance_to(&frame.odom_from_base));
        previous_odometry = Some(frame.odom_from_base);
        let is_location = locations
            .last()
            .is_none_or(|(_, t, _, _, _)| t.distance_to(&truth) >= LOCATION_SPACING);
        let query = k % QUERY_STRIDE == 0 && !locations.is_empty();
        if !is_location && !query {
            continue;
        }
        let grid = LocalGrid::from_range(&frame.range, &config.grid);
        let descriptor = recognizer.describe(&frame.range, &frame.images);
        let packed = Arc::new(PackedGrid::pack(&grid));
        if query {
            for neighbour in index.search(&descriptor, config.place_recognition.top_k) {
                let (location, location_truth, location_odometry, location_odometer, stamp) =
                    &locations[neighbour.row];
                let location_from_current = location_truth.between(&truth);
                let location_grid = location.unpack();
                pairs.push(MatchPair {
                    location: location.clone(),
                    current: packed.clone(),
                    truth: location_from_current,
                    odometry_guess: location_odometry.between(&frame.odom_from_base),
                    iou: location_grid.iou(&grid, location_from_current),
                    since: Drift {
                        travelled: odometer - location_odometer,
                        elapsed: frame.stamp - stamp,
                    },
                });
            }
        }
        if is_location {
            index.add(&descriptor);
            locations.push((packed, truth, frame.odom_from_base, odometer, frame.stamp));
        }
    }
    pairs
}

/// The pairs of the world `spec` (a world spec as `sim` takes it) along its exploration tour,
/// with the default simulation (for the examples that study the matcher on one world).
pub fn world_pairs(
    spec: &str,
    config: &Config,
) -> Result<Vec<MatchPair>, Box<dyn std::error::Error>> {
    let sim = SimConfig::default();
    let world = prism_sim::world::spec::load(spec, None, sim.max_clutter_per_room, sim.seed)?;
    let tour = Tour::explore(&world)?;
    Ok(sample_pairs(&world, &tour, &sim, config))
}

/// Table IV figures of one method.
#[derive(Clone, Debug, Serialize)]
pub struct MethodResult {
    /// The method's name.
    pub method: String,
    /// Pairs tried.
    pub pairs: usize,
    /// Transforms returned.
    pub returned: usize,
    /// Correct transforms returned.
    pub correct: usize,
    /// correct / returned.
    pub precision: f64,
    /// Correct share of the pairs with IoU > 0.5.
    pub recall_iou_05: f64,
    /// Correct share of the pairs with IoU > 0.25.
    pub recall_iou_025: f64,
    /// Median time per pair, milliseconds.
    pub ms_median: f64,
}

/// The methods of Table IV. The ORB matcher is timed as the mapper runs it, with the
/// location's features computed once per location beforehand; it runs as configured
/// (`scan_matching`) and with [`CONSENSUS_SEEDS`] consensus seeds, and each of its rows has a
/// second one that matches as the mapper does for a loop closure: searched in the drift region
/// of the pair's odometry guess and kept only when the mapper accepts it ([`loop_acceptance`]:
/// the loop thresholds and the odometry drift gate).
pub const METHODS: [&str; 7] = [
    "Feature2D-ORB",
    "Feature2D-ORB, loop closure (drift region + acceptance)",
    "Feature2D-ORB + consensus seeds",
    "Feature2D-ORB + consensus seeds, loop closure (drift region + acceptance)",
    "Harris along edge (odometry guess)",
    "ICP (odometry guess)",
    "RANSAC + ICP",
];

/// Consensus seeds of the ORB rows that use them (`consensus_seeds`).
pub const CONSENSUS_SEEDS: usize = 8;

/// Each pair's estimate (if the method returned one) and time in milliseconds, per method.
type Outcomes = Vec<(Option<Pose2>, f64)>;

/// Runs every method on `pairs`, spread over the machine's cores (each pair's timings are
/// taken on one core).
pub fn evaluate(pairs: &[MatchPair], config: &Config) -> Vec<MethodResult> {
    let jobs = std::thread::available_parallelism().map_or(1, |n| n.get());
    let chunk = pairs.len().div_ceil(jobs.max(1)).max(1);
    let mut outcomes: Vec<Outcomes> = vec![Vec::new(); METHODS.len()];
    let parts: Vec<Vec<Outcomes>> = std::thread::scope(|scope| {
        let handles: Vec<_> = pairs
            .chunks(chunk)
            .enumerate()
            .map(|(k, part)| scope.spawn(move || run_methods(part, k * chunk, config)))
            .collect();
        handles
            .into_iter()
            .map(|h| h.join().unwrap_or_else(|_| vec![Vec::new(); METHODS.len()]))
            .collect()
    });
    for part in parts {
        for (all, mut some) in outcomes.iter_mut().zip(part) {
            all.append(&mut some);
        }
    }
    METHODS
        .iter()
        .zip(outcomes)
        .map(|(name, results)| summarise(name, pairs, &results))
        .collect()
}

/// Every method on each pair of `pairs` (the first has index `first`, which seeds RANSAC).
fn run_methods(pairs: &[MatchPair], first: usize, config: &Config) -> Vec<Outcomes> {
    let orb = ScanMatcher::new(config.scan_matching.clone());
    let orb_consensus = ScanMatcher::new(MatcherConfig {
        consensus_seeds: CONSENSUS_SEEDS,
        ..config.scan_matching.clone()
    });
    let along = ScanMatcher::new(config.scan_matching_along_edge.clone());
    let mut outcomes: Vec<Outcomes> = vec![Vec::new(); METHODS.len()];
    for (k, pair) in pairs.iter().enumerate() {
        let k = first + k;
        let (location, current) = (pair.location.unpack(), pair.current.unpack());
        let time = |f: &mut dyn FnMut() -> Option<Pose2>| {
            let started = Instant::now();
            let result = f();
            (result, started.elapsed().as_secs_f64() * 1e3)
        };
        let location_features = orb.features(&location);
        // Each ORB matcher as place recognition runs it (searched everywhere), and as a loop
        // closure runs it: searched in the pair's drift region, then the acceptance.
        // Each row's time includes the current grid's features, computed once per matcher.
        let region = gates::region_around(pair.odometry_guess, pair.since, &config.topomap);
        for (row, matcher) in [(0, &orb), (2, &orb_consensus)] {
            let started = Instant::now();
            let current_features = matcher.features(&current);
            let features_ms = started.elapsed().as_secs_f64() * 1e3;
            for (row, region) in [(row, None), (row + 1, Some(region))] {
                let started = Instant::now();
                let alignment = matcher
                    .align_features_in(
                        &current,
                        &current_features,
                        &location,
                        &location_features,
                        region,
                    )
                    .ok()
                    .filter(|a| region.is_none_or(|r| loop_acceptance(a, &r, config)));
                let ms = features_ms + started.elapsed().as_secs_f64() * 1e3;
                outcomes[row].push((alignment.map(|a| a.candidate_from_reference), ms));
            }
        }
        outcomes[4].push(time(&mut || {
            let features = along.features(&location);
            along
                .align_with_guess(&current, &location, &features, pair.odometry_guess)
                .ok()
                .map(|a| a.candidate_from_reference)
        }));
        outcomes[5].push(time(&mut || {
            let location_points = NearestPoints::new(&location.wall_points());
            icp::icp(
                &current.wall_points(),
                &location_points,
                pair.odometry_guess,
            )
        }));
        outcomes[6].push(time(&mut || {
            let points = location.wall_points();
            let index = NearestPoints::new(&points);
            ransac::ransac_icp(&current.wall_points(), &points, &index, k as u64)
        }));
    }
    outcomes
}

/// The mapper's loop-closure acceptance of a global match: its thresholds
/// ([`gates::passes_loop_thresholds`]) and the odometry drift gate of [`gates::judge`], here
/// the pair's drift `region`.
fn loop_acceptance(alignment: &Alignment, region: &PoseRegion, config: &Config) -> bool {
    gates::passes_loop_thresholds(
        alignment.inliers,
        alignment.score,
        alignment.strict_agreement,
        alignment.ambiguity,
        &config.topomap,
    ) && region.contains(&alignment.candidate_from_reference)
}

fn summarise(name: &str, pairs: &[MatchPair], results: &[(Option<Pose2>, f64)]) -> MethodResult {
    let correct_on = |pair: &MatchPair, estimate: &Option<Pose2>| {
        estimate.is_some_and(|e| e.distance_to(&pair.truth) < CORRECT_DISTANCE)
    };
    let returned = results.iter().filter(|(e, _)| e.is_some()).count();
    let correct = pairs
        .iter()
        .zip(results)
        .filter(|(p, (e, _))| correct_on(p, e))
        .count();
    let recall = |threshold: f64| {
        let (mut total, mut hit) = (0usize, 0usize);
        for (pair, (estimate, _)) in pairs.iter().zip(results) {
            if pair.iou > threshold {
                total += 1;
                hit += usize::from(correct_on(pair, estimate));
            }
        }
        if total == 0 {
            0.0
        } else {
            hit as f64 / total as f64
        }
    };
    let times: Vec<f64> = results.iter().map(|(_, t)| *t).collect();
    MethodResult {
        method: name.to_string(),
        pairs: pairs.len(),
        returned,
        correct,
        precision: if returned == 0 {
            0.0
        } else {
            correct as f64 / returned as f64
        },
        recall_iou_05: recall(0.5),
        recall_iou_025: recall(0.25),
        ms_median: crate::run::percentile(&times, 0.5),
    }
}

/// Writes the pairs for other implementations: `NNNNN_location.png`, `NNNNN_current.png`
/// (grids as grey images: unknown 128, free 255, occupied 0; row = x, column = y, 0.1 m cells)
/// and `pairs.csv` with the true transform, the IoU, the odometry guess and the odometry run
/// between the two frames (metres travelled, seconds elapsed: the drift gate's input).
pub fn export_pairs(pairs: &[MatchPair], folder: &Path) -> std::io::Result<()> {
    std::fs::create_dir_all(folder)?;
    let mut csv = String::from(
        "pair,location_png,current_png,x,y,theta,iou,guess_x,guess_y,guess_theta,travelled,elapsed\n",
    );
    for (k, pair) in pairs.iter().enumerate() {
        let names = [
            format!("{k:05}_location.png"),
            format!("{k:05}_current.png"),
        ];
        for (grid, name) in [(&pair.location, &names[0]), (&pair.current, &names[1])] {
            grid_image(&grid.unpack())
                .save(folder.join(name))
                .map_err(std::io::Error::other)?;
        }
        let (t, g) = (pair.truth, pair.odometry_guess);
        csv += &format!(
            "{k},{},{},{:.4},{:.4},{:.5},{:.4},{:.4},{:.4},{:.5},{:.3},{:.2}\n",
            names[0],
            names[1],
            t.x,
            t.y,
            t.theta,
            pair.iou,
            g.x,
            g.y,
            g.theta,
            pair.since.travelled,
            pair.since.elapsed
        );
    }
    std::fs::write(folder.join("pairs.csv"), csv)
}

fn grid_image(grid: &LocalGrid) -> image::GrayImage {
    let size = grid.geometry().size as u32;
    image::GrayImage::from_fn(size, size, |col, row| {
        image::Luma([match grid.get(row as usize, col as usize) {
            Cell::Unknown => 128,
            Cell::Free => 255,
            Cell::Occupied => 0,
        }])
    })
}
