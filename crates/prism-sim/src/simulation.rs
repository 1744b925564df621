//! A simulated run: the frames a robot receives along a tour, and the ground truth kept
//! aside for evaluation.

use crate::config::SimConfig;
use crate::tour::Tour;
use crate::world::World;
use prism_topomap::odometry_noise::OdometryNoiser;
use prism_topomap::{Frame, Pose2};
use rand::SeedableRng;
use rand::rngs::StdRng;

/// Ground truth of a run: the free workspace and the true pose of every frame (geodesic
/// distances over the workspace: [`crate::distance::geodesic_from`]).
#[derive(Clone, Debug)]
pub struct GroundTruth {
    /// The true `world_from_base` of every frame.
    pub poses: Vec<Pose2>,
    /// Free workspace raster (`true` = free), row 0 at y = 0.
    pub free: Vec<bool>,
    /// Raster width and height, cells.
    pub dimensions: (usize, usize),
    /// Cell size, metres.
    pub resolution: f64,
}

impl GroundTruth {
    /// The ground truth of `tour` in `world`.
    pub fn new(world: &World, tour: &Tour) -> Self {
        Self {
            poses: tour.poses.clone(),
            free: world.free_raster(),
            dimensions: world.dimensions(),
            resolution: world.resolution(),
        }
    }
}

/// The frames of a tour, produced one at a time (an iterator of [`Frame`] with `truth` set).
pub struct Simulation<'w> {
    world: &'w World,
    poses: Vec<Pose2>,
    config: SimConfig,
    noiser: OdometryNoiser,
    rng: StdRng,
    step: usize,
}

impl<'w> Simulation<'w> {
    /// A run along `tour` in `world`.
    pub fn new(world: &'w World, tour: &Tour, config: SimConfig) -> Self {
        Self {
            world,
            poses: tour.poses.clone(),
            noiser: OdometryNoiser::new(config.noise, config.seed),
            rng: StdRng::seed_from_u64(config.seed.wrapping_add(0x5eed)),
            config,
            step: 0,
        }
    }

    /// Number of frames in the run.
    pub fn len(&self) -> usize {
        self.poses.len()
    }

    /// Whether the run has no frames.
    pub fn is_empty(&self) -> bool {
        self.poses.is_empty()
    }
}

impl Iterator for Simulation<'_> {
    type Item = Frame;

    fn next(&mut self) -> Option<Frame> {
        let truth = *self.poses.get(self.step)?;
        let stamp = Tour::stamp(self.step);
        self.step += 1;
        let sensors = &self.config.sensors;
        Some(Frame {
            stamp,
            odom_from_base: self.noiser.next(stamp, truth),
            range: sensors.measure(self.world, truth, &mut self.rng),
            images: sensors.images(self.world, truth),
            truth: Some(truth),
        })
    }

    fn size_hint(&self) -> (usize, Option<usize>) {
        let left = self.poses.len() - self.step;
        (left, Some(left))
    }
}
