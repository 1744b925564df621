//! A shape-distribution descriptor (Osada et al., "Shape distributions", ACM TOG 2002),
//! training-free, for 2D scans and the horizontal footprint of 3D clouds.
//!
//! The returns are taken as points `p_i` in the robot's plane (at most [`MAX_POINTS`], evenly
//! spread over the scan). Two histograms describe them, both unchanged by a rotation of the
//! robot and barely changed by a metre of motion, unlike a polar grid whose bins the walls
//! cross as the robot moves:
//!
//! - D2: the distances `‖p_i − p_j‖` of every pair, in [`PAIR_BINS`] bins out to
//!   `max_radius · 2`: the sizes of the room or corridor around the robot;
//! - ranges: the distances `‖p_i‖` from the robot, in [`RANGE_BINS`] bins out to `max_radius`.
//!
//! Each histogram is normalised to sum 1 and its square roots are taken, so that the L2
//! distance of two descriptors is the Hellinger distance of their distributions (a flat L2
//! index then ranks by it); the two halves are weighted equally.

use super::PlaceRecognizer;
use crate::config::PlaceRecognitionConfig;
use crate::frame::{CameraImage, RangeData};

/// Most points used (pairs grow with the square).
const MAX_POINTS: usize = 180;
/// Bins of the pair distance histogram.
const PAIR_BINS: usize = 40;
/// Bins of the range histogram.
const RANGE_BINS: usize = 20;

/// The shape-distribution descriptor.
#[derive(Clone, Debug)]
pub struct ShapeDistribution {
    max_radius: f64,
}

impl ShapeDistribution {
    /// A descriptor out to the configured radius.
    pub fn new(config: &PlaceRecognitionConfig) -> Self {
        Self {
            max_radius: if config.max_radius > 0.0 {
                config.max_radius
            } else {
                15.0
            },
        }
    }

    /// The returns in the robot's plane, within `max_radius`, evenly thinned.
    fn points(&self, range: &RangeData) -> Vec<[f64; 2]> {
        let mut points: Vec<[f64; 2]> = match range {
            RangeData::Scan(scan) => {
                scan.ranges
                    .iter()
                    .enumerate()
                    .filter_map(|(index, range)| {
                        let range = f64::from(*range);
                        (range.is_finite() && range > 0.0 && range < f64::from(scan.range_max))
                            .then(|| {
                                let angle = scan.beam_angle(index) + scan.base_from_laser.theta;
                                [
                                    scan.base_from_laser.x + range * angle.cos(),
                                    scan.base_from_laser.y + range * angle.sin(),
                                ]
                            })
                    })
                    .collect()
            }
            RangeData::Cloud(cloud) => cloud
                .points
                .iter()
                .filter(|p| p.iter().all(|v| v.is_finite()))
                .map(|p| [f64::from(p[0]), f64::from(p[1])])
                .collect(),
        };
        points.retain(|p| p[0].hypot(p[1]) < self.max_radius);
        if points.len() > MAX_POINTS {
            let step = points.len() as f64 / MAX_POINTS as f64;
            points = (0..MAX_POINTS)
                .map(|k| points[(k as f64 * step) as usize])
                .collect();
        }
        points
    }
}

/// `histogram` normalised to sum 1, square-rooted and scaled by `weight` (all zero if empty).
fn hellinger(histogram: &[f64], weight: f64) -> impl Iterator<Item = f32> + '_ {
    let total: f64 = histogram.iter().sum();
    histogram.iter().map(move |count| {
        if total > 0.0 {
            (weight * (count / total).sqrt()) as f32
        } else {
            0.0
        }
    })
}

impl PlaceRecognizer for ShapeDistribution {
    fn dimension(&self) -> usize {
        PAIR_BINS + RANGE_BINS
    }

    fn describe(&self, range: &RangeData, _images: &[CameraImage]) -> Vec<f32> {
        let points = self.points(range);
        let mut pairs = [0.0f64; PAIR_BINS];
        let mut ranges = [0.0f64; RANGE_BINS];
        let pair_bin = 2.0 * self.max_radius / PAIR_BINS as f64;
        let range_bin = self.max_radius / RANGE_BINS as f64;
        for (i, p) in points.iter().enumerate() {
            let r = p[0].hypot(p[1]);
            ranges[((r / range_bin) as usize).min(RANGE_BINS - 1)] += 1.0;
            for q in &points[i + 1..] {
                let d = (p[0] - q[0]).hypot(p[1] - q[1]);
                pairs[((d / pair_bin) as usize).min(PAIR_BINS - 1)] += 1.0;
            }
        }
        let half = std::f64::consts::FRAC_1_SQRT_2;
        hellinger(&pairs, half)
            .chain(hellinger(&ranges, half))
            .collect()
    }

    fn name(&self) -> &'static str {
        "shape_distribution"
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::frame::LaserScan;

    /// A 180° scan in a `width` × 30 m corridor, the robot on its axis turned by `yaw`.
    fn corridor_scan(width: f64, yaw: f64) -> RangeData {
        let ranges = (0..181)
            .map(|k| {
                let angle = (k as f64 - 90.0).to_radians() + yaw;
                let (s, c) = angle.sin_cos();
                let to_wall = if s.abs() > 1e-9 {
                    (width / 2.0) / s.abs()
                } else {
                    f64::INFINITY
                };
                let to_end = if c.abs() > 1e-9 {
                    15.0 / c.abs()
                } else {
                    f64::INFINITY
                };
                to_wall.min(to_end).min(30.0) as f32
            })
            .collect();
        RangeData::Scan(LaserScan {
            angle_min: -std::f64::consts::FRAC_PI_2,
            angle_increment: std::f64::consts::PI / 180.0,
            ranges,
            range_max: 40.0,
            base_from_laser: crate::pose::Pose2::IDENTITY,
        })
    }

    #[test]
    fn descriptor_tells_corridors_apart_and_is_unit_length() {
        let recognizer = ShapeDistribution::new(&PlaceRecognitionConfig::default());
        let narrow = recognizer.describe(&corridor_scan(2.0, 0.0), &[]);
        let narrow_turned = recognizer.describe(&corridor_scan(2.0, 0.2), &[]);
        let wide = recognizer.describe(&corridor_scan(6.0, 0.0), &[]);
        let distance =
            |x: &[f32], y: &[f32]| x.iter().zip(y).map(|(p, q)| (p - q) * (p - q)).sum::<f32>();
        assert_eq!(narrow.len(), recognizer.dimension());
        let norm: f32 = narrow.iter().map(|v| v * v).sum();
        assert!((norm - 1.0).abs() < 1e-4, "{norm}");
        assert!(distance(&narrow, &narrow_turned) < 0.5 * distance(&narrow, &wide));
        let empty = recognizer.describe(&RangeData::Scan(LaserScan::default()), &[]);
        assert!(empty.iter().all(|v| *v == 0.0));
    }
}
