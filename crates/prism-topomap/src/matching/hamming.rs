//! Hamming distances from one descriptor to many, as a row of sortable keys.
//!
//! Each entry of a row packs the distance `d` (at most 256 bits) above the candidate's index
//! `j`: `key = d · 2²³ + j`. The smallest key is then the nearest candidate, the first of
//! equally near ones, and the nearest two follow from two minima over the row (the second
//! with the first's key masked out), loops without branches that the compiler vectorises,
//! instead of a running best-and-second comparison per entry.

use super::features::BinaryDescriptor;

/// Bits of a key that hold the candidate's index.
const INDEX_BITS: u32 = 23;

/// Most candidates a row holds: `2²³`, far more features than a grid has.
pub const MAX_CANDIDATES: usize = 1 << INDEX_BITS;

/// The distance a key holds, bits.
pub fn distance(key: u32) -> u32 {
    key >> INDEX_BITS
}

/// The candidate index a key holds.
pub fn index(key: u32) -> usize {
    (key & (MAX_CANDIDATES as u32 - 1)) as usize
}

/// The keys of `descriptor` against the first [`MAX_CANDIDATES`] of `others`, into `row`.
/// Uses the CPU's `popcnt` instruction where it has one (checked at run time, so the binary
/// stays portable).
pub fn fill_row(descriptor: &BinaryDescriptor, others: &[BinaryDescriptor], row: &mut Vec<u32>) {
    row.clear();
    let others = &others[..others.len().min(MAX_CANDIDATES)];
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("popcnt") {
        // SAFETY: the CPU supports `popcnt`, as checked just above.
        unsafe { fill_row_popcnt(descriptor, others, row) };
        return;
    }
    fill_row_portable(descriptor, others, row);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "popcnt")]
fn fill_row_popcnt(descriptor: &BinaryDescriptor, others: &[BinaryDescriptor], row: &mut Vec<u32>) {
    fill_row_portable(descriptor, others, row);
}

#[inline(always)]
fn fill_row_portable(
    descriptor: &BinaryDescriptor,
    others: &[BinaryDescriptor],
    row: &mut Vec<u32>,
) {
    // The query's words as four values (kept in registers across the loop, rather than
    // read again for every candidate through a pointer that might alias the row).
    let [q0, q1, q2, q3] = descriptor_words(descriptor);
    row.extend(others.iter().enumerate().map(move |(j, other)| {
        let [o0, o1, o2, o3] = descriptor_words(other);
        let distance = (q0 ^ o0).count_ones()
            + (q1 ^ o1).count_ones()
            + (q2 ^ o2).count_ones()
            + (q3 ^ o3).count_ones();
        (distance << INDEX_BITS) | j as u32
    }));
}

#[inline(always)]
fn descriptor_words(descriptor: &BinaryDescriptor) -> [u64; 4] {
    std::array::from_fn(|k| u64::from_ne_bytes(std::array::from_fn(|i| descriptor[8 * k + i])))
}

/// The nearest candidate's key and the second nearest's distance (`None` with a single
/// candidate); `None` for an empty row.
pub fn two_nearest(row: &[u32]) -> Option<(u32, Option<u32>)> {
    let best = row.iter().copied().min()?;
    let second = row
        .iter()
        .map(|&key| if key == best { u32::MAX } else { key })
        .min()
        .filter(|&key| key != u32::MAX)
        .map(distance);
    Some((best, second))
}

/// The nearest candidate's key among those whose `excluded` entry is 0 (`u32::MAX` excludes
/// one), `None` when every candidate is excluded.
pub fn nearest_among(row: &[u32], excluded: &[u32]) -> Option<u32> {
    row.iter()
        .zip(excluded)
        .map(|(key, mask)| key | mask)
        .min()
        .filter(|&key| key != u32::MAX)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        /// Whichever instructions the CPU has, the keys are the plain bit counts.
        #[test]
        fn keys_are_the_plain_bit_counts(
            query in proptest::array::uniform32(any::<u8>()),
            others in proptest::collection::vec(proptest::array::uniform32(any::<u8>()), 0..9),
        ) {
            let mut row = Vec::new();
            fill_row(&query, &others, &mut row);
            let plain: Vec<u32> = others
                .iter()
                .enumerate()
                .map(|(j, other)| {
                    let bits: u32 = query.iter().zip(other).map(|(a, b)| (a ^ b).count_ones()).sum();
                    (bits << INDEX_BITS) | j as u32
                })
                .collect();
            prop_assert_eq!(row, plain);
        }
    }

    fn descriptor(ones: usize) -> BinaryDescriptor {
        let mut d = [0u8; 32];
        for bit in 0..ones {
            d[bit / 8] |= 1 << (bit % 8);
        }
        d
    }

    #[test]
    fn keys_order_by_distance_then_index() {
        let others = [descriptor(5), descriptor(2), descriptor(256), descriptor(2)];
        let mut row = Vec::new();
        fill_row(&descriptor(0), &others, &mut row);
        let found: Vec<_> = row.iter().map(|&k| (distance(k), index(k))).collect();
        assert_eq!(found, [(5, 0), (2, 1), (256, 2), (2, 3)]);
        let (best, second) = two_nearest(&row).unwrap();
        assert_eq!((distance(best), index(best), second), (2, 1, Some(2)));
        assert_eq!(two_nearest(&row[..1]), Some((row[0], None)));
        assert_eq!(two_nearest(&[]), None);
        let excluded = [0, u32::MAX, 0, u32::MAX];
        assert_eq!(nearest_among(&row, &excluded), Some(row[0]));
        assert_eq!(nearest_among(&row, &[u32::MAX; 4]), None);
    }
}
