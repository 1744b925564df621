//! The batch-hard triplet margin loss (Hermans et al., 2017), MSSPlace-G's training objective
//! (Sec. IV-B):
//!
//! `L = mean_a max(0, max_{p ∈ P(a)} ‖d_a − d_p‖ − min_{n ∈ N(a)} ‖d_a − d_n‖ + m)`
//!
//! over the anchors `a` of a batch that have at least one positive (a frame within 3 m,
//! `P(a)`) and one negative (beyond 10 m or in another building, `N(a)`); frames in between are
//! neither. For unit descriptors `‖d_a − d_b‖² = 2 − 2 d_a·d_b`, so one matrix product gives
//! every distance.

use burn::tensor::{Device, Tensor, TensorData};
use serde::{Deserialize, Serialize};

/// How two frames of a batch relate.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Pair {
    /// The same place: a positive.
    Same,
    /// Far apart: a negative.
    Different,
    /// Neither (or the frame itself).
    Ignored,
}

/// The margin `m`, for unit-length descriptors.
pub const MARGIN: f32 = 0.2;

/// Which triplets of a batch the loss averages.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Mining {
    /// Per anchor, its farthest positive and nearest negative (the paper's choice).
    Hardest,
    /// Every (anchor, positive, negative) triplet that violates the margin, averaged: more
    /// gradient early in training, when the hardest triplets of a fresh network all look
    /// alike. It learned faster in the few epochs a CPU allows (docs/experiments.md).
    #[default]
    All,
}

/// The masks of `pairs` and the distance matrix of unit `descriptors`.
fn masks_and_distances(
    descriptors: Tensor<2>,
    pairs: &[Pair],
    device: &Device,
) -> (Tensor<2>, Tensor<2>, Tensor<2>) {
    let [frames, _] = descriptors.dims();
    let mask = |kind: Pair| {
        let values: Vec<f32> = pairs
            .iter()
            .map(|p| f32::from(u8::from(*p == kind)))
            .collect();
        Tensor::<2>::from_data(TensorData::new(values, [frames, frames]), device)
    };
    let similarity = descriptors.clone().matmul(descriptors.transpose());
    let distance = (similarity.mul_scalar(-2.0).add_scalar(2.0))
        .clamp_min(1e-8)
        .sqrt();
    (mask(Pair::Same), mask(Pair::Different), distance)
}

/// The triplet loss of a batch by `mining`.
pub fn triplet_loss(
    descriptors: Tensor<2>,
    pairs: &[Pair],
    mining: Mining,
    device: &Device,
) -> Tensor<1> {
    match mining {
        Mining::Hardest => batch_hard_loss(descriptors, pairs, device),
        Mining::All => batch_all_loss(descriptors, pairs, device),
    }
}

/// `mean over the violating triplets of max(0, ‖d_a − d_p‖ − ‖d_a − d_n‖ + m)`, every
/// positive and negative of every anchor (0 when no triplet violates the margin).
pub fn batch_all_loss(descriptors: Tensor<2>, pairs: &[Pair], device: &Device) -> Tensor<1> {
    let (positive, negative, distance) = masks_and_distances(descriptors, pairs, device);
    let valid = positive.unsqueeze_dim::<3>(2) * negative.unsqueeze_dim::<3>(1);
    let hinge = (distance.clone().unsqueeze_dim::<3>(2) - distance.unsqueeze_dim::<3>(1))
        .add_scalar(MARGIN)
        .clamp_min(0.0)
        * valid;
    let active = hinge
        .clone()
        .greater_elem(1e-6)
        .float()
        .sum()
        .detach()
        .clamp_min(1.0);
    hinge.sum() / active
}

/// The loss of a batch of unit descriptors `[frames, dimension]` whose pairs relate as `pairs`
/// (row-major, `frames × frames`). A batch without any valid anchor gives 0.
pub fn batch_hard_loss(descriptors: Tensor<2>, pairs: &[Pair], device: &Device) -> Tensor<1> {
    let (positive, negative, distance) = masks_and_distances(descriptors, pairs, device);
    // Distances are ≥ 0, so masking a non-positive to 0 leaves the row maximum to a positive.
    let hardest_positive = (distance.clone() * positive.clone()).max_dim(1);
    // Non-negatives are pushed beyond any unit-vector distance (at most 2).
    let far = (negative.clone().neg().add_scalar(1.0)).mul_scalar(4.0);
    let hardest_negative = (distance + far).min_dim(1);
    let valid = positive.max_dim(1) * negative.max_dim(1);
    let hinge = (hardest_positive - hardest_negative)
        .add_scalar(MARGIN)
        .clamp_min(0.0)
        * valid.clone();
    let anchors = valid.sum().clamp_min(1.0);
    hinge.sum() / anchors
}

#[cfg(test)]
mod tests {
    use super::*;

    fn loss_of(rows: [[f32; 2]; 3], pairs: &[Pair]) -> f32 {
        let device = Device::flex();
        let descriptors = Tensor::<2>::from_floats(rows, &device);
        batch_hard_loss(descriptors, pairs, &device).into_scalar::<f32>()
    }

    use Pair::{Different as D, Ignored as I, Same as S};

    #[test]
    fn a_positive_nearer_than_the_negative_by_the_margin_costs_nothing() {
        // Frames 0 and 1 are the same place, 2 is far; 0 and 1 coincide, 2 is orthogonal.
        let pairs = [I, S, D, S, I, D, D, D, I];
        assert!(loss_of([[1.0, 0.0], [1.0, 0.0], [0.0, 1.0]], &pairs).abs() < 1e-5);
    }

    #[test]
    fn a_negative_nearer_than_the_positive_costs_the_gap_plus_the_margin() {
        // Descriptor 2 equals 0 although frame 2 is far; 1 is orthogonal although it is near.
        let pairs = [I, S, D, S, I, D, D, D, I];
        let loss = loss_of([[1.0, 0.0], [0.0, 1.0], [1.0, 0.0]], &pairs);
        // Anchor 0: √2 − 0 + m; anchor 1: √2 − √2 + m; anchor 2 has no positive.
        let expected = (std::f32::consts::SQRT_2 + 2.0 * MARGIN) / 2.0;
        assert!((loss - expected).abs() < 1e-4, "{loss} vs {expected}");
    }
}
