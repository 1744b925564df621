//! One sensor frame, the unit of input of [`crate::Mapper::update`].
//!
//! Range data is expressed in the robot (`base`) frame: x forward, y left, z up.

use crate::pose::Pose2;

/// A planar laser scan: beam `k` points at `angle_min + k·angle_increment` (radians, base frame).
#[derive(Clone, Debug, Default)]
pub struct LaserScan {
    /// Angle of the first beam, radians.
    pub angle_min: f64,
    /// Angle between consecutive beams, radians.
    pub angle_increment: f64,
    /// Measured ranges, metres; non-finite or out-of-range values mean "no return".
    pub ranges: Vec<f32>,
    /// Readings at or beyond this value are "no return", metres.
    pub range_max: f32,
    /// Mounting pose of the sensor in the robot frame (`base_from_laser`).
    pub base_from_laser: Pose2,
}

impl LaserScan {
    /// Beam angle of reading `index` in the laser frame.
    pub fn beam_angle(&self, index: usize) -> f64 {
        self.angle_min + index as f64 * self.angle_increment
    }

    /// Number of valid returns (finite, positive, below `range_max`).
    pub fn valid_returns(&self) -> usize {
        self.ranges
            .iter()
            .filter(|r| r.is_finite() && **r > 0.0 && **r < self.range_max)
            .count()
    }
}

/// A 3D point cloud in the robot frame, metres.
#[derive(Clone, Debug, Default)]
pub struct PointCloud {
    /// Points `[x, y, z]`; points with a non-finite coordinate are dropped by consumers.
    pub points: Vec<[f32; 3]>,
}

impl PointCloud {
    /// Keeps the first point of every cubic voxel of side `voxel` metres (all points when
    /// `voxel` ≤ 0); points with a non-finite coordinate are dropped.
    pub fn voxel_downsample(&self, voxel: f64) -> PointCloud {
        let finite = |p: &&[f32; 3]| p.iter().all(|v| v.is_finite());
        if voxel.is_nan() || voxel <= 0.0 {
            return PointCloud {
                points: self.points.iter().filter(finite).copied().collect(),
            };
        }
        let mut seen = std::collections::HashSet::with_capacity(self.points.len());
        let points = self
            .points
            .iter()
            .filter(finite)
            .filter(|p| seen.insert(p.map(|v| (f64::from(v) / voxel).floor() as i64)))
            .copied()
            .collect();
        PointCloud { points }
    }
}

/// The range measurement of a frame.
#[derive(Clone, Debug)]
pub enum RangeData {
    /// A 2D laser scan.
    Scan(LaserScan),
    /// A 3D point cloud (LiDAR or merged depth cameras).
    Cloud(PointCloud),
}

/// An 8-bit RGB camera image, row-major, 3 bytes a pixel.
#[derive(Clone, Debug, Default)]
pub struct CameraImage {
    /// Camera name, e.g. `front` or `back`.
    pub name: String,
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// `width · height · 3` bytes, RGB, top row first.
    pub rgb: Vec<u8>,
}

/// Everything the mapper receives at one time step.
#[derive(Clone, Debug)]
pub struct Frame {
    /// Time of the measurement, seconds.
    pub stamp: f64,
    /// Odometry pose of the robot (`odom_from_base`); only its increments are used.
    pub odom_from_base: Pose2,
    /// The range measurement.
    pub range: RangeData,
    /// Camera images taken with the range data (may be empty); place recognizers that use
    /// appearance read them.
    pub images: Vec<CameraImage>,
    /// Reference pose (`world_from_base`) kept for evaluation and pictures only.
    /// **No decision of the mapper reads it.**
    pub truth: Option<Pose2>,
}
