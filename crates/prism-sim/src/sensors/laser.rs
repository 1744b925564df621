//! A planar laser scanner at `mount_height`: beam `k` at `−fov/2 + k·fov/beams` returns the
//! distance to the first wall, or clutter box taller than the scan plane, within `max_range`.

use super::noisy;
use crate::trace::{first_hit, trace_column};
use crate::world::World;
use prism_topomap::{LaserScan, Pose2};
use rand::rngs::StdRng;
use serde::{Deserialize, Serialize};

/// Parameters of the laser.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(default)]
pub struct Laser {
    /// Number of beams.
    pub beams: usize,
    /// Field of view, degrees (centred on the robot's heading).
    pub fov_deg: f64,
    /// Height of the scan plane above the floor, metres.
    pub mount_height: f64,
    /// Farthest valid range, metres.
    pub max_range: f64,
    /// Range noise standard deviation, metres.
    pub range_noise_std: f64,
}

impl Default for Laser {
    fn default() -> Self {
        Self {
            beams: 360,
            fov_deg: 360.0,
            mount_height: 0.3,
            max_range: 20.0,
            range_noise_std: 0.01,
        }
    }
}

impl Laser {
    /// One scan at `world_from_base`; beams without a return read `+∞`.
    pub fn scan(&self, world: &World, world_from_base: Pose2, rng: &mut StdRng) -> LaserScan {
        let fov = self.fov_deg.to_radians();
        let increment = fov / self.beams.max(1) as f64;
        let angle_min = -0.5 * fov;
        let origin = [world_from_base.x, world_from_base.y];
        let ranges = (0..self.beams)
            .map(|k| {
                let angle = angle_min + k as f64 * increment;
                let trace =
                    trace_column(world, origin, world_from_base.theta + angle, self.max_range);
                match first_hit(world, &trace, self.mount_height, 0.0, self.max_range) {
                    Some(hit) => noisy(hit.distance, self.range_noise_std, rng).max(0.0) as f32,
                    None => f32::INFINITY,
                }
            })
            .collect();
        LaserScan {
            angle_min,
            angle_increment: increment,
            ranges,
            range_max: self.max_range as f32,
            base_from_laser: Pose2::IDENTITY,
        }
    }
}
