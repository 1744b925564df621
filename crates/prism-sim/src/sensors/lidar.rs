//! A rotating 3D LiDAR (VLP-16-like): `rings` beams evenly spaced in elevation between
//! `lower_deg` and `upper_deg`, `columns` azimuths per turn. A beam at elevation `ε` and
//! azimuth `α` whose horizontal trace first hits at distance `d` returns range `d/cos ε` and the
//! point `(d cos α, d sin α, d tan ε)` in the robot frame (origin at the mount height).

use super::noisy;
use crate::trace::{first_hit, trace_column};
use crate::world::World;
use prism_topomap::{PointCloud, Pose2};
use rand::rngs::StdRng;
use serde::{Deserialize, Serialize};

/// Parameters of the LiDAR.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(default)]
pub struct Lidar {
    /// Number of rings.
    pub rings: usize,
    /// Lowest ring elevation, degrees.
    pub lower_deg: f64,
    /// Highest ring elevation, degrees.
    pub upper_deg: f64,
    /// Azimuth steps per turn.
    pub columns: usize,
    /// Height above the floor, metres.
    pub mount_height: f64,
    /// Nearest valid range, metres.
    pub min_range: f64,
    /// Farthest valid range, metres.
    pub max_range: f64,
    /// Range noise standard deviation, metres.
    pub range_noise_std: f64,
}

impl Default for Lidar {
    fn default() -> Self {
        Self {
            rings: 16,
            lower_deg: -15.0,
            upper_deg: 15.0,
            columns: 900,
            mount_height: 0.88,
            min_range: 0.3,
            max_range: 30.0,
            range_noise_std: 0.01,
        }
    }
}

impl Lidar {
    /// One full turn at `world_from_base` (the motion during the turn is ignored).
    pub fn cloud(&self, world: &World, world_from_base: Pose2, rng: &mut StdRng) -> PointCloud {
        let origin = [world_from_base.x, world_from_base.y];
        let mut points = Vec::with_capacity(self.rings * self.columns);
        let elevation = |ring: usize| {
            let spread = if self.rings > 1 {
                ring as f64 / (self.rings - 1) as f64
            } else {
                0.5
            };
            (self.lower_deg + spread * (self.upper_deg - self.lower_deg)).to_radians()
        };
        for column in 0..self.columns {
            let alpha = column as f64 / self.columns as f64 * std::f64::consts::TAU;
            let trace = trace_column(world, origin, world_from_base.theta + alpha, self.max_range);
            for ring in 0..self.rings {
                let epsilon = elevation(ring);
                let Some(hit) = first_hit(
                    world,
                    &trace,
                    self.mount_height,
                    epsilon.tan(),
                    self.max_range,
                ) else {
                    continue;
                };
                let range = noisy(hit.distance / epsilon.cos(), self.range_noise_std, rng);
                if !(self.min_range..=self.max_range).contains(&range) {
                    continue;
                }
                let across = range * epsilon.cos();
                points.push([
                    (across * alpha.cos()) as f32,
                    (across * alpha.sin()) as f32,
                    (range * epsilon.sin()) as f32,
                ]);
            }
        }
        PointCloud { points }
    }
}
