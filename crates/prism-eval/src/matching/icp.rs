//! Point-to-point ICP on the occupied cells of two grids (Besl & McKay 1992), the baseline of
//! Table IV that starts from the odometry guess.
//!
//! Each iteration pairs every current point `p` (placed by the estimate `T`) with its nearest
//! location point `q` within a shrinking gate, then solves the 2D least-squares rigid fit in
//! closed form: with centroids `p̄`, `q̄` and centred points, `θ = atan2(Σ p×q, Σ p·q)`,
//! `t = q̄ − R(θ)·p̄`. The estimate is accepted when, at the end, at least
//! [`MIN_INLIER_SHARE`] of the current points lie within [`INLIER_DISTANCE`] of a location
//! point.

use super::nearest::NearestPoints;
use prism_topomap::Pose2;

/// Iterations.
const ITERATIONS: usize = 30;
/// Correspondence gate of the first and of the last iteration, metres.
const FIRST_GATE: f64 = 1.5;
const LAST_GATE: f64 = 0.3;
/// An accepted fit has this share of points within [`INLIER_DISTANCE`].
pub const MIN_INLIER_SHARE: f64 = 0.5;
/// Inlier distance of the acceptance test, metres.
pub const INLIER_DISTANCE: f64 = 0.2;

/// Refines `location_from_current` by ICP; `None` when the fit is not accepted.
pub fn icp(current: &[[f64; 2]], location: &NearestPoints, guess: Pose2) -> Option<Pose2> {
    if current.len() < 3 {
        return None;
    }
    let mut estimate = guess;
    for iteration in 0..ITERATIONS {
        let along = iteration as f64 / (ITERATIONS - 1) as f64;
        let gate = FIRST_GATE + (LAST_GATE - FIRST_GATE) * along;
        let pairs: Vec<([f64; 2], [f64; 2])> = current
            .iter()
            .filter_map(|p| {
                let moved = estimate.transform_point(*p);
                location.nearest(moved, gate).map(|q| (*p, q))
            })
            .collect();
        estimate = rigid_fit(&pairs)?;
    }
    let inliers = current
        .iter()
        .filter(|p| {
            location
                .nearest(estimate.transform_point(**p), INLIER_DISTANCE)
                .is_some()
        })
        .count();
    (inliers as f64 >= MIN_INLIER_SHARE * current.len() as f64).then_some(estimate)
}

/// The least-squares rigid transform taking the first points of `pairs` to the second.
pub fn rigid_fit(pairs: &[([f64; 2], [f64; 2])]) -> Option<Pose2> {
    if pairs.len() < 2 {
        return None;
    }
    let n = pairs.len() as f64;
    let (mut p_mean, mut q_mean) = ([0.0; 2], [0.0; 2]);
    for (p, q) in pairs {
        for k in 0..2 {
            p_mean[k] += p[k] / n;
            q_mean[k] += q[k] / n;
        }
    }
    let (mut dot, mut cross) = (0.0, 0.0);
    for (p, q) in pairs {
        let (px, py) = (p[0] - p_mean[0], p[1] - p_mean[1]);
        let (qx, qy) = (q[0] - q_mean[0], q[1] - q_mean[1]);
        dot += px * qx + py * qy;
        cross += px * qy - py * qx;
    }
    let theta = cross.atan2(dot);
    let (sin, cos) = theta.sin_cos();
    let x = q_mean[0] - (cos * p_mean[0] - sin * p_mean[1]);
    let y = q_mean[1] - (sin * p_mean[0] + cos * p_mean[1]);
    let pose = Pose2::new(x, y, theta);
    pose.is_finite().then_some(pose)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An L-shaped room corner with a pillar, every 0.1 m.
    fn corner() -> Vec<[f64; 2]> {
        let mut points = Vec::new();
        for k in 0..60 {
            points.push([k as f64 * 0.1, 0.0]);
            points.push([0.0, k as f64 * 0.1]);
        }
        for k in 0..10 {
            points.push([3.0 + k as f64 * 0.1, 2.0]);
            points.push([3.0, 2.0 + k as f64 * 0.1]);
        }
        points
    }

    #[test]
    fn rigid_fit_is_exact_and_icp_recovers_a_small_offset_to_a_cell() {
        let location = corner();
        let truth = Pose2::new(0.4, -0.3, 0.12);
        // current points = truth⁻¹ · location points, so that truth maps current onto location.
        let current: Vec<[f64; 2]> = location
            .iter()
            .map(|p| truth.inverse().transform_point(*p))
            .collect();
        let pairs: Vec<_> = current
            .iter()
            .copied()
            .zip(location.iter().copied())
            .collect();
        let fit = rigid_fit(&pairs).unwrap();
        assert!(fit.distance_to(&truth) < 1e-9 && (fit.theta - truth.theta).abs() < 1e-9);
        let index = NearestPoints::new(&location);
        let guess = Pose2::new(0.35, -0.22, 0.1);
        let estimate = icp(&current, &index, guess).expect("accepted");
        assert!(estimate.distance_to(&truth) < 0.1, "{estimate:?}");
        assert!((estimate.theta - truth.theta).abs() < 0.03, "{estimate:?}");
    }
}
