//! The paper's odometry noise model (Sec. V-C; the authors' simulator differs:
//! `docs/reference-differences.md#odometry-noise-model`), used to synthesize odometry from a
//! reference trajectory.
//!
//! Every second of stamp time, the heading bias takes a Gaussian step,
//! `b_θ ← b_θ + N(0, angular_std)` (a random walk: the odometry heading is
//! `θ_true + b_θ`), and the speed bias is redrawn, `b_v ~ N(0, linear_std)` m/s, added to the
//! forward speed while the robot moves. Between two poses the odometry increment is the
//! reference body-frame increment with its length changed by `b_v·dt` and its rotation by the
//! change of `b_θ`. Redrawing the speed bias (rather than letting it wander) keeps the
//! distance error near the 0.5–1 % the paper says these levels stand for; the heading random
//! walk is what makes "large" noise hard. Seeded: the same seed gives the same odometry.

use crate::pose::Pose2;
use rand::SeedableRng;
use rand::rngs::StdRng;
use rand_distr::{Distribution, Normal};

/// Seconds between two noise updates.
const NOISE_UPDATE_INTERVAL: f64 = 1.0;
/// Bias updates drawn one by one up to this many at a time; beyond, in one draw.
const MAX_STEPWISE_UPDATES: f64 = 100_000.0;

/// The paper's noise levels.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum NoiseLevel {
    /// Exact odometry.
    Zero,
    /// Linear std 0.003 m/s, angular std 0.0075 rad per second.
    Medium,
    /// Linear std 0.0075 m/s, angular std 0.025 rad per second.
    Large,
}

impl NoiseLevel {
    /// `(linear_std, angular_std)`.
    pub fn stds(self) -> (f64, f64) {
        match self {
            NoiseLevel::Zero => (0.0, 0.0),
            NoiseLevel::Medium => (0.003, 0.0075),
            NoiseLevel::Large => (0.0075, 0.025),
        }
    }
}

impl std::str::FromStr for NoiseLevel {
    type Err = String;
    fn from_str(text: &str) -> Result<Self, String> {
        match text {
            "zero" => Ok(NoiseLevel::Zero),
            "medium" => Ok(NoiseLevel::Medium),
            "large" => Ok(NoiseLevel::Large),
            other => Err(format!(
                "unknown noise level {other:?}: expected zero, medium or large"
            )),
        }
    }
}

/// Turns a reference trajectory into noisy odometry, one pose at a time.
pub struct OdometryNoiser {
    linear: Normal<f64>,
    angular: Normal<f64>,
    rng: StdRng,
    heading_bias: f64,
    speed_bias: f64,
    previous: Option<(f64, Pose2, Pose2)>,
    next_update: f64,
}

impl OdometryNoiser {
    /// A noiser at the given level and seed.
    pub fn new(level: NoiseLevel, seed: u64) -> Self {
        let (linear_std, angular_std) = level.stds();
        Self::with_stds(linear_std, angular_std, seed)
    }

    /// A noiser with explicit standard deviations (m/s and rad per update).
    pub fn with_stds(linear_std: f64, angular_std: f64, seed: u64) -> Self {
        // A zero or invalid std gives a degenerate (exact) distribution.
        let normal = |std: f64| Normal::new(0.0, if std.is_finite() { std.max(0.0) } else { 0.0 });
        Self {
            linear: normal(linear_std).unwrap_or_else(|_| unreachable!("std is finite and ≥ 0")),
            angular: normal(angular_std).unwrap_or_else(|_| unreachable!("std is finite and ≥ 0")),
            rng: StdRng::seed_from_u64(seed),
            heading_bias: 0.0,
            speed_bias: 0.0,
            previous: None,
            next_update: f64::NAN,
        }
    }

    /// The noisy `odom_from_base` for the reference pose `world_from_base` at `stamp`.
    /// The first call returns the reference pose itself.
    pub fn next(&mut self, stamp: f64, world_from_base: Pose2) -> Pose2 {
        let Some((previous_stamp, previous_truth, previous_odometry)) = self.previous else {
            self.previous = Some((stamp, world_from_base, world_from_base));
            self.next_update = stamp + NOISE_UPDATE_INTERVAL;
            return world_from_base;
        };
        let dt = (stamp - previous_stamp).max(0.0);
        let increment = previous_truth.between(&world_from_base);
        let length = increment.translation_norm();
        let old_heading_bias = self.heading_bias;
        let updates = (stamp - self.next_update) / NOISE_UPDATE_INTERVAL;
        if updates >= MAX_STEPWISE_UPDATES && updates.is_finite() {
            // A time step of days or more (a corrupt stamp or pose): the random walk's
            // `n` steps at once, `N(0, n σ²)`, and one redrawn speed bias.
            let steps = updates.floor() + 1.0;
            self.heading_bias += steps.sqrt() * self.angular.sample(&mut self.rng);
            self.speed_bias = self.linear.sample(&mut self.rng);
            self.next_update = stamp + NOISE_UPDATE_INTERVAL;
        } else {
            // Capped: at stamps where adding the interval no longer changes a float (or an
            // infinite one), `next_update` would never pass `stamp`.
            let mut stepwise = 0.0;
            while stamp >= self.next_update && stepwise < MAX_STEPWISE_UPDATES {
                self.heading_bias += self.angular.sample(&mut self.rng);
                self.speed_bias = self.linear.sample(&mut self.rng);
                self.next_update += NOISE_UPDATE_INTERVAL;
                stepwise += 1.0;
            }
        }
        let scale = if length > 1e-9 {
            (length + self.speed_bias * dt).max(0.0) / length
        } else {
            1.0
        };
        let noisy_increment = Pose2::new(
            increment.x * scale,
            increment.y * scale,
            increment.theta + self.heading_bias - old_heading_bias,
        );
        let odometry = previous_odometry * noisy_increment;
        self.previous = Some((stamp, world_from_base, odometry));
        odometry
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn square_tour() -> Vec<(f64, Pose2)> {
        let mut poses = Vec::new();
        let mut pose = Pose2::IDENTITY;
        for k in 0..2000 {
            let step = if k % 250 == 249 {
                Pose2::new(0.0, 0.0, std::f64::consts::FRAC_PI_2)
            } else {
                Pose2::new(0.05, 0.0, 0.0)
            };
            pose = pose * step;
            poses.push((k as f64 * 0.2, pose));
        }
        poses
    }

    fn final_error(level: NoiseLevel, seed: u64) -> f64 {
        let mut noiser = OdometryNoiser::new(level, seed);
        let tour = square_tour();
        let (mut first_truth, mut first_odometry) = (Pose2::IDENTITY, Pose2::IDENTITY);
        let mut last = (Pose2::IDENTITY, Pose2::IDENTITY);
        for (index, (stamp, truth)) in tour.iter().enumerate() {
            let odometry = noiser.next(*stamp, *truth);
            if index == 0 {
                (first_truth, first_odometry) = (*truth, odometry);
            }
            last = (*truth, odometry);
        }
        let true_motion = first_truth.between(&last.0);
        let odometry_motion = first_odometry.between(&last.1);
        true_motion.distance_to(&odometry_motion)
    }

    #[test]
    fn zero_noise_is_exact_and_drift_grows_with_level() {
        assert!(final_error(NoiseLevel::Zero, 0) < 1e-9);
        let mean = |level| (0..8).map(|seed| final_error(level, seed)).sum::<f64>() / 8.0;
        let (medium, large) = (mean(NoiseLevel::Medium), mean(NoiseLevel::Large));
        assert!(
            medium > 0.01 && large > 1.5 * medium,
            "medium {medium}, large {large}"
        );
    }

    #[test]
    fn a_step_of_ages_ends_and_the_walk_goes_on() {
        // A corrupt log line can put a pose 10¹⁷ m away, which the clock turns into 10¹⁸ s.
        let mut noiser = OdometryNoiser::new(NoiseLevel::Large, 0);
        noiser.next(0.0, Pose2::IDENTITY);
        assert!(noiser.next(1e18, Pose2::new(3e17, 0.0, 0.0)).is_finite());
        assert!(
            noiser
                .next(1e18 + 1e6, Pose2::new(3e17, 1.0, 0.0))
                .is_finite()
        );
    }

    #[test]
    fn same_seed_same_odometry() {
        assert_eq!(
            final_error(NoiseLevel::Large, 3),
            final_error(NoiseLevel::Large, 3)
        );
        assert_ne!(
            final_error(NoiseLevel::Large, 3),
            final_error(NoiseLevel::Large, 4)
        );
    }
}
