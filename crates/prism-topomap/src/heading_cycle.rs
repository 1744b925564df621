//! The heading error of a cycle, shared among its edges by their heading uncertainty.
//!
//! A new edge between two locations that the graph already connects measures the path
//! between them once more. Headings compose by addition, `θ(T₁ ⊕ … ⊕ Tₙ) = Σ θⱼ`, so the
//! heading of the measured edge against the path's is a linear measurement of the path's
//! edges, and its Kalman update is exact (no linearisation): with the innovation
//! `ν = θ_measured − Σ θⱼ` (wrapped), its variance `S = Σ Pⱼ[θθ] + R[θθ]`, each edge moves by
//! `Pⱼ[·θ] ν / S` and its covariance shrinks by `Pⱼ[·θ] Pⱼ[θ·] / S`. The edge that
//! dead reckoning made through a turn, whose heading is known to ten degrees, takes almost
//! all of the error; edges fixed by scan matches keep theirs. Positions are left to their
//! correlation with the heading within each edge: a corridor's scan match fixes the heading
//! but not the position along it, so the path's translation is no trustworthy measurement.
//!
//! The edges keep their marginal covariances only; the correlations the update creates
//! between them are dropped, as the graph stores one covariance per edge.

use crate::pose::wrap_angle;
use crate::uncertainty::UncertainPose;

/// `χ²` bound of one degree of freedom at 99 %.
const CHI_SQUARE_1_99: f64 = 6.635;

/// The heading innovation `ν` applied, or `None` (nothing changed) when the path is empty,
/// the variances are not positive, or `ν² / S` exceeds the 99 % bound (the measurement and
/// the path disagree beyond their uncertainty: one of them is wrong, not just noisy).
/// `edges` are the path's edges in order, `measured` the new edge over the same path.
pub fn share_heading_error(edges: &mut [UncertainPose], measured: &UncertainPose) -> Option<f64> {
    if edges.is_empty() {
        return None;
    }
    let path_heading: f64 = edges.iter().map(|edge| edge.pose.theta).sum();
    let innovation = wrap_angle(measured.pose.theta - path_heading);
    let variance: f64 = edges
        .iter()
        .map(|edge| edge.covariance.0[2][2])
        .sum::<f64>()
        + measured.covariance.0[2][2];
    // Written so that a not-a-number variance or innovation counts as inconsistent.
    let consistent = variance > 0.0 && innovation * innovation / variance <= CHI_SQUARE_1_99;
    if !consistent {
        return None;
    }
    for edge in edges.iter_mut() {
        let column = [0, 1, 2].map(|r| edge.covariance.0[r][2]);
        edge.pose.x += column[0] * innovation / variance;
        edge.pose.y += column[1] * innovation / variance;
        edge.pose.theta = wrap_angle(edge.pose.theta + column[2] * innovation / variance);
        for (r, row) in edge.covariance.0.iter_mut().enumerate() {
            for (c, value) in row.iter_mut().enumerate() {
                *value -= column[r] * column[c] / variance;
            }
        }
    }
    Some(innovation)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pose::Pose2;
    use crate::uncertainty::Covariance;

    fn edge(theta: f64, heading_std: f64) -> UncertainPose {
        UncertainPose::new(
            Pose2::new(2.0, 0.0, theta),
            Covariance::isotropic(0.1, heading_std),
        )
    }

    /// A square loop of four matched edges and one dead-reckoned link 0.2 rad off: the
    /// link takes almost all of the closing edge's heading error, the cycle then closes in
    /// heading, and the link's heading variance shrinks.
    #[test]
    fn the_least_certain_edge_takes_the_heading_error() {
        let quarter = std::f64::consts::FRAC_PI_2;
        let mut edges = vec![
            edge(quarter, 0.02),
            edge(quarter + 0.2, 0.2),
            edge(quarter, 0.02),
            edge(quarter, 0.02),
        ];
        let closing = edge(0.0, 0.02);
        let before = edges.clone();
        let innovation = share_heading_error(&mut edges, &closing).unwrap();
        assert!((innovation + 0.2).abs() < 1e-9);
        let moved: Vec<f64> = edges
            .iter()
            .zip(&before)
            .map(|(after, before)| wrap_angle(after.pose.theta - before.pose.theta))
            .collect();
        assert!(moved[1] < -0.19, "{moved:?}");
        assert!(
            moved
                .iter()
                .enumerate()
                .all(|(j, m)| j == 1 || m.abs() < 0.002)
        );
        let total: f64 = edges.iter().map(|e| e.pose.theta).sum();
        assert!(wrap_angle(total).abs() < 0.005);
        assert!(edges[1].covariance.heading_std() < 0.05);
    }

    /// A closing edge that contradicts the path beyond the summed uncertainty changes
    /// nothing.
    #[test]
    fn an_inconsistent_cycle_changes_nothing() {
        let mut edges = vec![edge(0.0, 0.02), edge(0.0, 0.02)];
        let before = edges.clone();
        assert!(share_heading_error(&mut edges, &edge(0.5, 0.02)).is_none());
        assert_eq!(edges, before);
        assert!(share_heading_error(&mut [], &edge(0.0, 0.02)).is_none());
    }
}
