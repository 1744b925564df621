//! Relaxing the cycle that a new edge closes: the edges along the graph's path take their
//! share of the cycle's error, in proportion to their uncertainty.
//!
//! A loop closure (Sec. IV-B) measures `u_from_v` directly while the path `u = n₀, n₁, …, n_k
//! = v` predicts it as the composition `f(x) = E₁ · E₂ ⋯ E_k` of its edges. Both are
//! estimates of one pose; the graph has no global coordinates, so the error of the cycle can
//! only be resolved by the edges themselves. With the edges' parameters `x = (E₁, …, E_k)`
//! (each `(x, y, θ)`, block-diagonal covariance `P = diag(Σ₁, …, Σ_k)`) and the measurement `z`
//! of covariance `R`, the edges' posterior is the iterated extended Kalman update
//!
//! ```text
//! xᵢ₊₁ = x₀ + K (z − f(xᵢ) − J (x₀ − xᵢ)),   K = P Jᵀ (J P Jᵀ + R)⁻¹,   Σⱼ' = Σⱼ − Kⱼ Jⱼ Σⱼ
//! ```
//!
//! where `Jⱼ = ∂f/∂Eⱼ`. In `u`'s frame, with `Tⱼ = E₁ ⋯ Eⱼ` the pose of `nⱼ` and `R(·)` its
//! rotation, moving `Eⱼ`'s translation moves everything after it rigidly and turning `Eⱼ`
//! turns everything after it about `nⱼ`:
//!
//! ```text
//! Jⱼ = [[R(Tⱼ₋₁), ⊥(T_k − Tⱼ)], [0, 0, 1]],   ⊥(x, y) = (−y, x)
//! ```
//!
//! So an odometry link made after a pause, whose heading is known to a tenth of a radian,
//! takes nearly all of a cycle's heading error. For a path of one edge this is the Kalman
//! fusion of two estimates of that edge ([`UncertainPose::fused_with`]).
//!
//! Edges fixed by scan matching are held: their Gauss–Newton covariance describes the basin
//! their match converged in, and along a corridor it says too little about the direction the
//! walls leave free, so a long loop's translation error spread over them bends every edge of
//! the loop by a fraction of a degree instead of lengthening the corridor. Held edges still
//! count in the test and in the innovation's covariance; only the adjustable ones move.

use crate::pose::{Pose2, wrap_angle};
use crate::uncertainty::{
    Covariance, UncertainPose, invert, product, transpose, within_chi_square_99,
};

/// Relinearisations of the update: the corrections are a few degrees, where the second
/// iteration already changes the result by a small fraction of the first's step.
const ITERATIONS: usize = 3;

/// The path's edges after the update, and the composed pose they now give for `u_from_v`.
#[derive(Clone, Debug, PartialEq)]
pub struct RelaxedCycle {
    /// The edges in path order, each `nⱼ₋₁_from_nⱼ`.
    pub edges: Vec<UncertainPose>,
    /// `u_from_v` along the corrected path.
    pub start_from_goal: Pose2,
}

/// The update of the module documentation for `edges` (in path order) and a measurement of
/// the path's end-to-end pose. Only the `adjustable` edges move; the others are *considered*
/// (Schmidt's consider filter): their covariance widens the test and the gain's denominator,
/// but they keep their pose. `None` when the measurement fails the 99 % chi-square test
/// against the path's prediction under both covariances (the two disagree: a cycle is no
/// place to spread an error the model says cannot be there), or when the innovation's
/// covariance is singular.
pub fn relax(
    edges: &[UncertainPose],
    adjustable: &[bool],
    measurement: &UncertainPose,
) -> Option<RelaxedCycle> {
    if edges.is_empty() || edges.len() != adjustable.len() || !adjustable.contains(&true) {
        return None;
    }
    let prior: Vec<Pose2> = edges.iter().map(|e| e.pose).collect();
    let mut estimate = prior.clone();
    let mut gains = Vec::new();
    let mut jacobians = Vec::new();
    for iteration in 0..ITERATIONS {
        jacobians = path_jacobians(&estimate);
        let predicted = compose_all(&estimate);
        let mut innovation = difference(&measurement.pose, &predicted);
        for ((jacobian, prior), estimate) in jacobians.iter().zip(&prior).zip(&estimate) {
            let offset = difference(prior, estimate);
            for (r, value) in innovation.iter_mut().enumerate() {
                *value -= (0..3).map(|c| jacobian[r][c] * offset[c]).sum::<f64>();
            }
        }
        let mut total = measurement.covariance.0;
        for (jacobian, edge) in jacobians.iter().zip(edges) {
            total = add(&total, &sandwich(jacobian, &edge.covariance.0));
        }
        let total_inverse = invert(&total)?;
        if iteration == 0 && !within_chi_square_99(mahalanobis(&total_inverse, &innovation)) {
            return None;
        }
        gains = jacobians
            .iter()
            .zip(edges.iter().zip(adjustable))
            .map(|(jacobian, (edge, adjustable))| match adjustable {
                true => product(
                    &product(&edge.covariance.0, &transpose(jacobian)),
                    &total_inverse,
                ),
                false => [[0.0; 3]; 3],
            })
            .collect();
        estimate = prior
            .iter()
            .zip(&gains)
            .map(|(prior, gain)| {
                let step = apply(gain, &innovation);
                Pose2::new(prior.x + step[0], prior.y + step[1], prior.theta + step[2])
            })
            .collect();
    }
    let edges = edges
        .iter()
        .zip(&estimate)
        .zip(gains.iter().zip(&jacobians))
        .map(|((edge, pose), (gain, jacobian))| {
            let reduction = product(&product(gain, jacobian), &edge.covariance.0);
            UncertainPose::new(*pose, Covariance(subtract(&edge.covariance.0, &reduction)))
        })
        .collect();
    Some(RelaxedCycle {
        start_from_goal: compose_all(&estimate),
        edges,
    })
}

/// `Jⱼ = ∂(E₁ ⋯ E_k)/∂Eⱼ` for every edge of the path (module documentation).
fn path_jacobians(edges: &[Pose2]) -> Vec<[[f64; 3]; 3]> {
    let mut poses = Vec::with_capacity(edges.len() + 1);
    poses.push(Pose2::IDENTITY);
    for edge in edges {
        let last = *poses.last().expect("starts with the identity");
        poses.push(last * *edge);
    }
    let end = poses[edges.len()];
    (1..poses.len())
        .map(|j| {
            let (sin, cos) = poses[j - 1].theta.sin_cos();
            let (dx, dy) = (end.x - poses[j].x, end.y - poses[j].y);
            [[cos, -sin, -dy], [sin, cos, dx], [0.0, 0.0, 1.0]]
        })
        .collect()
}

fn compose_all(edges: &[Pose2]) -> Pose2 {
    edges
        .iter()
        .fold(Pose2::IDENTITY, |start, edge| start * *edge)
}

/// `a − b` on `(x, y, θ)`, the heading wrapped.
fn difference(a: &Pose2, b: &Pose2) -> [f64; 3] {
    [a.x - b.x, a.y - b.y, wrap_angle(a.theta - b.theta)]
}

fn apply(m: &[[f64; 3]; 3], v: &[f64; 3]) -> [f64; 3] {
    m.map(|row| row.iter().zip(v).map(|(a, b)| a * b).sum())
}

fn mahalanobis(inverse: &[[f64; 3]; 3], v: &[f64; 3]) -> f64 {
    apply(inverse, v).iter().zip(v).map(|(a, b)| a * b).sum()
}

fn sandwich(jacobian: &[[f64; 3]; 3], covariance: &[[f64; 3]; 3]) -> [[f64; 3]; 3] {
    product(&product(jacobian, covariance), &transpose(jacobian))
}

fn add(a: &[[f64; 3]; 3], b: &[[f64; 3]; 3]) -> [[f64; 3]; 3] {
    std::array::from_fn(|r| std::array::from_fn(|c| a[r][c] + b[r][c]))
}

fn subtract(a: &[[f64; 3]; 3], b: &[[f64; 3]; 3]) -> [[f64; 3]; 3] {
    std::array::from_fn(|r| std::array::from_fn(|c| a[r][c] - b[r][c]))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn edge(x: f64, y: f64, theta: f64, heading_std: f64) -> UncertainPose {
        UncertainPose::new(
            Pose2::new(x, y, theta),
            Covariance::isotropic(0.05, heading_std),
        )
    }

    /// A square corridor loop of four links, one of them made after a pause with its heading
    /// off by 0.25 rad and known to 0.2 rad: a precise loop closure puts the error on that link.
    #[test]
    fn the_uncertain_link_takes_the_cycle_error() {
        let quarter = std::f64::consts::FRAC_PI_2;
        let truth = [
            Pose2::new(4.0, 0.0, quarter),
            Pose2::new(4.0, 0.0, quarter),
            Pose2::new(4.0, 0.0, quarter),
        ];
        let mut edges: Vec<_> = truth
            .iter()
            .map(|p| edge(p.x, p.y, p.theta, 0.01))
            .collect();
        edges[1] = edge(4.0, 0.0, quarter + 0.25, 0.2);
        let closing = compose_all(&truth);
        let measurement = UncertainPose::new(closing, Covariance::isotropic(0.05, 0.01));
        let relaxed =
            relax(&edges, &[true; 3], &measurement).expect("consistent within the link's spread");
        assert!(
            (relaxed.edges[1].pose.theta - quarter).abs() < 0.02,
            "{relaxed:?}"
        );
        for j in [0, 2] {
            assert!(
                (relaxed.edges[j].pose.theta - quarter).abs() < 0.01,
                "{relaxed:?}"
            );
        }
        assert!(
            relaxed.start_from_goal.distance_to(&closing) < 0.1,
            "{relaxed:?}"
        );
        assert!(relaxed.edges[1].covariance.heading_std() < 0.05);
    }

    /// The update agrees with the Kalman fusion of two estimates for a path of one edge, and
    /// refuses a measurement the chi-square test rejects.
    #[test]
    fn one_edge_is_a_fusion_and_contradictions_are_refused() {
        let prior = edge(2.0, 1.0, 0.3, 0.2);
        let measurement = edge(2.1, 0.9, 0.0, 0.02);
        let relaxed = relax(&[prior], &[true], &measurement).unwrap();
        let fused = prior.fused_with(&measurement).unwrap();
        assert!(relaxed.edges[0].pose.distance_to(&fused.pose) < 1e-9);
        assert!((relaxed.edges[0].pose.theta - fused.pose.theta).abs() < 1e-9);
        assert!(relax(&[prior], &[true], &edge(2.0, 1.0, 2.0, 0.02)).is_none());
        assert!(relax(&[prior], &[false], &measurement).is_none());
        assert!(relax(&[], &[], &measurement).is_none());
    }

    /// Held edges keep their pose; the adjustable one takes what it can explain.
    #[test]
    fn held_edges_keep_their_pose() {
        let quarter = std::f64::consts::FRAC_PI_2;
        let mut edges: Vec<_> = (0..3).map(|_| edge(4.0, 0.0, quarter, 0.01)).collect();
        edges[1] = edge(4.0, 0.0, quarter + 0.25, 0.2);
        let closing = compose_all(&[Pose2::new(4.0, 0.0, quarter); 3]);
        let measurement = UncertainPose::new(closing, Covariance::isotropic(0.05, 0.01));
        let relaxed = relax(&edges, &[false, true, false], &measurement).unwrap();
        assert_eq!(relaxed.edges[0].pose, edges[0].pose);
        assert_eq!(relaxed.edges[2].pose, edges[2].pose);
        assert!(
            (relaxed.edges[1].pose.theta - quarter).abs() < 0.02,
            "{relaxed:?}"
        );
    }
}
