//! Depth cameras facing 0°, 90°, 180° and 270° at 0.88 m with 90° HFOV (the paper's Habitat
//! robot), their depth images merged into one point cloud in the robot frame.
//!
//! Pixel `(u, v)` looks along `(1, l, h)` in its camera frame (forward, left, up), with
//! `l = −(u + ½ − W/2)/f`, `h = −(v + ½ − H/2)/f`, `f = (W/2)/tan(HFOV/2)`; its depth `D` is
//! the distance along the optical axis, so the point is `D·(1, l, h)` and the horizontal
//! distance to it `D·√(1 + l²)`. Depths outside `[min_depth, max_depth]` give no point.

use super::{noisy, pixel_ray};
use crate::trace::{first_hit, trace_column};
use crate::world::World;
use prism_topomap::{PointCloud, Pose2};
use rand::rngs::StdRng;
use serde::{Deserialize, Serialize};

/// Parameters of the depth-camera rig.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(default)]
pub struct DepthCameras {
    /// Image width, pixels.
    pub width: usize,
    /// Image height, pixels.
    pub height: usize,
    /// Horizontal field of view, degrees.
    pub hfov_deg: f64,
    /// Height of the cameras above the floor, metres.
    pub mount_height: f64,
    /// Yaw of each camera in the robot frame, degrees.
    pub yaws_deg: Vec<f64>,
    /// Nearest valid depth, metres.
    pub min_depth: f64,
    /// Farthest valid depth, metres.
    pub max_depth: f64,
    /// Depth noise standard deviation per metre of depth.
    pub depth_noise_std: f64,
}

impl Default for DepthCameras {
    fn default() -> Self {
        Self {
            width: 128,
            height: 72,
            hfov_deg: 90.0,
            mount_height: 0.88,
            yaws_deg: vec![0.0, 90.0, 180.0, 270.0],
            min_depth: 0.1,
            max_depth: 10.0,
            depth_noise_std: 0.005,
        }
    }
}

impl DepthCameras {
    /// The merged cloud at `world_from_base`, robot frame, origin at the mount height.
    pub fn cloud(&self, world: &World, world_from_base: Pose2, rng: &mut StdRng) -> PointCloud {
        let hfov = self.hfov_deg.to_radians();
        let origin = [world_from_base.x, world_from_base.y];
        let mut points = Vec::with_capacity(self.width * self.height * self.yaws_deg.len());
        for yaw in self.yaws_deg.iter().map(|y| y.to_radians()) {
            let (sin, cos) = yaw.sin_cos();
            for u in 0..self.width {
                let (left, _) = pixel_ray(u, 0, self.width, self.height, hfov);
                let across = (1.0 + left * left).sqrt();
                let azimuth = world_from_base.theta + yaw + left.atan();
                let trace = trace_column(world, origin, azimuth, self.max_depth * across);
                for v in 0..self.height {
                    let (_, up) = pixel_ray(u, v, self.width, self.height, hfov);
                    let Some(hit) = first_hit(
                        world,
                        &trace,
                        self.mount_height,
                        up / across,
                        self.max_depth * across,
                    ) else {
                        continue;
                    };
                    let depth = noisy(
                        hit.distance / across,
                        self.depth_noise_std * hit.distance,
                        rng,
                    );
                    if !(self.min_depth..=self.max_depth).contains(&depth) {
                        continue;
                    }
                    // Camera frame (forward, left, up) → robot frame.
                    let (forward, side) = (depth, depth * left);
                    points.push([
                        (cos * forward - sin * side) as f32,
                        (sin * forward + cos * side) as f32,
                        (depth * up) as f32,
                    ]);
                }
            }
        }
        PointCloud { points }
    }
}
