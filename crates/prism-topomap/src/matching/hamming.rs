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
/// Counts eight candidates at a time with AVX-512 VPOPCNTDQ or AVX2 where the CPU has them,
/// otherwise one at a time with `popcnt` or portable code (checked at run time, so the
/// binary stays portable); every way gives the same keys.
pub fn fill_row(descriptor: &BinaryDescriptor, others: &[BinaryDescriptor], row: &mut Vec<u32>) {
    row.clear();
    let others = &others[..others.len().min(MAX_CANDIDATES)];
    #[cfg(target_arch = "x86_64")]
    if has_vpopcnt() {
        // SAFETY: the CPU supports these AVX-512 extensions, as checked just above.
        unsafe { fill_row_vpopcnt(descriptor, others, row) };
        return;
    }
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU supports AVX2, as checked just above.
        unsafe { fill_row_avx2(descriptor, others, row) };
        return;
    }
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

/// Whether the CPU counts the bits of 64-bit lanes in AVX2-wide registers
/// (`vpopcntq`, AVX-512 VPOPCNTDQ with VL).
#[cfg(target_arch = "x86_64")]
fn has_vpopcnt() -> bool {
    std::arch::is_x86_feature_detected!("avx512vpopcntdq")
        && std::arch::is_x86_feature_detected!("avx512vl")
        && std::arch::is_x86_feature_detected!("avx2")
}

/// The row kernels for one way of counting a candidate's bits (`$lane_sums`, with the
/// target features `$features`): the keys of eight candidates (`$keys`), [`fill_row`] eight
/// keys at a time (`$fill`), and [`two_nearest_of`] with each of eight lanes keeping the two
/// least keys it has seen (`$two_nearest`). The kernels differ only in the instructions
/// `$lane_sums` uses, and a `#[target_feature]` function cannot be generic over them, so one
/// macro defines both sets.
macro_rules! row_kernels {
    ($features:literal, $fill:ident, $two_nearest:ident, $keys:ident, $lane_sums:ident) => {
        /// The keys of eight candidates whose indices are `index`'s lanes.
        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = $features)]
        fn $keys(
            query: std::arch::x86_64::__m256i,
            block: &[BinaryDescriptor],
            index: std::arch::x86_64::__m256i,
        ) -> std::arch::x86_64::__m256i {
            use std::arch::x86_64::*;
            let mut sums = [_mm256_setzero_si256(); LANES];
            for (sum, other) in sums.iter_mut().zip(block) {
                *sum = $lane_sums(query, other);
            }
            _mm256_or_si256(
                _mm256_slli_epi32(fold_eight(&sums), INDEX_BITS as i32),
                index,
            )
        }

        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = $features)]
        fn $fill(descriptor: &BinaryDescriptor, others: &[BinaryDescriptor], row: &mut Vec<u32>) {
            use std::arch::x86_64::*;
            let blocks = others.chunks_exact(LANES);
            let rest = blocks.remainder();
            row.reserve(others.len());
            let query = load(descriptor);
            let mut index = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
            for block in blocks {
                let keys = $keys(query, block, index);
                let start = row.len();
                // SAFETY: `reserve` above left room for every candidate's key; the eight
                // written here are initialised before the length covers them.
                unsafe {
                    _mm256_storeu_si256(row.as_mut_ptr().add(start).cast(), keys);
                    row.set_len(start + LANES);
                }
                index = _mm256_add_epi32(index, _mm256_set1_epi32(LANES as i32));
            }
            row.extend(scalar_keys(descriptor, rest, others.len() - rest.len()));
        }

        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = $features)]
        fn $two_nearest(
            descriptor: &BinaryDescriptor,
            others: &[BinaryDescriptor],
        ) -> Option<(u32, Option<u32>)> {
            use std::arch::x86_64::*;
            let blocks = others.chunks_exact(LANES);
            let rest = blocks.remainder();
            let query = load(descriptor);
            let mut index = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
            let (mut least, mut second) = (_mm256_set1_epi32(-1), _mm256_set1_epi32(-1));
            for block in blocks {
                let keys = $keys(query, block, index);
                second = _mm256_min_epu32(second, _mm256_max_epu32(least, keys));
                least = _mm256_min_epu32(least, keys);
                index = _mm256_add_epi32(index, _mm256_set1_epi32(LANES as i32));
            }
            let mut kept = [u32::MAX; 3 * LANES - 1];
            // SAFETY: `kept` holds more than 16 keys; the stores are unaligned.
            unsafe {
                _mm256_storeu_si256(kept.as_mut_ptr().cast(), least);
                _mm256_storeu_si256(kept.as_mut_ptr().add(LANES).cast(), second);
            }
            let first = others.len() - rest.len();
            for (slot, key) in kept[2 * LANES..]
                .iter_mut()
                .zip(scalar_keys(descriptor, rest, first))
            {
                *slot = key;
            }
            two_nearest(&kept).filter(|(best, _)| *best != u32::MAX)
        }
    };
}

/// Candidates a kernel takes at a time: eight 32-bit keys fill an AVX2 register.
#[cfg(target_arch = "x86_64")]
const LANES: usize = 8;

// A candidate's bits counted a nibble at a time by table lookup (`vpshufb`).
row_kernels!(
    "avx2",
    fill_row_avx2,
    two_nearest_avx2,
    block_keys,
    lane_sums
);
// A candidate's bits counted by `vpopcntq`, one instruction for its four words.
row_kernels!(
    "avx2,avx512f,avx512vl,avx512vpopcntdq",
    fill_row_vpopcnt,
    two_nearest_vpopcnt,
    block_keys_vpopcnt,
    lane_sums_vpopcnt
);

/// [`lane_sums`] by `vpopcntq`: the bits of each of the four 64-bit lanes.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,avx512f,avx512vl,avx512vpopcntdq")]
fn lane_sums_vpopcnt(
    query: std::arch::x86_64::__m256i,
    other: &BinaryDescriptor,
) -> std::arch::x86_64::__m256i {
    use std::arch::x86_64::*;
    _mm256_popcnt_epi64(_mm256_xor_si256(query, load(other)))
}

/// The nearest candidate's key and the second nearest's distance, as [`two_nearest`] of the
/// row that [`fill_row`] fills (`row` is its buffer), computed without the row where the CPU
/// has AVX2: each of eight lanes keeps the two least keys it has seen, and the two least of
/// the whole row are the two least of those and of the last few keys.
pub fn two_nearest_of(
    descriptor: &BinaryDescriptor,
    others: &[BinaryDescriptor],
    row: &mut Vec<u32>,
) -> Option<(u32, Option<u32>)> {
    #[cfg(target_arch = "x86_64")]
    if others.len() <= MAX_CANDIDATES {
        if has_vpopcnt() {
            // SAFETY: the CPU supports these AVX-512 extensions, as checked just above.
            return unsafe { two_nearest_vpopcnt(descriptor, others) };
        }
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU supports AVX2, as checked just above.
            return unsafe { two_nearest_avx2(descriptor, others) };
        }
    }
    fill_row(descriptor, others, row);
    two_nearest(row)
}

/// The keys of `others`, numbered from `first`, by scalar bit counts.
#[inline(always)]
fn scalar_keys(
    descriptor: &BinaryDescriptor,
    others: &[BinaryDescriptor],
    first: usize,
) -> impl Iterator<Item = u32> {
    let [q0, q1, q2, q3] = descriptor_words(descriptor);
    others.iter().enumerate().map(move |(j, other)| {
        let [o0, o1, o2, o3] = descriptor_words(other);
        let distance = (q0 ^ o0).count_ones()
            + (q1 ^ o1).count_ones()
            + (q2 ^ o2).count_ones()
            + (q3 ^ o3).count_ones();
        (distance << INDEX_BITS) | (first + j) as u32
    })
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn load(descriptor: &BinaryDescriptor) -> std::arch::x86_64::__m256i {
    // SAFETY: a descriptor is 32 bytes; the load is unaligned.
    unsafe { std::arch::x86_64::_mm256_loadu_si256(descriptor.as_ptr().cast()) }
}

/// The bits in which `other` differs from `query`, as four 64-bit lane sums of 8 bytes each.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn lane_sums(
    query: std::arch::x86_64::__m256i,
    other: &BinaryDescriptor,
) -> std::arch::x86_64::__m256i {
    use std::arch::x86_64::*;
    let nibble_counts = _mm256_setr_epi8(
        0, 1, 1, 2, 1, 2, 2, 3, 1, 2, 2, 3, 2, 3, 3, 4, 0, 1, 1, 2, 1, 2, 2, 3, 1, 2, 2, 3, 2, 3,
        3, 4,
    );
    let low_nibble = _mm256_set1_epi8(0x0f);
    let differing = _mm256_xor_si256(query, load(other));
    let low = _mm256_and_si256(differing, low_nibble);
    let high = _mm256_and_si256(_mm256_srli_epi16(differing, 4), low_nibble);
    let counts = _mm256_add_epi8(
        _mm256_shuffle_epi8(nibble_counts, low),
        _mm256_shuffle_epi8(nibble_counts, high),
    );
    _mm256_sad_epu8(counts, _mm256_setzero_si256())
}

/// Eight candidates' four lane sums (each below 2¹⁶) folded into their eight totals, in order.
/// Two candidates share a 64-bit lane (the second shifted into its upper half); adding each
/// 128-bit half's two lanes, then the two halves, sums a candidate's four lanes.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn fold_eight(sums: &[std::arch::x86_64::__m256i; LANES]) -> std::arch::x86_64::__m256i {
    use std::arch::x86_64::*;
    let first = fold_four(&sums[..4]);
    let second = fold_four(&sums[4..]);
    _mm256_add_epi32(
        _mm256_permute2x128_si256(first, second, 0x20),
        _mm256_permute2x128_si256(first, second, 0x31),
    )
}

/// Four candidates' lane sums, per 128-bit half: the four candidates' sums of that half's
/// two lanes.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn fold_four(sums: &[std::arch::x86_64::__m256i]) -> std::arch::x86_64::__m256i {
    use std::arch::x86_64::*;
    let ab = _mm256_or_si256(sums[0], _mm256_slli_epi64(sums[1], 32));
    let cd = _mm256_or_si256(sums[2], _mm256_slli_epi64(sums[3], 32));
    _mm256_add_epi32(_mm256_unpacklo_epi64(ab, cd), _mm256_unpackhi_epi64(ab, cd))
}

#[inline(always)]
fn fill_row_portable(
    descriptor: &BinaryDescriptor,
    others: &[BinaryDescriptor],
    row: &mut Vec<u32>,
) {
    row.extend(scalar_keys(descriptor, others, 0));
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
            others in proptest::collection::vec(proptest::array::uniform32(any::<u8>()), 0..40),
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
            prop_assert_eq!(&row, &plain);
            let mut buffer = Vec::new();
            prop_assert_eq!(two_nearest_of(&query, &others, &mut buffer), two_nearest(&plain));
            // Each kernel this CPU can run, not only the one dispatched to.
            #[cfg(target_arch = "x86_64")]
            {
                let mut row = Vec::new();
                if std::arch::is_x86_feature_detected!("avx2") {
                    // SAFETY: the CPU supports AVX2, as checked just above.
                    unsafe { fill_row_avx2(&query, &others, &mut row) };
                    prop_assert_eq!(&row, &plain);
                    // SAFETY: as above.
                    let nearest = unsafe { two_nearest_avx2(&query, &others) };
                    prop_assert_eq!(nearest, two_nearest(&plain));
                }
                if has_vpopcnt() {
                    row.clear();
                    // SAFETY: the CPU supports these AVX-512 extensions, as checked just above.
                    unsafe { fill_row_vpopcnt(&query, &others, &mut row) };
                    prop_assert_eq!(&row, &plain);
                    // SAFETY: as above.
                    let nearest = unsafe { two_nearest_vpopcnt(&query, &others) };
                    prop_assert_eq!(nearest, two_nearest(&plain));
                }
            }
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
