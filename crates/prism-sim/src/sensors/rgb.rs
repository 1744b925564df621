//! Front and back RGB cameras: each pixel takes the colour of the surface its ray hits
//! (per-wall tints and stripes, a checkered floor, clutter colours), dimmed with distance as
//! `1/(1 + 0.05·d)`.

use super::pixel_ray;
use crate::trace::{Surface, first_hit, trace_column};
use crate::world::World;
use prism_topomap::{CameraImage, Pose2};
use serde::{Deserialize, Serialize};

/// Parameters of the RGB cameras.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(default)]
pub struct RgbCameras {
    /// Whether images are rendered at all.
    pub enabled: bool,
    /// Image width, pixels.
    pub width: usize,
    /// Image height, pixels.
    pub height: usize,
    /// Horizontal field of view, degrees.
    pub hfov_deg: f64,
    /// Height above the floor, metres.
    pub mount_height: f64,
    /// Farthest rendered surface, metres.
    pub max_distance: f64,
}

impl Default for RgbCameras {
    fn default() -> Self {
        Self {
            enabled: true,
            width: 64,
            height: 48,
            hfov_deg: 90.0,
            mount_height: 0.88,
            max_distance: 20.0,
        }
    }
}

impl RgbCameras {
    /// Name and yaw in the robot frame (radians) of each camera, in the order of `render`.
    pub const CAMERAS: [(&'static str, f64); 2] = [("front", 0.0), ("back", std::f64::consts::PI)];

    /// The `front` and `back` images at `world_from_base`.
    pub fn render(&self, world: &World, world_from_base: Pose2) -> Vec<CameraImage> {
        if !self.enabled || self.width == 0 || self.height == 0 {
            return Vec::new();
        }
        Self::CAMERAS
            .into_iter()
            .map(|(name, yaw)| self.render_one(world, world_from_base, name, yaw))
            .collect()
    }

    fn render_one(
        &self,
        world: &World,
        world_from_base: Pose2,
        name: &str,
        yaw: f64,
    ) -> CameraImage {
        let hfov = self.hfov_deg.to_radians();
        let mut rgb = vec![0u8; self.width * self.height * 3];
        let origin = [world_from_base.x, world_from_base.y];
        for u in 0..self.width {
            let (left, _) = pixel_ray(u, 0, self.width, self.height, hfov);
            let across = (1.0 + left * left).sqrt();
            let azimuth = world_from_base.theta + yaw + left.atan();
            let trace = trace_column(world, origin, azimuth, self.max_distance);
            for v in 0..self.height {
                let (_, up) = pixel_ray(u, v, self.width, self.height, hfov);
                let colour = match first_hit(
                    world,
                    &trace,
                    self.mount_height,
                    up / across,
                    self.max_distance,
                ) {
                    None => [0, 0, 0],
                    Some(hit) => {
                        let point = [
                            origin[0] + hit.distance * azimuth.cos(),
                            origin[1] + hit.distance * azimuth.sin(),
                        ];
                        let base = match hit.surface {
                            Surface::Wall => world.wall_colour(point, hit.z),
                            Surface::Floor => world.floor_colour(point, false),
                            Surface::Ceiling => world.floor_colour(point, true),
                            Surface::Clutter(k) => world.clutter()[k as usize].colour,
                        };
                        let dim = 1.0 / (1.0 + 0.05 * hit.distance);
                        base.map(|c| (f64::from(c) * dim) as u8)
                    }
                };
                let offset = (v * self.width + u) * 3;
                rgb[offset..offset + 3].copy_from_slice(&colour);
            }
        }
        CameraImage {
            name: name.to_string(),
            width: self.width as u32,
            height: self.height as u32,
            rgb,
        }
    }
}
