//! Uncertainty of planar poses: 3×3 covariances over `(x, y, θ)` and their first-order
//! propagation through SE(2) composition and inversion.
//!
//! A covariance `Σ_ab` of `a_from_b` describes the error of `(x, y, θ)` expressed in frame `a`.
//! For `a_from_c = a_from_b · b_from_c`, with `θ` the heading of `a_from_b` and `(x, y)` the
//! translation of `b_from_c`, the Jacobians are
//!
//! ```text
//! J₁ = ∂(a_from_c)/∂(a_from_b) = [[1, 0, −s·x − c·y], [0, 1, c·x − s·y], [0, 0, 1]]
//! J₂ = ∂(a_from_c)/∂(b_from_c) = [[c, −s, 0], [s, c, 0], [0, 0, 1]]
//! Σ_ac = J₁ Σ_ab J₁ᵀ + J₂ Σ_bc J₂ᵀ
//! ```
//!
//! (`c = cos θ`, `s = sin θ`; the two errors independent). For `b_from_a = (a_from_b)⁻¹`,
//! with `(x', y')` the translation of the inverse, `J = [[−c, −s, y'], [s, −c, −x'], [0, 0, −1]]`.
//! A consistency test of a pose error `e` with covariance `Σ` compares the squared
//! Mahalanobis distance `eᵀ Σ⁻¹ e` with a chi-square quantile of 3 degrees of freedom.

use crate::pose::{Pose2, wrap_angle};
use serde::{Deserialize, Serialize};

/// 99 % quantile of the chi-square distribution with 3 degrees of freedom.
pub const CHI_SQUARE_3_99: f64 = 11.345;

/// True when a squared Mahalanobis distance of 3 degrees of freedom lies within the 99 %
/// bound. A statistic that is not a number (a degenerate covariance) is no evidence of
/// agreement: it is not within.
pub fn within_chi_square_99(statistic: f64) -> bool {
    statistic <= CHI_SQUARE_3_99
}

/// A symmetric positive semi-definite 3×3 covariance over `(x, y, θ)`, metres² and radians².
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Covariance(pub [[f64; 3]; 3]);

impl Default for Covariance {
    fn default() -> Self {
        Self::ZERO
    }
}

type Matrix = [[f64; 3]; 3];

fn product(a: &Matrix, b: &Matrix) -> Matrix {
    let mut out = [[0.0; 3]; 3];
    for (r, row) in out.iter_mut().enumerate() {
        for (c, value) in row.iter_mut().enumerate() {
            *value = (0..3).map(|k| a[r][k] * b[k][c]).sum();
        }
    }
    out
}

fn transpose(a: &Matrix) -> Matrix {
    let mut out = [[0.0; 3]; 3];
    for (r, row) in a.iter().enumerate() {
        for (c, value) in row.iter().enumerate() {
            out[c][r] = *value;
        }
    }
    out
}

/// `J Σ Jᵀ`.
fn sandwich(jacobian: &Matrix, covariance: &Matrix) -> Matrix {
    product(&product(jacobian, covariance), &transpose(jacobian))
}

/// The inverse of `m` by its adjugate, `None` when `m` is singular or not finite.
pub(crate) fn invert(m: &Matrix) -> Option<Matrix> {
    let cofactor = |r: usize, c: usize| {
        let (r0, r1) = ((r + 1) % 3, (r + 2) % 3);
        let (c0, c1) = ((c + 1) % 3, (c + 2) % 3);
        m[r0][c0] * m[r1][c1] - m[r0][c1] * m[r1][c0]
    };
    let det: f64 = (0..3).map(|c| m[0][c] * cofactor(0, c)).sum();
    let scale = (0..3).map(|k| m[k][k].abs()).product::<f64>();
    if !det.is_finite() || det.abs() <= 1e-12 * scale.max(f64::MIN_POSITIVE) {
        return None;
    }
    let mut out = [[0.0; 3]; 3];
    for (r, row) in out.iter_mut().enumerate() {
        for (c, value) in row.iter_mut().enumerate() {
            // The inverse is the transposed cofactor matrix over the determinant.
            *value = cofactor(c, r) / det;
        }
    }
    out.iter().flatten().all(|v| v.is_finite()).then_some(out)
}

impl Covariance {
    /// No uncertainty.
    pub const ZERO: Covariance = Covariance([[0.0; 3]; 3]);

    /// Independent errors of the given standard deviations: metres, metres, radians.
    pub fn diagonal(x_std: f64, y_std: f64, theta_std: f64) -> Self {
        let mut m = [[0.0; 3]; 3];
        m[0][0] = x_std * x_std;
        m[1][1] = y_std * y_std;
        m[2][2] = theta_std * theta_std;
        Self(m)
    }

    /// The same position spread in every direction and a heading spread.
    pub fn isotropic(position_std: f64, heading_std: f64) -> Self {
        Self::diagonal(position_std, position_std, heading_std)
    }

    /// The sum of two independent errors' covariances.
    pub fn plus(&self, other: &Covariance) -> Self {
        let mut m = self.0;
        for (row, other_row) in m.iter_mut().zip(&other.0) {
            for (value, other_value) in row.iter_mut().zip(other_row) {
                *value += other_value;
            }
        }
        Self(m)
    }

    /// The covariance scaled by `factor`.
    pub fn scaled(&self, factor: f64) -> Self {
        Self(self.0.map(|row| row.map(|v| v * factor)))
    }

    /// True when every entry is finite.
    pub fn is_finite(&self) -> bool {
        self.0.iter().flatten().all(|v| v.is_finite())
    }

    /// Standard deviation of the position along its least certain direction, metres: the
    /// square root of the larger eigenvalue of the 2×2 position block.
    pub fn position_std_max(&self) -> f64 {
        let m = &self.0;
        let half_trace = (m[0][0] + m[1][1]) / 2.0;
        let spread = ((m[0][0] - m[1][1]).powi(2) / 4.0 + m[0][1] * m[0][1]).sqrt();
        (half_trace + spread).max(0.0).sqrt()
    }

    /// Standard deviation of the heading, radians.
    pub fn heading_std(&self) -> f64 {
        self.0[2][2].max(0.0).sqrt()
    }

    /// The squared Mahalanobis distance `eᵀ Σ⁻¹ e` of the error `e = (x, y, θ)`; infinite
    /// when the covariance is singular (nothing is allowed to differ).
    pub fn mahalanobis_squared(&self, error: [f64; 3]) -> f64 {
        let Some(information) = invert(&self.0) else {
            return f64::INFINITY;
        };
        let mut total = 0.0;
        for (r, row) in information.iter().enumerate() {
            for (c, value) in row.iter().enumerate() {
                total += error[r] * value * error[c];
            }
        }
        total
    }
}

/// A pose with the covariance of its error.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct UncertainPose {
    /// The estimate.
    pub pose: Pose2,
    /// Covariance of its error, in the pose's target frame.
    pub covariance: Covariance,
}

impl UncertainPose {
    /// A pose with its covariance.
    pub fn new(pose: Pose2, covariance: Covariance) -> Self {
        Self { pose, covariance }
    }

    /// A pose known exactly.
    pub fn exact(pose: Pose2) -> Self {
        Self::new(pose, Covariance::ZERO)
    }

    /// `a_from_c = self · b_from_c`, the two errors independent.
    pub fn compose(&self, b_from_c: &UncertainPose) -> UncertainPose {
        let (sin, cos) = self.pose.theta.sin_cos();
        let (x, y) = (b_from_c.pose.x, b_from_c.pose.y);
        let first = [
            [1.0, 0.0, -sin * x - cos * y],
            [0.0, 1.0, cos * x - sin * y],
            [0.0, 0.0, 1.0],
        ];
        let second = [[cos, -sin, 0.0], [sin, cos, 0.0], [0.0, 0.0, 1.0]];
        let covariance = Covariance(sandwich(&first, &self.covariance.0))
            .plus(&Covariance(sandwich(&second, &b_from_c.covariance.0)));
        UncertainPose::new(self.pose * b_from_c.pose, covariance)
    }

    /// `b_from_a` given `a_from_b`.
    pub fn inverse(&self) -> UncertainPose {
        let inverse = self.pose.inverse();
        let (sin, cos) = self.pose.theta.sin_cos();
        let jacobian = [
            [-cos, -sin, inverse.y],
            [sin, -cos, -inverse.x],
            [0.0, 0.0, -1.0],
        ];
        UncertainPose::new(inverse, Covariance(sandwich(&jacobian, &self.covariance.0)))
    }

    /// This estimate (the prior) updated by an independent measurement of the same pose:
    /// the Kalman update `K = P (P + R)⁻¹`, `x = x_p + K (x_m − x_p)`, `Σ = (I − K) P`, on
    /// `(x, y, θ)` with the heading difference wrapped. Where the measurement is uncertain
    /// in one direction (a match along a corridor), the prior keeps that direction. `None`
    /// when `P + R` is singular.
    pub fn fused_with(&self, measurement: &UncertainPose) -> Option<UncertainPose> {
        let total = self.covariance.plus(&measurement.covariance);
        let gain = product(&self.covariance.0, &invert(&total.0)?);
        let innovation = [
            measurement.pose.x - self.pose.x,
            measurement.pose.y - self.pose.y,
            wrap_angle(measurement.pose.theta - self.pose.theta),
        ];
        let step = gain.map(|row| row.iter().zip(&innovation).map(|(k, e)| k * e).sum::<f64>());
        let mut remaining = [[0.0; 3]; 3];
        for (r, row) in remaining.iter_mut().enumerate() {
            for (c, value) in row.iter_mut().enumerate() {
                *value = f64::from(u8::from(r == c)) - gain[r][c];
            }
        }
        let covariance = Covariance(product(&remaining, &self.covariance.0));
        let pose = Pose2::new(
            self.pose.x + step[0],
            self.pose.y + step[1],
            self.pose.theta + step[2],
        );
        (pose.is_finite() && covariance.is_finite()).then_some(UncertainPose::new(pose, covariance))
    }

    /// The squared Mahalanobis distance of `other` from this estimate, under the sum of both
    /// covariances (two independent estimates of the same pose).
    pub fn disagreement(&self, other: &UncertainPose) -> f64 {
        let error = [
            self.pose.x - other.pose.x,
            self.pose.y - other.pose.y,
            wrap_angle(self.pose.theta - other.pose.theta),
        ];
        self.covariance
            .plus(&other.covariance)
            .mahalanobis_squared(error)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Propagation by sampling: the empirical covariance of composed noisy poses.
    fn sampled_composition(a: UncertainPose, b: UncertainPose) -> Matrix {
        use rand::SeedableRng;
        use rand_distr::{Distribution, StandardNormal};
        let mut rng = rand::rngs::StdRng::seed_from_u64(7);
        let mut gauss = || -> f64 { StandardNormal.sample(&mut rng) };
        let n = 200_000;
        let mut samples = Vec::with_capacity(n);
        for _ in 0..n {
            let noisy = |p: &UncertainPose, g: &mut dyn FnMut() -> f64| {
                let m = &p.covariance.0;
                Pose2::new(
                    p.pose.x + m[0][0].sqrt() * g(),
                    p.pose.y + m[1][1].sqrt() * g(),
                    p.pose.theta + m[2][2].sqrt() * g(),
                )
            };
            let composed = noisy(&a, &mut gauss) * noisy(&b, &mut gauss);
            let mean = a.pose * b.pose;
            samples.push([
                composed.x - mean.x,
                composed.y - mean.y,
                wrap_angle(composed.theta - mean.theta),
            ]);
        }
        let mut m = [[0.0; 3]; 3];
        for s in &samples {
            for r in 0..3 {
                for c in 0..3 {
                    m[r][c] += s[r] * s[c] / n as f64;
                }
            }
        }
        m
    }

    #[test]
    fn composition_matches_sampling() {
        let a = UncertainPose::new(
            Pose2::new(1.0, 2.0, 0.7),
            Covariance::diagonal(0.05, 0.02, 0.01),
        );
        let b = UncertainPose::new(
            Pose2::new(4.0, -1.0, -0.3),
            Covariance::diagonal(0.03, 0.04, 0.02),
        );
        let predicted = a.compose(&b).covariance.0;
        let sampled = sampled_composition(a, b);
        for r in 0..3 {
            for c in 0..3 {
                assert!(
                    (predicted[r][c] - sampled[r][c]).abs() < 1e-4,
                    "{predicted:?} vs {sampled:?}"
                );
            }
        }
    }

    #[test]
    fn inverse_round_trips() {
        let a = UncertainPose::new(
            Pose2::new(3.0, -2.0, 1.1),
            Covariance::diagonal(0.1, 0.2, 0.05),
        );
        let back = a.inverse().inverse();
        assert!(back.pose.distance_to(&a.pose) < 1e-12);
        for r in 0..3 {
            for c in 0..3 {
                assert!((back.covariance.0[r][c] - a.covariance.0[r][c]).abs() < 1e-12);
            }
        }
        // A pose composed with its inverse is the identity, with twice the uncertainty of
        // one heading error carried over the lever arm.
        let cycle = a.compose(&a.inverse());
        assert!(cycle.pose.translation_norm() < 1e-12);
        assert!(cycle.covariance.heading_std() > a.covariance.heading_std());
    }

    #[test]
    fn fusion_keeps_the_prior_where_the_measurement_is_free() {
        let prior = UncertainPose::new(Pose2::new(2.0, 0.0, 0.0), Covariance::isotropic(0.3, 0.05));
        // A corridor along x: the match pins y and the heading, not x.
        let corridor = UncertainPose::new(
            Pose2::new(3.0, 0.2, 0.02),
            Covariance::diagonal(30.0, 0.01, 0.001),
        );
        let fused = prior.fused_with(&corridor).unwrap();
        assert!((fused.pose.x - 2.0).abs() < 0.01, "{fused:?}");
        assert!((fused.pose.y - 0.2).abs() < 0.01, "{fused:?}");
        assert!((fused.pose.theta - 0.02).abs() < 0.001, "{fused:?}");
        assert!(fused.covariance.0[1][1] < 0.01 * 0.01 * 1.01);
        assert!((fused.covariance.0[0][0] - 0.09).abs() < 0.001);
        // Equal covariances meet halfway.
        let other = UncertainPose {
            pose: Pose2::new(3.0, 1.0, 0.1),
            ..prior
        };
        let half = prior.fused_with(&other).unwrap();
        assert!(half.pose.distance_to(&Pose2::new(2.5, 0.5, 0.05)) < 1e-9);
        assert!((half.pose.theta - 0.05).abs() < 1e-9);
    }

    #[test]
    fn mahalanobis_follows_the_covariance_shape() {
        // A corridor along x: the position is free along it, tight across.
        let corridor = Covariance::diagonal(5.0, 0.05, 0.01);
        assert!(corridor.mahalanobis_squared([3.0, 0.0, 0.0]) < 1.0);
        assert!(corridor.mahalanobis_squared([0.0, 0.3, 0.0]) > CHI_SQUARE_3_99);
        assert!((corridor.position_std_max() - 5.0).abs() < 1e-12);
        assert_eq!(
            Covariance::ZERO.mahalanobis_squared([0.1, 0.0, 0.0]),
            f64::INFINITY
        );
        let m = [[2.0, 0.5, 0.1], [0.5, 1.0, 0.2], [0.1, 0.2, 0.5]];
        let inverse = invert(&m).unwrap();
        let identity = product(&m, &inverse);
        for (r, row) in identity.iter().enumerate() {
            for (c, value) in row.iter().enumerate() {
                assert!((value - if r == c { 1.0 } else { 0.0 }).abs() < 1e-12);
            }
        }
    }
}
