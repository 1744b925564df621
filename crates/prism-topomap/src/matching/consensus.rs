//! Pairwise-consistent sets of nearest-neighbour matches: putative pairs for Algorithm 1
//! that the ratio test would drop.
//!
//! Wall images repeat themselves (straight walls, door frames, equal rooms), so Lowe's ratio
//! test discards most correct ORB matches between grids seen from several metres apart or
//! turned by a large angle: where matching fails, a few plain nearest neighbours are still
//! correct, but the ratio test keeps only a small part of them. A rigid motion, however,
//! leaves two invariants that random matches rarely share:
//!
//! - distances: `‖p_i − p_j‖ = ‖q_i − q_j‖` for two correct matches `i`, `j`
//!   (`p` in the reference grid, `q` in the candidate grid);
//! - turns: every correct match turns its keypoint's orientation by the motion's angle `θ`,
//!   `φ_q − φ_p ≈ θ` (oriented FAST's orientation is noisy, but for most correct matches
//!   within the turn tolerance below), and the segment `p_i → p_j` turns by the same `θ`
//!   into `q_i → q_j`.
//!
//! Each match `i` is taken in turn as an anchor; the matches consistent with it in distance
//! and both turns are counted, and the anchors with the most give the sets. This is `O(N²)`
//! in cheap arithmetic (no trigonometry in the loop).

use super::correspondences::Correspondence;
use crate::pose::wrap_angle;
use std::f64::consts::{PI, TAU};

/// Two matches are consistent when their distances differ by less than this, metres.
const DISTANCE_TOLERANCE: f64 = 0.3;
/// ... and their turns differ by less than 20°: the cosine of that angle.
const COS_TURN_TOLERANCE: f64 = 0.939_692_620_785_908_4;
/// The turn window searched for consistent matches, radians: a little over 20°.
const TURN_WINDOW: f64 = 0.36;
/// Segments shorter than this, metres, do not test the turn (their direction is noise).
const MIN_SEGMENT: f64 = 1.0;

/// The sets of matches consistent with the best anchors, largest first, at most `limit`:
/// each anchor in turn, most consistent matches first, skipping anchors that belong to a set
/// already taken, and anchors with fewer than two consistent matches. Several sets are
/// returned because a repeated structure (a row of equal door frames) can gather a larger
/// consistent set than the true motion; [`super::hypotheses`] chooses among them.
pub fn consistent_sets(pairs: &[Correspondence], limit: usize) -> Vec<Vec<Correspondence>> {
    if limit == 0 {
        return Vec::new();
    }
    let turns: Vec<[f64; 2]> = pairs.iter().map(|p| [p.turn.cos(), p.turn.sin()]).collect();
    let by_turn = ByTurn::new(pairs);
    let members = |i: usize| -> Vec<usize> {
        let mut set: Vec<usize> = by_turn
            .near(pairs[i].turn)
            .filter(|&j| j == i || consistent(&pairs[i], turns[i], &pairs[j], turns[j]))
            .collect();
        set.sort_unstable();
        set
    };
    let mut anchors: Vec<(usize, usize)> = (0..pairs.len())
        .map(|i| {
            let count = by_turn
                .near(pairs[i].turn)
                .filter(|&j| j != i && consistent(&pairs[i], turns[i], &pairs[j], turns[j]))
                .count();
            (count, i)
        })
        .filter(|(count, _)| *count >= 2)
        .collect();
    anchors.sort_by(|a, b| b.0.cmp(&a.0).then(a.1.cmp(&b.1)));
    let mut taken = vec![false; pairs.len()];
    let mut sets = Vec::new();
    for (_, anchor) in anchors {
        if sets.len() == limit {
            break;
        }
        if taken[anchor] {
            continue;
        }
        let set = members(anchor);
        for &j in &set {
            taken[j] = true;
        }
        sets.push(set.into_iter().map(|j| pairs[j]).collect());
    }
    sets
}

/// Match indices sorted by turn, so that only the matches whose turn is within the tolerance
/// of an anchor's are tested (a ninth of them for uniformly spread wrong turns).
struct ByTurn {
    /// `(turn, index)`, turns in `[−π, π]`, ascending.
    sorted: Vec<(f64, usize)>,
}

impl ByTurn {
    /// Turns are wrapped to `[−π, π]` first.
    fn new(pairs: &[Correspondence]) -> Self {
        let mut sorted: Vec<(f64, usize)> = pairs
            .iter()
            .enumerate()
            .map(|(k, p)| (wrap_angle(p.turn), k))
            .collect();
        sorted.sort_by(|a, b| a.0.total_cmp(&b.0));
        Self { sorted }
    }

    /// Indices whose turn lies within [`TURN_WINDOW`] of `turn` (across ±π too); a superset
    /// of those passing the exact test of [`consistent`].
    fn near(&self, turn: f64) -> impl Iterator<Item = usize> + '_ {
        let turn = wrap_angle(turn);
        let range = |low: f64, high: f64| {
            let start = self.sorted.partition_point(|(t, _)| *t < low);
            let end = self.sorted.partition_point(|(t, _)| *t <= high);
            start..end.max(start)
        };
        let (low, high) = (turn - TURN_WINDOW, turn + TURN_WINDOW);
        let middle = range(low, high);
        // The parts of the window beyond ±π wrap around to the other end.
        let wrapped_low = if low < -PI {
            range(low + TAU, PI)
        } else {
            0..0
        };
        let wrapped_high = if high > PI {
            range(-PI, high - TAU)
        } else {
            0..0
        };
        middle
            .chain(wrapped_low)
            .chain(wrapped_high)
            .map(|k| self.sorted[k].1)
    }
}

/// True when `a` and `b` can both be correct under one rigid motion turning by about
/// `a.turn`. `turn_*` are `[cos, sin]` of the matches' turns.
fn consistent(a: &Correspondence, turn_a: [f64; 2], b: &Correspondence, turn_b: [f64; 2]) -> bool {
    // The two keypoint turns agree.
    if turn_a[0] * turn_b[0] + turn_a[1] * turn_b[1] < COS_TURN_TOLERANCE {
        return false;
    }
    let p = [
        b.in_reference[0] - a.in_reference[0],
        b.in_reference[1] - a.in_reference[1],
    ];
    let q = [
        b.in_candidate[0] - a.in_candidate[0],
        b.in_candidate[1] - a.in_candidate[1],
    ];
    // `sqrt` rather than `hypot`: no overflow is possible here, and it is several times faster.
    let length_p = (p[0] * p[0] + p[1] * p[1]).sqrt();
    let length_q = (q[0] * q[0] + q[1] * q[1]).sqrt();
    if (length_p - length_q).abs() >= DISTANCE_TOLERANCE {
        return false;
    }
    if length_p < MIN_SEGMENT {
        return true;
    }
    // The segment turns by the anchor's turn: R(θ_a)·p points along q.
    let rotated = [
        turn_a[0] * p[0] - turn_a[1] * p[1],
        turn_a[1] * p[0] + turn_a[0] * p[1],
    ];
    let dot = rotated[0] * q[0] + rotated[1] * q[1];
    dot >= COS_TURN_TOLERANCE * length_p * length_q
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pose::Pose2;

    #[test]
    fn finds_the_rigid_group_among_random_matches() {
        let motion = Pose2::new(3.0, -1.0, 1.9);
        let mut pairs = Vec::new();
        for k in 0..12 {
            let p = [(k as f64 * 1.7).sin() * 9.0, (k as f64 * 0.6).cos() * 7.0];
            pairs.push(Correspondence {
                in_reference: p,
                in_candidate: motion.transform_point(p),
                distance: 30,
                turn: motion.theta + 0.1 * (k as f64 * 2.3).sin(),
            });
        }
        for k in 0..200 {
            let f = k as f64;
            pairs.push(Correspondence {
                in_reference: [(f * 0.77).sin() * 10.0, (f * 1.31).cos() * 10.0],
                in_candidate: [(f * 0.53).cos() * 10.0, (f * 2.11).sin() * 10.0],
                distance: 60,
                turn: (f * 0.97).sin() * 3.0,
            });
        }
        let sets = consistent_sets(&pairs, 3);
        let set = &sets[0];
        let correct = set.iter().filter(|p| p.distance == 30).count();
        assert_eq!(correct, 12);
        assert!(
            set.len() - correct <= 1,
            "{} random matches kept",
            set.len() - correct
        );
    }

    #[test]
    fn no_pairs_no_set() {
        assert!(consistent_sets(&[], 3).is_empty());
    }
}
