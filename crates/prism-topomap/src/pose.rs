//! Planar rigid transforms, SE(2).
//!
//! A `Pose2` named `a_from_b` maps a point expressed in frame `b` into frame `a`:
//! `p_a = R(θ)·p_b + t`. Composition reads right to left,
//! `a_from_c = a_from_b * b_from_c`, and the angle is wrapped to (-π, π] after every
//! composition (the authors' code never wraps,
//! `docs/reference-differences.md#angles-are-wrapped`).

use serde::{Deserialize, Serialize};
use std::f64::consts::PI;
use std::ops::Mul;

/// An element of SE(2): rotation by `theta` (radians) followed by translation `(x, y)` (metres).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Pose2 {
    /// Translation along x, metres.
    pub x: f64,
    /// Translation along y, metres.
    pub y: f64,
    /// Rotation, radians, in (-π, π].
    pub theta: f64,
}

/// Wraps an angle to (-π, π].
pub fn wrap_angle(angle: f64) -> f64 {
    if !angle.is_finite() {
        return angle;
    }
    let mut wrapped = angle.rem_euclid(2.0 * PI);
    if wrapped > PI {
        wrapped -= 2.0 * PI;
    }
    wrapped
}

impl Pose2 {
    /// The identity transform.
    pub const IDENTITY: Pose2 = Pose2 {
        x: 0.0,
        y: 0.0,
        theta: 0.0,
    };

    /// A pose from its translation and rotation; the angle is wrapped.
    pub fn new(x: f64, y: f64, theta: f64) -> Self {
        Self {
            x,
            y,
            theta: wrap_angle(theta),
        }
    }

    /// `b_from_a` given `a_from_b`: `(-R(-θ)·t, -θ)`.
    pub fn inverse(&self) -> Self {
        let (sin, cos) = self.theta.sin_cos();
        Self::new(
            -(cos * self.x + sin * self.y),
            -(-sin * self.x + cos * self.y),
            -self.theta,
        )
    }

    /// Maps a point of the source frame into the target frame.
    pub fn transform_point(&self, point: [f64; 2]) -> [f64; 2] {
        let (sin, cos) = self.theta.sin_cos();
        [
            cos * point[0] - sin * point[1] + self.x,
            sin * point[0] + cos * point[1] + self.y,
        ]
    }

    /// Length of the translation, metres.
    pub fn translation_norm(&self) -> f64 {
        self.x.hypot(self.y)
    }

    /// Distance between the translations of two poses expressed in the same frame.
    pub fn distance_to(&self, other: &Pose2) -> f64 {
        (self.x - other.x).hypot(self.y - other.y)
    }

    /// Absolute difference of the headings of two poses expressed in the same frame, in
    /// `[0, π]` radians.
    pub fn angle_to(&self, other: &Pose2) -> f64 {
        wrap_angle(self.theta - other.theta).abs()
    }

    /// `self⁻¹ * other`: the pose of `other` seen from `self`, when both are given in one frame.
    pub fn between(&self, other: &Pose2) -> Pose2 {
        self.inverse() * *other
    }

    /// True when every component is finite.
    pub fn is_finite(&self) -> bool {
        self.x.is_finite() && self.y.is_finite() && self.theta.is_finite()
    }

    /// `[x, y, theta]`, the layout of the exported files.
    pub fn to_array(&self) -> [f64; 3] {
        [self.x, self.y, self.theta]
    }
}

impl Mul for Pose2 {
    type Output = Pose2;

    /// `a_from_c = a_from_b * b_from_c`: rotations compose by adding their angles.
    #[allow(clippy::suspicious_arithmetic_impl)]
    fn mul(self, b_from_c: Pose2) -> Pose2 {
        let [x, y] = self.transform_point([b_from_c.x, b_from_c.y]);
        Pose2::new(x, y, self.theta + b_from_c.theta)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn close(a: &Pose2, b: &Pose2) -> bool {
        (a.x - b.x).abs() < 1e-9
            && (a.y - b.y).abs() < 1e-9
            && wrap_angle(a.theta - b.theta).abs() < 1e-9
    }

    fn pose() -> impl Strategy<Value = Pose2> {
        (-50.0..50.0f64, -50.0..50.0f64, -10.0..10.0f64).prop_map(|(x, y, t)| Pose2::new(x, y, t))
    }

    #[test]
    fn composition_follows_the_frame_convention() {
        // The robot 1 m ahead of a location turned left by 90°; a point 1 m ahead of the
        // robot lies at (1, 1) in the location.
        let location_from_base = Pose2::new(1.0, 0.0, PI / 2.0);
        let point = location_from_base.transform_point([1.0, 0.0]);
        assert!((point[0] - 1.0).abs() < 1e-12 && (point[1] - 1.0).abs() < 1e-12);
    }

    #[test]
    fn wrap_maps_into_half_open_interval() {
        assert!((wrap_angle(PI) - PI).abs() < 1e-12);
        assert!((wrap_angle(-PI) - PI).abs() < 1e-12);
        assert!((wrap_angle(3.0 * PI / 2.0) + PI / 2.0).abs() < 1e-12);
        assert!(wrap_angle(f64::NAN).is_nan());
    }

    #[test]
    fn headings_differ_across_the_wrap_by_the_short_way() {
        let a = Pose2::new(0.0, 0.0, PI - 0.1);
        let b = Pose2::new(5.0, 0.0, -PI + 0.1);
        assert!((a.angle_to(&b) - 0.2).abs() < 1e-12);
        assert!((b.angle_to(&a) - 0.2).abs() < 1e-12);
    }

    proptest! {
        #[test]
        fn inverse_cancels(a in pose()) {
            prop_assert!(close(&(a * a.inverse()), &Pose2::IDENTITY));
            prop_assert!(close(&(a.inverse() * a), &Pose2::IDENTITY));
        }

        #[test]
        fn composition_is_associative(a in pose(), b in pose(), c in pose()) {
            prop_assert!(close(&((a * b) * c), &(a * (b * c))));
        }

        #[test]
        fn angles_stay_wrapped(a in pose(), b in pose()) {
            let c = a * b;
            prop_assert!(c.theta > -PI && c.theta <= PI);
        }

        #[test]
        fn composition_transforms_points(a in pose(), b in pose(), px in -10.0..10.0f64, py in -10.0..10.0f64) {
            let direct = (a * b).transform_point([px, py]);
            let chained = a.transform_point(b.transform_point([px, py]));
            prop_assert!((direct[0] - chained[0]).abs() < 1e-9 && (direct[1] - chained[1]).abs() < 1e-9);
        }

        #[test]
        fn between_recovers_relative_pose(a in pose(), b in pose()) {
            prop_assert!(close(&(a * a.between(&b)), &b));
        }
    }
}
