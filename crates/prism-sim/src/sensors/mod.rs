//! Simulated sensors (Sec. V: the paper's Habitat robot), each with its parameters.
//!
//! Range data is produced in the robot frame (x forward, y left, z up). For the 3D sensors
//! the frame's origin is at the sensor's mount height (0.88 m above the floor by default), as
//! the reference feeds Habitat clouds to the mapper, so the grid's `floor_height` −0.7 m and
//! `ceiling_height` 1.5 m defaults keep walls and clutter and drop floor and ceiling.

mod depth_cameras;
mod laser;
mod lidar;
mod rgb;

pub use depth_cameras::DepthCameras;
pub use laser::Laser;
pub use lidar::Lidar;
pub use rgb::RgbCameras;

use crate::world::World;
use prism_topomap::{CameraImage, Pose2, RangeData};
use rand::rngs::StdRng;
use rand_distr::{Distribution, Normal};
use serde::{Deserialize, Serialize};

/// Which range sensor feeds the mapper.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum RangeSensor {
    /// Four depth cameras merged into one cloud (the paper's setup).
    #[default]
    DepthCameras,
    /// A 16-ring rotating LiDAR.
    Lidar,
    /// A planar laser scanner.
    Laser,
}

impl std::str::FromStr for RangeSensor {
    type Err = String;
    fn from_str(text: &str) -> Result<Self, String> {
        match text {
            "depth_cameras" | "depth-cameras" | "depth" => Ok(Self::DepthCameras),
            "lidar" => Ok(Self::Lidar),
            "laser" => Ok(Self::Laser),
            other => Err(format!(
                "unknown sensor {other:?}: expected depth_cameras, lidar or laser"
            )),
        }
    }
}

/// All sensor parameters.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
#[serde(default)]
pub struct SensorConfig {
    /// The range sensor that feeds the mapper.
    pub range_sensor: RangeSensor,
    /// Depth cameras.
    pub depth_cameras: DepthCameras,
    /// 3D LiDAR.
    pub lidar: Lidar,
    /// 2D laser.
    pub laser: Laser,
    /// Front and back RGB cameras.
    pub rgb: RgbCameras,
}

impl SensorConfig {
    /// The range measurement at `world_from_base`.
    pub fn measure(&self, world: &World, world_from_base: Pose2, rng: &mut StdRng) -> RangeData {
        match self.range_sensor {
            RangeSensor::DepthCameras => {
                RangeData::Cloud(self.depth_cameras.cloud(world, world_from_base, rng))
            }
            RangeSensor::Lidar => RangeData::Cloud(self.lidar.cloud(world, world_from_base, rng)),
            RangeSensor::Laser => RangeData::Scan(self.laser.scan(world, world_from_base, rng)),
        }
    }

    /// The RGB images at `world_from_base` (empty when the cameras are disabled).
    pub fn images(&self, world: &World, world_from_base: Pose2) -> Vec<CameraImage> {
        self.rgb.render(world, world_from_base)
    }
}

/// Gaussian range noise of standard deviation `std` (none when `std` ≤ 0).
pub(crate) fn noisy(value: f64, std: f64, rng: &mut StdRng) -> f64 {
    if std > 0.0 && std.is_finite() {
        Normal::new(0.0, std).map_or(value, |normal| value + normal.sample(rng))
    } else {
        value
    }
}

/// The pinhole ray of pixel `(u, v)` of a `width × height` image with horizontal field of
/// view `hfov`: `(left, up)` per metre forward.
pub(crate) fn pixel_ray(u: usize, v: usize, width: usize, height: usize, hfov: f64) -> (f64, f64) {
    let focal = 0.5 * width as f64 / (0.5 * hfov).tan();
    let left = -((u as f64 + 0.5) - 0.5 * width as f64) / focal;
    let up = -((v as f64 + 0.5) - 0.5 * height as f64) / focal;
    (left, up)
}
