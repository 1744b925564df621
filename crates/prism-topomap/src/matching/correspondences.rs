//! Descriptor matching: exact Hamming 2-NN from the reference features to the candidate
//! features with Lowe's ratio test (plus, for ORB, the plain nearest neighbours), and a
//! spatially gated variant for pre-aligned grids, where only candidates within `search_radius`
//! metres of a reference keypoint compete (replacing the authors' non-metric "distance bytes",
//! `docs/reference-differences.md#descriptor-matching`).

use super::features::Features;
use super::hamming;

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
    let Some(gap) = max_octave_gap else {
        // The ratio test alone needs each row's two nearest only.
        let mut row = Vec::new();
        for (k, (point, descriptor)) in reference
            .points
            .iter()
            .zip(&reference.descriptors)
            .enumerate()
        {
            let nearest = hamming::two_nearest_of(descriptor, &candidate.descriptors, &mut row);
            if let Some((best, second)) = nearest
                && passes_ratio_test(hamming::distance(best), second, ratio)
            {
                let pair = correspondence(reference, candidate, k, best, *point);
                matches.ratio_tested.push(pair);
            }
        }
        return matches;
    };
    let octave = |features: &Features, k: usize| features.octaves.get(k).copied().unwrap_or(0);
    // Per reference pyramid level, the candidates too many levels away (`u32::MAX`).
    let mut excluded_at_level: Vec<Option<Vec<u32>>> = vec![None; 256];
    for_each_row(reference, candidate, |k, point, row| {
        let Some((best, second)) = hamming::two_nearest(row) else {
            return;
        };
        if passes_ratio_test(hamming::distance(best), second, ratio) {
            matches
                .ratio_tested
                .push(correspondence(reference, candidate, k, best, point));
        }
        let level = octave(reference, k);
        let excluded = excluded_at_level[usize::from(level)].get_or_insert_with(|| {
            (0..row.len())
                .map(|j| match octave(candidate, j).abs_diff(level) <= gap {
                    true => 0,
                    false => u32::MAX,
                })
                .collect()
        });
        if let Some(key) = hamming::nearest_among(row, excluded) {
            matches
                .nearest
                .push(correspondence(reference, candidate, k, key, point));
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
    // The row's keys of the candidates near the reference keypoint (one buffer, reused).
    let mut admissible = Vec::new();
    for_each_row(reference, candidate, |k, point, row| {
        let near = |index: usize| {
            let other = candidate.points[index];
            let (dx, dy) = (point[0] - other[0], point[1] - other[1]);
            dx * dx + dy * dy <= radius_squared
        };
        admissible.clear();
        admissible.extend(row.iter().copied().filter(|&key| near(hamming::index(key))));
        let Some((best, second)) = hamming::two_nearest(&admissible) else {
            return;
        };
        if passes_ratio_test(hamming::distance(best), second, ratio) {
            out.push(correspondence(reference, candidate, k, best, point));
        }
    });
    out
}

/// Lowe's ratio test: the nearest neighbour is kept when it is clearly nearer than the second
/// nearest, `d₁ < ratio · d₂`. A keypoint with a single neighbour has no second best to
/// compare with and passes.
fn passes_ratio_test(nearest: u32, second: Option<u32>, ratio: f32) -> bool {
    second.is_none_or(|second| (nearest as f32) < ratio * second as f32)
}

/// Calls `visit(k, point, row)` for each reference feature `k`, with `row` its
/// [`hamming`] keys against every candidate feature (one buffer, reused).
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
        hamming::fill_row(descriptor, &candidate.descriptors, &mut row);
        visit(k, *point, &row);
    }
}

/// The pair of reference feature `reference_index` (at `point`) and the candidate feature
/// of [`hamming`] key `key`.
fn correspondence(
    reference: &Features,
    candidate: &Features,
    reference_index: usize,
    key: u32,
    point: [f64; 2],
) -> Correspondence {
    let candidate_index = hamming::index(key);
    let angle = |features: &Features, k: usize| features.angles.get(k).copied().unwrap_or(0.0);
    Correspondence {
        in_reference: point,
        in_candidate: candidate.points[candidate_index],
        distance: hamming::distance(key),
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
