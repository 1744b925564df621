//! Descriptor matching (`REFERENCE_IMPL.md` §2.4): exact Hamming 2-NN from the reference
//! features to the candidate features with Lowe's ratio test, and a spatially gated variant
//! for pre-aligned grids, where only candidates within `search_radius` metres of a reference
//! keypoint compete (replacing the reference's non-metric "distance bytes", §2.3).

use super::features::{BinaryDescriptor, Features};

/// A putative point pair: the same wall corner seen in both grids.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Correspondence {
    /// Keypoint in the reference (current) grid, metres.
    pub in_reference: [f64; 2],
    /// Keypoint in the candidate (location) grid, metres.
    pub in_candidate: [f64; 2],
    /// Hamming distance of the two descriptors, bits.
    pub distance: u32,
}

fn hamming(a: &BinaryDescriptor, b: &BinaryDescriptor) -> u32 {
    a.iter().zip(b).map(|(x, y)| (x ^ y).count_ones()).sum()
}

/// Ratio-tested nearest neighbours over all candidate features.
pub fn ratio_matches(
    reference: &Features,
    candidate: &Features,
    ratio: f32,
) -> Vec<Correspondence> {
    gated(reference, candidate, ratio, |_, _| true)
}

/// Ratio-tested nearest neighbours among candidate features within `search_radius` metres
/// of the reference keypoint (both grids in the same frame after pre-alignment).
pub fn gated_matches(
    reference: &Features,
    candidate: &Features,
    ratio: f32,
    search_radius: f64,
) -> Vec<Correspondence> {
    let radius_squared = search_radius * search_radius;
    gated(reference, candidate, ratio, |p, q| {
        let (dx, dy) = (p[0] - q[0], p[1] - q[1]);
        dx * dx + dy * dy <= radius_squared
    })
}

fn gated(
    reference: &Features,
    candidate: &Features,
    ratio: f32,
    admissible: impl Fn(&[f64; 2], &[f64; 2]) -> bool,
) -> Vec<Correspondence> {
    let mut out = Vec::new();
    for (point, descriptor) in reference.points.iter().zip(&reference.descriptors) {
        let mut best: Option<(u32, usize)> = None;
        let mut second = u32::MAX;
        for (index, (other_point, other)) in candidate
            .points
            .iter()
            .zip(&candidate.descriptors)
            .enumerate()
        {
            if !admissible(point, other_point) {
                continue;
            }
            let distance = hamming(descriptor, other);
            match best {
                Some((best_distance, _)) if distance >= best_distance => {
                    second = second.min(distance);
                }
                _ => {
                    if let Some((best_distance, _)) = best {
                        second = best_distance;
                    }
                    best = Some((distance, index));
                }
            }
        }
        let Some((distance, index)) = best else {
            continue;
        };
        // A keypoint with a single admissible neighbour has no second best to compare with.
        if second == u32::MAX || (distance as f32) < ratio * second as f32 {
            out.push(Correspondence {
                in_reference: *point,
                in_candidate: candidate.points[index],
                distance,
            });
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ratio_test_drops_ambiguous_matches() {
        let reference = Features {
            points: vec![[0.0, 0.0]],
            descriptors: vec![[0u8; 32]],
        };
        let mut near = [0u8; 32];
        near[0] = 0b1;
        let mut far = [0u8; 32];
        far[..4].copy_from_slice(&[0xff; 4]);
        let distinct = Features {
            points: vec![[1.0, 0.0], [5.0, 0.0]],
            descriptors: vec![near, far],
        };
        assert_eq!(ratio_matches(&reference, &distinct, 0.8).len(), 1);
        let ambiguous = Features {
            points: vec![[1.0, 0.0], [5.0, 0.0]],
            descriptors: vec![near, near],
        };
        assert!(ratio_matches(&reference, &ambiguous, 0.8).is_empty());
        // The gate removes the far twin, so the match is unambiguous again.
        assert_eq!(gated_matches(&reference, &ambiguous, 0.8, 2.0).len(), 1);
    }
}
