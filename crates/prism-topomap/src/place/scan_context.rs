//! Scan Context (Kim & Kim, IROS 2018), adapted to 2D scans and made rotation invariant for
//! flat L2 retrieval.
//!
//! The plane around the robot is split into `num_rings` rings out to `max_radius` and
//! `num_sectors` sectors. For a 3D cloud a bin holds the greatest height of its points above
//! the lowest point of the cloud (Scan Context's value); a 2D scan has no height, so a bin
//! holds 1 when a return falls in it. A yaw of the robot circularly shifts the sectors, so
//! each ring is summarised by values that a shift does not change: its mean and the
//! magnitudes of its first [`HARMONICS`] discrete Fourier coefficients over the sectors
//! (`|Σ_s b_s e^{-2πi·h·s/S}| / S`). The descriptor is these `num_rings · (1 + HARMONICS)`
//! values, the ring key of Scan Context extended with the harmonics, L2-normalised.

use super::PlaceRecognizer;
use crate::config::PlaceRecognitionConfig;
use crate::frame::CameraImage;
use crate::frame::RangeData;
use std::f64::consts::PI;

/// Fourier harmonics kept per ring.
const HARMONICS: usize = 3;

/// The training-free polar descriptor.
#[derive(Clone, Debug)]
pub struct ScanContext {
    num_rings: usize,
    num_sectors: usize,
    max_radius: f64,
}

impl ScanContext {
    /// A descriptor with the configured bins.
    pub fn new(config: &PlaceRecognitionConfig) -> Self {
        Self {
            num_rings: config.num_rings.max(1),
            num_sectors: config.num_sectors.max(1),
            max_radius: if config.max_radius > 0.0 {
                config.max_radius
            } else {
                15.0
            },
        }
    }

    /// The polar bin matrix, `num_rings × num_sectors`, row-major.
    pub fn polar_bins(&self, range: &RangeData) -> Vec<f32> {
        let mut bins = vec![0f32; self.num_rings * self.num_sectors];
        let mut put = |x: f64, y: f64, value: f32| {
            let radius = x.hypot(y);
            if !(radius.is_finite() && radius < self.max_radius) {
                return;
            }
            let ring = ((radius / self.max_radius) * self.num_rings as f64) as usize;
            let angle = y.atan2(x) + PI;
            let sector =
                ((angle / (2.0 * PI)) * self.num_sectors as f64) as usize % self.num_sectors;
            let bin = &mut bins[ring.min(self.num_rings - 1) * self.num_sectors + sector];
            *bin = bin.max(value);
        };
        match range {
            RangeData::Scan(scan) => {
                for (index, range) in scan.ranges.iter().enumerate() {
                    let range = f64::from(*range);
                    if !range.is_finite() || range <= 0.0 || range >= f64::from(scan.range_max) {
                        continue;
                    }
                    let angle = scan.beam_angle(index) + scan.base_from_laser.theta;
                    put(
                        scan.base_from_laser.x + range * angle.cos(),
                        scan.base_from_laser.y + range * angle.sin(),
                        1.0,
                    );
                }
            }
            RangeData::Cloud(cloud) => {
                let finite = cloud
                    .points
                    .iter()
                    .filter(|p| p.iter().all(|v| v.is_finite()));
                let lowest = finite.clone().map(|p| p[2]).fold(f32::INFINITY, f32::min);
                for point in finite {
                    // A small offset keeps the lowest points distinguishable from empty bins.
                    put(
                        f64::from(point[0]),
                        f64::from(point[1]),
                        point[2] - lowest + 0.1,
                    );
                }
            }
        }
        bins
    }
}

impl PlaceRecognizer for ScanContext {
    fn dimension(&self) -> usize {
        self.num_rings * (1 + HARMONICS)
    }

    fn describe(&self, range: &RangeData, _images: &[CameraImage]) -> Vec<f32> {
        let bins = self.polar_bins(range);
        let sectors = self.num_sectors;
        let mut descriptor = Vec::with_capacity(self.dimension());
        // `(cos φ, sin φ)` of `φ = −2π·h·s / sectors`, harmonic `h` at `(h − 1)·sectors + s`:
        // the same for every ring.
        let twiddles: Vec<(f64, f64)> = (1..=HARMONICS)
            .flat_map(|harmonic| {
                (0..sectors).map(move |s| {
                    let phase = -2.0 * PI * (harmonic * s) as f64 / sectors as f64;
                    (phase.cos(), phase.sin())
                })
            })
            .collect();
        for ring in bins.chunks_exact(sectors) {
            descriptor.push(ring.iter().sum::<f32>() / sectors as f32);
            for harmonic in twiddles.chunks_exact(sectors.max(1)) {
                let (mut re, mut im) = (0.0f64, 0.0f64);
                for (value, (cos, sin)) in ring.iter().zip(harmonic) {
                    re += f64::from(*value) * cos;
                    im += f64::from(*value) * sin;
                }
                descriptor.push((re.hypot(im) / sectors as f64) as f32);
            }
        }
        let norm = descriptor.iter().map(|v| v * v).sum::<f32>().sqrt();
        if norm > 0.0 {
            descriptor.iter_mut().for_each(|v| *v /= norm);
        }
        descriptor
    }

    fn name(&self) -> &'static str {
        "scan_context"
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::frame::{LaserScan, PointCloud};
    use crate::pose::Pose2;

    fn room_cloud(yaw: f64, offset: f64) -> PointCloud {
        let mut cloud = PointCloud::default();
        // A 12 m × 6 m room seen from (offset, 0) with the robot turned by `yaw`.
        let base_from_world = Pose2::new(offset, 0.0, yaw).inverse();
        for k in 0..400 {
            let t = k as f64 / 400.0;
            for wall in [
                [-6.0 + 12.0 * t, -3.0],
                [-6.0 + 12.0 * t, 3.0],
                [-6.0, -3.0 + 6.0 * t],
                [6.0, -3.0 + 6.0 * t],
            ] {
                let p = base_from_world.transform_point(wall);
                for z in [0.0f32, 1.0, 2.0] {
                    cloud.points.push([p[0] as f32, p[1] as f32, z]);
                }
            }
        }
        cloud
    }

    #[test]
    fn descriptor_is_rotation_invariant_and_place_specific() {
        let sc = ScanContext::new(&PlaceRecognitionConfig::default());
        let a = sc.describe(&RangeData::Cloud(room_cloud(0.0, 0.0)), &[]);
        let b = sc.describe(&RangeData::Cloud(room_cloud(1.0, 0.0)), &[]);
        let c = sc.describe(&RangeData::Cloud(room_cloud(0.0, 4.0)), &[]);
        let distance =
            |x: &[f32], y: &[f32]| x.iter().zip(y).map(|(p, q)| (p - q) * (p - q)).sum::<f32>();
        assert_eq!(a.len(), sc.dimension());
        assert!(
            distance(&a, &b) < 0.2 * distance(&a, &c),
            "{} vs {}",
            distance(&a, &b),
            distance(&a, &c)
        );
        let empty = sc.describe(&RangeData::Scan(LaserScan::default()), &[]);
        assert!(empty.iter().all(|v| v.is_finite()));
    }
}
