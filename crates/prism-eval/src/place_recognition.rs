//! Place recognition, the paper's Table III (Sec. V-A), on a simulated world: frames on a 1 m
//! grid of the free space (cells with the robot's clearance) at yaws 0°, 90°, 180° and 270°;
//! each frame queries the database of the world's other frames, excluding the frames taken at
//! its own spot; a query is a success at k when one of its k nearest descriptors (L2) was
//! taken within 5 m of it. Reports AR@1, AR@5 and the median time per descriptor.

use prism_sim::sensors::SensorConfig;
use prism_sim::world::World;
use prism_topomap::Pose2;
use prism_topomap::place::{FlatIndex, PlaceRecognizer};
use rand::SeedableRng;
use rand::rngs::StdRng;
use serde::Serialize;
use std::time::Instant;

/// Spacing of the query grid, metres.
const GRID_SPACING: f64 = 1.0;
/// A retrieved frame within this distance of the query is a match, metres.
const MATCH_DISTANCE: f64 = 5.0;

/// Table III figures of one recognizer in one world.
#[derive(Clone, Debug, Serialize)]
pub struct PlaceRecognitionResult {
    /// The world's name.
    pub world: String,
    /// The recognizer's name.
    pub recognizer: String,
    /// Queries (frames).
    pub queries: usize,
    /// Average recall at 1.
    pub ar1: f64,
    /// Average recall at 5.
    pub ar5: f64,
    /// Median time to compute one descriptor, milliseconds.
    pub describe_ms_median: f64,
}

/// The frames' poses: a 1 m grid over the cells with the robot's clearance, four yaws each.
pub fn dataset_poses(world: &World) -> Vec<Pose2> {
    prism_sim::spots::grid_poses(world, GRID_SPACING)
}

/// Runs the benchmark for `recognizer` with the sensors of `sensors` (seeded range noise).
pub fn evaluate(
    world: &World,
    recognizer: &dyn PlaceRecognizer,
    sensors: &SensorConfig,
    seed: u64,
) -> PlaceRecognitionResult {
    let poses = dataset_poses(world);
    let mut rng = StdRng::seed_from_u64(seed);
    let mut index = FlatIndex::new(recognizer.dimension());
    let mut descriptors = Vec::with_capacity(poses.len());
    let mut times = Vec::with_capacity(poses.len());
    for pose in &poses {
        let range = sensors.measure(world, *pose, &mut rng);
        let images = sensors.images(world, *pose);
        let started = Instant::now();
        let descriptor = recognizer.describe(&range, &images);
        times.push(started.elapsed().as_secs_f64() * 1e3);
        index.add(&descriptor);
        descriptors.push(descriptor);
    }
    let (mut hits1, mut hits5) = (0usize, 0usize);
    for (query, descriptor) in descriptors.iter().enumerate() {
        // Room for the three other yaws of the same spot, which are excluded.
        let found: Vec<usize> = index
            .search(descriptor, 5 + 4)
            .into_iter()
            .map(|n| n.row)
            .filter(|&row| poses[row].distance_to(&poses[query]) > 1e-6)
            .take(5)
            .collect();
        let near = |row: &usize| poses[*row].distance_to(&poses[query]) <= MATCH_DISTANCE;
        hits1 += usize::from(found.first().is_some_and(near));
        hits5 += usize::from(found.iter().any(near));
    }
    let queries = poses.len().max(1);
    PlaceRecognitionResult {
        world: world.name().to_string(),
        recognizer: recognizer.name().to_string(),
        queries: poses.len(),
        ar1: hits1 as f64 / queries as f64,
        ar5: hits5 as f64 / queries as f64,
        describe_ms_median: crate::run::percentile(&times, 0.5),
    }
}
