//! Descriptor matching: exact Hamming 2-NN from the reference features to the candidate
//! features with Lowe's ratio test (plus, for ORB, the plain nearest neighbours), and a
//! spatially gated variant for pre-aligned grids, where only candidates within `search_radius`
//! metres of a reference keypoint compete (replacing the authors' non-metric "distance bytes",
//! `docs/reference-differences.md#descriptor-matching`).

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
    /// Candidate keypoint orientation minus reference keypoint orientation, radians: the
    /// turn of the motion if the match is right (0 for unsteered corners).
    pub turn: f64,
}

/// The two kinds of ORB matches, from one pass over the descriptor distances.
#[derive(Clone, Debug, Default)]
pub struct OrbMatches {
    /// Nearest neighbours that pass Lowe's ratio test against the second nearest.
    pub ratio_tested: Vec<Correspondence>,
    /// Nearest neighbours among candidate keypoints found at most `max_octave_gap` pyramid
    /// levels from the reference keypoint (both grids share one scale), without the ratio
    /// test, for [`super::consensus`]; empty unless asked for.
    pub nearest: Vec<Correspondence>,
}

/// Matches every reference feature against all candidate features; the plain nearest
/// neighbours only when `max_octave_gap` is given.
pub fn orb_matches(
    reference: &Features,
    candidate: &Features,
    ratio: f32,
    max_octave_gap: Option<u8>,
) -> OrbMatches {
    let mut matches = OrbMatches::default();
    let octave = |features: &Features, k: usize| features.octaves.get(k).copied().unwrap_or(0);
    for_each_row(reference, candidate, |k, point, row| {
        if let Some((distance, index)) = ratio_tested(row, ratio, |_| true) {
            matches.ratio_tested.push(correspondence(
                reference, candidate, k, index, distance, point,
            ));
        }
        let Some(gap) = max_octave_gap else {
            return;
        };
        let level = octave(reference, k);
        let nearest = row
            .iter()
            .enumerate()
            .filter(|(index, _)| octave(candidate, *index).abs_diff(level) <= gap)
            .map(|(index, distance)| (*distance, index))
            .min();
        if let Some((distance, index)) = nearest {
            matches.nearest.push(correspondence(
                reference, candidate, k, index, distance, point,
            ));
        }
    });
    matches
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
    let mut out = Vec::new();
    for_each_row(reference, candidate, |k, point, row| {
        let admissible = |index: usize| {
            let other = candidate.points[index];
            let (dx, dy) = (point[0] - other[0], point[1] - other[1]);
            dx * dx + dy * dy <= radius_squared
        };
        if let Some((distance, index)) = ratio_tested(row, ratio, admissible) {
            out.push(correspondence(
                reference, candidate, k, index, distance, point,
            ));
        }
    });
    out
}

/// Calls `visit(k, point, row)` for each reference feature `k`, with `row` its Hamming
/// distances to every candidate feature (one buffer, reused).
fn for_each_row(
    reference: &Features,
    candidate: &Features,
    mut visit: impl FnMut(usize, [f64; 2], &[u32]),
) {
    let mut row = Vec::with_capacity(candidate.len());
    for (k, (point, descriptor)) in reference
        .points
        .iter()
        .zip(&reference.descriptors)
        .enumerate()
    {
        distances(descriptor, &candidate.descriptors, &mut row);
        visit(k, *point, &row);
    }
}

/// The nearest admissible candidate `(distance, index)` of a row of distances, if it passes
/// the ratio test against the second nearest admissible one. A keypoint with a single
/// admissible neighbour has no second best to compare with and passes.
fn ratio_tested(
    row: &[u32],
    ratio: f32,
    admissible: impl Fn(usize) -> bool,
) -> Option<(u32, usize)> {
    let mut best: Option<(u32, usize)> = None;
    let mut second = u32::MAX;
    for (index, &distance) in row.iter().enumerate() {
        if !admissible(index) {
            continue;
        }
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
    let (distance, index) = best?;
    (second == u32::MAX || (distance as f32) < ratio * second as f32).then_some((distance, index))
}

/// Hamming distances from `descriptor` to each of `others`, into `row`. Uses the CPU's
/// `popcnt` instruction where it has one (checked at run time, so the binary stays portable).
fn distances(descriptor: &BinaryDescriptor, others: &[BinaryDescriptor], row: &mut Vec<u32>) {
    row.clear();
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("popcnt") {
        // SAFETY: the CPU supports `popcnt`, as checked just above.
        unsafe { distances_popcnt(descriptor, others, row) };
        return;
    }
    distances_portable(descriptor, others, row);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "popcnt")]
fn distances_popcnt(
    descriptor: &BinaryDescriptor,
    others: &[BinaryDescriptor],
    row: &mut Vec<u32>,
) {
    distances_portable(descriptor, others, row);
}

#[inline(always)]
fn distances_portable(
    descriptor: &BinaryDescriptor,
    others: &[BinaryDescriptor],
    row: &mut Vec<u32>,
) {
    let words = descriptor_words(descriptor);
    row.extend(others.iter().map(|other| {
        let other = descriptor_words(other);
        (0..4)
            .map(|k| (words[k] ^ other[k]).count_ones())
            .sum::<u32>()
    }));
}

#[inline(always)]
fn descriptor_words(descriptor: &BinaryDescriptor) -> [u64; 4] {
    std::array::from_fn(|k| u64::from_ne_bytes(std::array::from_fn(|i| descriptor[8 * k + i])))
}

fn correspondence(
    reference: &Features,
    candidate: &Features,
    reference_index: usize,
    candidate_index: usize,
    distance: u32,
    point: [f64; 2],
) -> Correspondence {
    let angle = |features: &Features, k: usize| features.angles.get(k).copied().unwrap_or(0.0);
    Correspondence {
        in_reference: point,
        in_candidate: candidate.points[candidate_index],
        distance,
        turn: crate::pose::wrap_angle(
            angle(candidate, candidate_index) - angle(reference, reference_index),
        ),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ratio_test_drops_ambiguous_matches() {
        let reference = Features {
            points: vec![[0.0, 0.0]],
            descriptors: vec![[0u8; 32]],
            ..Features::default()
        };
        let mut near = [0u8; 32];
        near[0] = 0b1;
        let mut far = [0u8; 32];
        far[..4].copy_from_slice(&[0xff; 4]);
        let distinct = Features {
            points: vec![[1.0, 0.0], [5.0, 0.0]],
            descriptors: vec![near, far],
            ..Features::default()
        };
        let ratio_tested =
            |candidate: &Features| orb_matches(&reference, candidate, 0.8, None).ratio_tested;
        assert_eq!(ratio_tested(&distinct).len(), 1);
        let ambiguous = Features {
            points: vec![[1.0, 0.0], [5.0, 0.0]],
            descriptors: vec![near, near],
            ..Features::default()
        };
        assert!(ratio_tested(&ambiguous).is_empty());
        // Without the ratio test the nearest neighbour is kept.
        assert_eq!(
            orb_matches(&reference, &ambiguous, 0.8, Some(0))
                .nearest
                .len(),
            1
        );
        // The gate removes the far twin, so the match is unambiguous again.
        assert_eq!(gated_matches(&reference, &ambiguous, 0.8, 2.0).len(), 1);
    }

    fn features(descriptors: Vec<[u8; 32]>, octaves: Vec<u8>) -> Features {
        Features {
            points: (0..descriptors.len()).map(|k| [k as f64, 0.0]).collect(),
            angles: vec![0.0; descriptors.len()],
            descriptors,
            octaves,
        }
    }

    /// A match's `(distance, candidate index)`.
    type Match = Option<(u32, usize)>;

    /// The plain computation: every distance sorted, for reference feature `k`: the
    /// ratio-tested nearest neighbour and the nearest within `gap` octaves.
    fn plain(
        reference: &Features,
        candidate: &Features,
        k: usize,
        ratio: f32,
        gap: u8,
    ) -> (Match, Match) {
        let distance = |j: usize| -> u32 {
            (reference.descriptors[k]
                .iter()
                .zip(&candidate.descriptors[j]))
            .map(|(a, b)| (a ^ b).count_ones())
            .sum()
        };
        let mut all: Vec<(u32, usize)> = (0..candidate.len()).map(|j| (distance(j), j)).collect();
        all.sort();
        let ratio_tested = match all.as_slice() {
            [] => None,
            [only] => Some(*only),
            [best, second, ..] => ((best.0 as f32) < ratio * second.0 as f32).then_some(*best),
        };
        let level = reference.octaves[k];
        let nearest = all
            .iter()
            .find(|(_, j)| candidate.octaves[*j].abs_diff(level) <= gap)
            .copied();
        (ratio_tested, nearest)
    }

    proptest::proptest! {
        #[test]
        fn one_pass_matches_the_sorted_distances(
            reference in proptest::collection::vec((proptest::array::uniform32(0u8..4), 0u8..8), 1..6),
            candidate in proptest::collection::vec((proptest::array::uniform32(0u8..4), 0u8..8), 0..12),
            gap in 0u8..3,
        ) {
            let (descriptors, octaves) = reference.into_iter().unzip();
            let reference = features(descriptors, octaves);
            let (descriptors, octaves) = candidate.into_iter().unzip();
            let candidate = features(descriptors, octaves);
            let matches = orb_matches(&reference, &candidate, 0.8, Some(gap));
            let (mut ratio_tested, mut nearest) = (Vec::new(), Vec::new());
            for k in 0..reference.len() {
                let (r, n) = plain(&reference, &candidate, k, 0.8, gap);
                ratio_tested.extend(r.map(|(d, j)| (k, j, d)));
                nearest.extend(n.map(|(d, j)| (k, j, d)));
            }
            let found = |list: &[Correspondence]| -> Vec<(usize, usize, u32)> {
                list.iter()
                    .map(|c| (c.in_reference[0] as usize, c.in_candidate[0] as usize, c.distance))
                    .collect()
            };
            proptest::prop_assert_eq!(found(&matches.ratio_tested), ratio_tested);
            proptest::prop_assert_eq!(found(&matches.nearest), nearest);
        }
    }
}
