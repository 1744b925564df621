//! Rigid alignment of correspondences with outlier removal (Algorithm 1 of the paper).
//!
//! `fit` is the closed-form least-squares rigid transform of 2D point pairs (Lu & Milios /
//! 2D Procrustes with equal weights): with centroids `p̄`, `q̄` and centred sums
//! `Sxx = Σ px·qx`, `Syy = Σ py·qy`, `Sxy = Σ px·qy`, `Syx = Σ py·qx`,
//! `θ = atan2(Sxy − Syx, Sxx + Syy)` and `t = q̄ − R(θ)·p̄`; it maps reference points onto
//! candidate points, so it is `candidate_from_reference`.
//!
//! Algorithm 1 refits on the pairs whose residual stays under each threshold of a decreasing
//! schedule and fails when fewer than `min_matches` remain. Two defects of the reference are
//! fixed: the final estimate uses the final inlier set (not the set before the last filter),
//! and the loop starts from a RANSAC hypothesis rather than from a fit over all putative pairs,
//! which outliers can dominate.

use super::correspondences::Correspondence;
use crate::pose::Pose2;

/// Two-point hypotheses tried by the RANSAC seed.
const RANSAC_ITERATIONS: usize = 256;
/// Fixed seed: matching is deterministic.
const RANSAC_SEED: u64 = 0x9e37_79b9_7f4a_7c15;

/// The result of Algorithm 1.
#[derive(Clone, Debug, PartialEq)]
pub struct RigidFit {
    /// Maps reference points into the candidate frame.
    pub candidate_from_reference: Pose2,
    /// Correspondences under the finest threshold.
    pub inliers: Vec<Correspondence>,
}

/// Least-squares rigid transform mapping `in_reference` onto `in_candidate`.
pub fn fit(pairs: &[Correspondence]) -> Option<Pose2> {
    if pairs.len() < 2 {
        return None;
    }
    let n = pairs.len() as f64;
    let mut p_mean = [0.0; 2];
    let mut q_mean = [0.0; 2];
    for pair in pairs {
        for k in 0..2 {
            p_mean[k] += pair.in_reference[k] / n;
            q_mean[k] += pair.in_candidate[k] / n;
        }
    }
    let (mut sxx, mut syy, mut sxy, mut syx) = (0.0, 0.0, 0.0, 0.0);
    for pair in pairs {
        let p = [
            pair.in_reference[0] - p_mean[0],
            pair.in_reference[1] - p_mean[1],
        ];
        let q = [
            pair.in_candidate[0] - q_mean[0],
            pair.in_candidate[1] - q_mean[1],
        ];
        sxx += p[0] * q[0];
        syy += p[1] * q[1];
        sxy += p[0] * q[1];
        syx += p[1] * q[0];
    }
    let theta = (sxy - syx).atan2(sxx + syy);
    let rotation = Pose2::new(0.0, 0.0, theta);
    let rotated = rotation.transform_point(p_mean);
    let pose = Pose2::new(q_mean[0] - rotated[0], q_mean[1] - rotated[1], theta);
    pose.is_finite().then_some(pose)
}

/// Whether a pair's residual `‖R(θ)·p + t − q‖` is under `threshold` (compared squared, with
/// the rotation computed once: this runs for every RANSAC hypothesis).
fn inlier_test(pose: &Pose2, threshold: f64) -> impl Fn(&&Correspondence) -> bool {
    let (sin, cos) = pose.theta.sin_cos();
    let (tx, ty) = (pose.x, pose.y);
    let limit = threshold * threshold;
    move |pair| {
        let [x, y] = pair.in_reference;
        let dx = cos * x - sin * y + tx - pair.in_candidate[0];
        let dy = sin * x + cos * y + ty - pair.in_candidate[1];
        dx * dx + dy * dy < limit
    }
}

/// The pairs whose residual is under `threshold` ([`inlier_test`]).
fn inliers_of(pose: &Pose2, pairs: &[Correspondence], threshold: f64) -> Vec<Correspondence> {
    pairs
        .iter()
        .filter(inlier_test(pose, threshold))
        .copied()
        .collect()
}

/// xorshift64*: a tiny deterministic generator, enough to pick sample pairs.
struct SampleRng(u64);

impl SampleRng {
    fn below(&mut self, bound: usize) -> usize {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        (self.0.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 33) as usize % bound
    }
}

/// The pairs under `threshold` of the two-point hypothesis with the most of them.
pub fn ransac_seed(pairs: &[Correspondence], threshold: f64) -> Vec<Correspondence> {
    let mut best: Vec<Correspondence> = Vec::new();
    if pairs.len() < 2 {
        return best;
    }
    let mut rng = SampleRng(RANSAC_SEED);
    for _ in 0..RANSAC_ITERATIONS {
        let a = rng.below(pairs.len());
        let b = rng.below(pairs.len());
        if a == b {
            continue;
        }
        let sample = [pairs[a], pairs[b]];
        // A rigid motion preserves distances: reject samples that cannot be one.
        let d_reference = (sample[0].in_reference[0] - sample[1].in_reference[0])
            .hypot(sample[0].in_reference[1] - sample[1].in_reference[1]);
        let d_candidate = (sample[0].in_candidate[0] - sample[1].in_candidate[0])
            .hypot(sample[0].in_candidate[1] - sample[1].in_candidate[1]);
        if (d_reference - d_candidate).abs() > threshold || d_reference < threshold {
            continue;
        }
        let Some(pose) = fit(&sample) else {
            continue;
        };
        // Counted first, collected only for a new best: the same set, fewer allocations.
        if pairs.iter().filter(inlier_test(&pose, threshold)).count() > best.len() {
            best = inliers_of(&pose, pairs, threshold);
        }
    }
    best
}

/// Algorithm 1: RANSAC seed, then refits under each threshold (metres) of the schedule.
pub fn align(
    pairs: &[Correspondence],
    outlier_thresholds: &[f64],
    min_matches: usize,
) -> Option<RigidFit> {
    let (&first, _) = outlier_thresholds.split_first()?;
    if pairs.len() < min_matches.max(2) {
        return None;
    }
    align_from(
        &ransac_seed(pairs, first),
        pairs,
        outlier_thresholds,
        min_matches,
    )
}

/// Algorithm 1 from a given seed: fits the seed, then under each threshold (metres) of the
/// schedule refits on the pairs of `pairs` within it.
pub fn align_from(
    seed: &[Correspondence],
    pairs: &[Correspondence],
    outlier_thresholds: &[f64],
    min_matches: usize,
) -> Option<RigidFit> {
    let min_matches = min_matches.max(2);
    if outlier_thresholds.is_empty() {
        return None;
    }
    let mut current = seed.to_vec();
    for &threshold in outlier_thresholds {
        if current.len() < min_matches {
            return None;
        }
        let pose = fit(&current)?;
        // Re-select from all pairs: a better estimate may recover inliers dropped earlier.
        current = inliers_of(&pose, pairs, threshold);
    }
    if current.len() < min_matches {
        return None;
    }
    let candidate_from_reference = fit(&current)?;
    Some(RigidFit {
        candidate_from_reference,
        inliers: current,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pairs_under(candidate_from_reference: Pose2, outliers: usize) -> Vec<Correspondence> {
        let mut pairs = Vec::new();
        for k in 0..30 {
            let p = [(k as f64 * 0.37).sin() * 8.0, (k as f64 * 0.91).cos() * 6.0];
            pairs.push(Correspondence {
                in_reference: p,
                in_candidate: candidate_from_reference.transform_point(p),
                distance: 10,
                turn: 0.0,
            });
        }
        for k in 0..outliers {
            pairs.push(Correspondence {
                in_reference: [k as f64 * 0.5, 3.0],
                in_candidate: [-(k as f64), 7.0 - k as f64 * 0.3],
                distance: 40,
                turn: 0.0,
            });
        }
        pairs
    }

    #[test]
    fn fit_recovers_exact_transform() {
        let truth = Pose2::new(1.5, -0.7, 0.6);
        let pose = fit(&pairs_under(truth, 0)).unwrap();
        assert!(pose.distance_to(&truth) < 1e-9 && (pose.theta - truth.theta).abs() < 1e-9);
    }

    #[test]
    fn algorithm_one_survives_forty_percent_outliers() {
        let truth = Pose2::new(-2.0, 0.4, -1.2);
        let result = align(&pairs_under(truth, 20), &[2.5, 1.0, 0.5, 0.25, 0.25], 5).unwrap();
        assert!(result.candidate_from_reference.distance_to(&truth) < 1e-6);
        assert_eq!(result.inliers.len(), 30);
    }

    #[test]
    fn too_few_pairs_fail() {
        let pairs = pairs_under(Pose2::IDENTITY, 0);
        assert!(align(&pairs[..4], &[1.0], 5).is_none());
        assert!(align(&pairs, &[], 5).is_none());
    }
}
