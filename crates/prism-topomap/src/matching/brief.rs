//! BRIEF descriptors (Calonder et al. 2010) with ORB's learned pattern and its rotation
//! (Rublee et al. 2011), computed as kornia-imgproc 0.2 computes them, bit for bit
//! (checked in `features::tests` and `orb::tests`), without its per-sample rounding calls.
//!
//! Bit `i` of a keypoint's descriptor is set when the smoothed image is darker at the first
//! point of pair `i` than at the second. The pair offsets `p` are turned by the keypoint's
//! orientation `θ`: row offset `sin θ · p₀ + cos θ · p₁`, column offset
//! `cos θ · p₀ − sin θ · p₁`, each rounded to the nearest integer, ties to even.

/// The 256 point pairs `[a₀, a₁, b₀, b₁]` of ORB's 31 × 31 patch (OpenCV's
/// `bit_pattern_31_`, the table kornia-imgproc uses), pixels.
#[rustfmt::skip]
const PATTERN: [[i8; 4]; 256] = [
    [8, -3, 9, 5],
    [4, 2, 7, -12],
    [-11, 9, -8, 2],
    [7, -12, 12, -13],
    [2, -13, 2, 12],
    [1, -7, 1, 6],
    [-2, -10, -2, -4],
    [-13, -13, -11, -8],
    [-13, -3, -12, -9],
    [10, 4, 11, 9],
    [-13, -8, -8, -9],
    [-11, 7, -9, 12],
    [7, 7, 12, 6],
    [-4, -5, -3, 0],
    [-13, 2, -12, -3],
    [-9, 0, -7, 5],
    [12, -6, 12, -1],
    [-3, 6, -2, 12],
    [-6, -13, -4, -8],
    [11, -13, 12, -8],
    [4, 7, 5, 1],
    [5, -3, 10, -3],
    [3, -7, 6, 12],
    [-8, -7, -6, -2],
    [-2, 11, -1, -10],
    [-13, 12, -8, 10],
    [-7, 3, -5, -3],
    [-4, 2, -3, 7],
    [-10, -12, -6, 11],
    [5, -12, 6, -7],
    [5, -6, 7, -1],
    [1, 0, 4, -5],
    [9, 11, 11, -13],
    [4, 7, 4, 12],
    [2, -1, 4, 4],
    [-4, -12, -2, 7],
    [-8, -5, -7, -10],
    [4, 11, 9, 12],
    [0, -8, 1, -13],
    [-13, -2, -8, 2],
    [-3, -2, -2, 3],
    [-6, 9, -4, -9],
    [8, 12, 10, 7],
    [0, 9, 1, 3],
    [7, -5, 11, -10],
    [-13, -6, -11, 0],
    [10, 7, 12, 1],
    [-6, -3, -6, 12],
    [10, -9, 12, -4],
    [-13, 8, -8, -12],
    [-13, 0, -8, -4],
    [3, 3, 7, 8],
    [5, 7, 10, -7],
    [-1, 7, 1, -12],
    [3, -10, 5, 6],
    [2, -4, 3, -10],
    [-13, 0, -13, 5],
    [-13, -7, -12, 12],
    [-13, 3, -11, 8],
    [-7, 12, -4, 7],
    [6, -10, 12, 8],
    [-9, -1, -7, -6],
    [-2, -5, 0, 12],
    [-12, 5, -7, 5],
    [3, -10, 8, -13],
    [-7, -7, -4, 5],
    [-3, -2, -1, -7],
    [2, 9, 5, -11],
    [-11, -13, -5, -13],
    [-1, 6, 0, -1],
    [5, -3, 5, 2],
    [-4, -13, -4, 12],
    [-9, -6, -9, 6],
    [-12, -10, -8, -4],
    [10, 2, 12, -3],
    [7, 12, 12, 12],
    [-7, -13, -6, 5],
    [-4, 9, -3, 4],
    [7, -1, 12, 2],
    [-7, 6, -5, 1],
    [-13, 11, -12, 5],
    [-3, 7, -2, -6],
    [7, -8, 12, -7],
    [-13, -7, -11, -12],
    [1, -3, 12, 12],
    [2, -6, 3, 0],
    [-4, 3, -2, -13],
    [-1, -13, 1, 9],
    [7, 1, 8, -6],
    [1, -1, 3, 12],
    [9, 1, 12, 6],
    [-1, -9, -1, 3],
    [-13, -13, -10, 5],
    [7, 7, 10, 12],
    [12, -5, 12, 9],
    [6, 3, 7, 11],
    [5, -13, 6, 10],
    [2, -12, 2, 3],
    [3, 8, 4, -6],
    [2, 6, 12, -13],
    [9, -12, 10, 3],
    [-8, 4, -7, 9],
    [-11, 12, -4, -6],
    [1, 12, 2, -8],
    [6, -9, 7, -4],
    [2, 3, 3, -2],
    [6, 3, 11, 0],
    [3, -3, 8, -8],
    [7, 8, 9, 3],
    [-11, -5, -6, -4],
    [-10, 11, -5, 10],
    [-5, -8, -3, 12],
    [-10, 5, -9, 0],
    [8, -1, 12, -6],
    [4, -6, 6, -11],
    [-10, 12, -8, 7],
    [4, -2, 6, 7],
    [-2, 0, -2, 12],
    [-5, -8, -5, 2],
    [7, -6, 10, 12],
    [-9, -13, -8, -8],
    [-5, -13, -5, -2],
    [8, -8, 9, -13],
    [-9, -11, -9, 0],
    [1, -8, 1, -2],
    [7, -4, 9, 1],
    [-2, 1, -1, -4],
    [11, -6, 12, -11],
    [-12, -9, -6, 4],
    [3, 7, 7, 12],
    [5, 5, 10, 8],
    [0, -4, 2, 8],
    [-9, 12, -5, -13],
    [0, 7, 2, 12],
    [-1, 2, 1, 7],
    [5, 11, 7, -9],
    [3, 5, 6, -8],
    [-13, -4, -8, 9],
    [-5, 9, -3, -3],
    [-4, -7, -3, -12],
    [6, 5, 8, 0],
    [-7, 6, -6, 12],
    [-13, 6, -5, -2],
    [1, -10, 3, 10],
    [4, 1, 8, -4],
    [-2, -2, 2, -13],
    [2, -12, 12, 12],
    [-2, -13, 0, -6],
    [4, 1, 9, 3],
    [-6, -10, -3, -5],
    [-3, -13, -1, 1],
    [7, 5, 12, -11],
    [4, -2, 5, -7],
    [-13, 9, -9, -5],
    [7, 1, 8, 6],
    [7, -8, 7, 6],
    [-7, -4, -7, 1],
    [-8, 11, -7, -8],
    [-13, 6, -12, -8],
    [2, 4, 3, 9],
    [10, -5, 12, 3],
    [-6, -5, -6, 7],
    [8, -3, 9, -8],
    [2, -12, 2, 8],
    [-11, -2, -10, 3],
    [-12, -13, -7, -9],
    [-11, 0, -10, -5],
    [5, -3, 11, 8],
    [-2, -13, -1, 12],
    [-1, -8, 0, 9],
    [-13, -11, -12, -5],
    [-10, -2, -10, 11],
    [-3, 9, -2, -13],
    [2, -3, 3, 2],
    [-9, -13, -4, 0],
    [-4, 6, -3, -10],
    [-4, 12, -2, -7],
    [-6, -11, -4, 9],
    [6, -3, 6, 11],
    [-13, 11, -5, 5],
    [11, 11, 12, 6],
    [7, -5, 12, -2],
    [-1, 12, 0, 7],
    [-4, -8, -3, -2],
    [-7, 1, -6, 7],
    [-13, -12, -8, -13],
    [-7, -2, -6, -8],
    [-8, 5, -6, -9],
    [-5, -1, -4, 5],
    [-13, 7, -8, 10],
    [1, 5, 5, -13],
    [1, 0, 10, -13],
    [9, 12, 10, -1],
    [5, -8, 10, -9],
    [-1, 11, 1, -13],
    [-9, -3, -6, 2],
    [-1, -10, 1, 12],
    [-13, 1, -8, -10],
    [8, -11, 10, -6],
    [2, -13, 3, -6],
    [7, -13, 12, -9],
    [-10, -10, -5, -7],
    [-10, -8, -8, -13],
    [4, -6, 8, 5],
    [3, 12, 8, -13],
    [-4, 2, -3, -3],
    [5, -13, 10, -12],
    [4, -13, 5, -1],
    [-9, 9, -4, 3],
    [0, 3, 3, -9],
    [-12, 1, -6, 1],
    [3, 2, 4, -8],
    [-10, -10, -10, 9],
    [8, -13, 12, 12],
    [-8, -12, -6, -5],
    [2, 2, 3, 7],
    [10, 6, 11, -8],
    [6, 8, 8, -12],
    [-7, 10, -6, 5],
    [-3, -9, -3, 9],
    [-1, -13, -1, 5],
    [-3, -7, -3, 4],
    [-8, -2, -8, 3],
    [4, 2, 12, 12],
    [2, -5, 3, 11],
    [6, -9, 11, -13],
    [3, -1, 7, 12],
    [11, -1, 12, 4],
    [-3, 0, -3, 6],
    [4, -11, 4, 12],
    [2, -4, 2, 1],
    [-10, -6, -8, 1],
    [-13, 7, -11, 1],
    [-13, 12, -11, -13],
    [6, 0, 11, -13],
    [0, -1, 1, 4],
    [-13, 3, -9, -2],
    [-9, 8, -6, -3],
    [-13, -6, -8, -2],
    [5, -9, 8, 10],
    [2, 7, 3, -9],
    [-1, -6, -1, -1],
    [9, 5, 11, -2],
    [11, -3, 12, -8],
    [3, 0, 3, 5],
    [-1, 4, 0, 10],
    [3, -6, 4, 5],
    [-13, 0, -10, 5],
    [5, 8, 12, 11],
    [8, 9, 9, -6],
    [7, -4, 8, -12],
    [-10, 4, -10, 9],
    [7, 3, 12, 4],
    [9, -7, 10, -2],
    [7, 0, 12, -2],
    [-1, -6, 0, -11],
];

/// `1.5 · 2²³`: adding it to `|x| < 2²²` leaves no fraction bits, so the sum is rounded as
/// the FPU rounds (to nearest, ties to even), and its low mantissa bits hold the integer.
const SHIFT: f32 = 12_582_912.0;

/// `x` rounded to the nearest integer, ties to even, for `|x| < 2²²` ([`SHIFT`]): exact where
/// it applies, and a few instructions that vectorise instead of a call.
fn round_ties_even(x: f32) -> i32 {
    (x + SHIFT).to_bits() as i32 - SHIFT.to_bits() as i32
}

/// One coordinate of the pattern's points: `PATTERN[i][k]` as `f32`.
const fn axis(k: usize) -> [f32; 256] {
    let mut axis = [0.0; 256];
    let mut i = 0;
    while i < 256 {
        axis[i] = PATTERN[i][k] as f32;
        i += 1;
    }
    axis
}
const AXES: [[f32; 256]; 4] = [axis(0), axis(1), axis(2), axis(3)];

/// Keypoints nearer the image's border than this have no descriptor: kornia's rule, which
/// also keeps every point of the turned pattern inside the image (`|p| ≤ 13` on both axes,
/// so at most `13·√2` from the keypoint once turned).
pub const BORDER: usize = 20;

/// The pattern's points turned by `angle` (radians, kornia's convention) as flat index
/// offsets in an image `width` pixels wide: row `sin θ · p₀ + cos θ · p₁`, column
/// `cos θ · p₀ − sin θ · p₁`, each rounded; the pairs' first points into `first`, their
/// second points into `second` (the caller's arrays, rather than 2 KiB returned and moved
/// per keypoint).
fn turned_offsets(angle: f32, width: usize, first: &mut [i32; 256], second: &mut [i32; 256]) {
    let (sin, cos) = (angle.sin(), angle.cos());
    let width = width as i32;
    let turn = |offsets: &mut [i32; 256], p0: &[f32; 256], p1: &[f32; 256]| {
        for (offset, (x0, x1)) in offsets.iter_mut().zip(p0.iter().zip(p1)) {
            let row = round_ties_even(sin * x0 + cos * x1);
            let col = round_ties_even(cos * x0 - sin * x1);
            *offset = row * width + col;
        }
    };
    let [a0, a1, b0, b1] = &AXES;
    turn(first, a0, a1);
    turn(second, b0, b1);
}

/// The descriptor of the keypoint at pixel `(row, col)` of `smoothed` (row-major, `width`
/// pixels a row) with the pattern turned by `angle` (0 for upright corners), or `None` when
/// the keypoint lies within [`BORDER`] of the border.
pub fn describe<T: PartialOrd + Copy>(
    smoothed: &[T],
    width: usize,
    pixel: (usize, usize),
    angle: f32,
) -> Option<[u8; 32]> {
    let centre = centre_index(smoothed.len(), width, pixel)?;
    Some(describe_at(smoothed, width, centre, angle))
}

/// The flat index of pixel `(row, col)` of a row-major image of `len` pixels, `width` a row,
/// or `None` when it lies within [`BORDER`] of the border.
fn centre_index(len: usize, width: usize, (row, col): (usize, usize)) -> Option<usize> {
    let height = len / width.max(1);
    let inside = row >= BORDER && col >= BORDER && row + BORDER <= height && col + BORDER <= width;
    inside.then_some(row * width + col)
}

/// [`describe`] of the keypoint at flat index `centre`, [`BORDER`] or more from the border.
fn describe_at<T: PartialOrd + Copy>(
    smoothed: &[T],
    width: usize,
    centre: usize,
    angle: f32,
) -> [u8; 32] {
    let (mut first, mut second) = ([0i32; 256], [0i32; 256]);
    turned_offsets(angle, width, &mut first, &mut second);
    let mut descriptor = [0u8; 32];
    for (byte, (first, second)) in descriptor
        .iter_mut()
        .zip(first.chunks_exact(8).zip(second.chunks_exact(8)))
    {
        for (bit, (a, b)) in first.iter().zip(second).enumerate() {
            let at = |offset: i32| smoothed[centre.wrapping_add_signed(offset as isize)];
            let darker = at(*a) < at(*b);
            *byte |= u8::from(darker) << bit;
        }
    }
    descriptor
}

/// Farthest a turned pattern point lies from its keypoint along either axis, pixels:
/// `|p| ≤ 13` on both axes (checked below), so `13·√2 < 18.5` once turned, and rounded to at
/// most 18. The gathers of [`describe_gathered`] rely on it to stay inside the image.
#[cfg_attr(not(target_arch = "x86_64"), allow(dead_code))]
const TURNED_REACH: usize = 18;

/// The largest `|p|` of the pattern's coordinates.
const fn pattern_reach() -> i8 {
    let mut reach = 0;
    let mut i = 0;
    while i < PATTERN.len() {
        let mut k = 0;
        while k < 4 {
            let p = PATTERN[i][k].abs();
            if p > reach {
                reach = p;
            }
            k += 1;
        }
        i += 1;
    }
    reach
}
const _: () = assert!(pattern_reach() <= 13);

/// [`describe`] for an 8-bit image: the same descriptor, with the pairs' pixels read eight at
/// a time by AVX2 gathers where the CPU has them (checked at run time).
pub fn describe_u8(
    smoothed: &[u8],
    width: usize,
    pixel: (usize, usize),
    angle: f32,
) -> Option<[u8; 32]> {
    let centre = centre_index(smoothed.len(), width, pixel)?;
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // A gather reads four bytes from each pixel on: the farthest read stays inside the
        // image since a keypoint lies `BORDER` > `TURNED_REACH` + 1 from its border.
        let reach = TURNED_REACH * width + TURNED_REACH;
        if centre >= reach && centre + reach + 4 <= smoothed.len() {
            // SAFETY: the CPU has AVX2, checked above, and every gathered byte lies within
            // `reach + 3` of `centre`, inside `smoothed` as checked just above.
            return Some(unsafe { describe_gathered(smoothed, width, centre, angle) });
        }
    }
    Some(describe_at(smoothed, width, centre, angle))
}

/// [`describe`]'s bits eight pairs at a time: the offsets of [`turned_offsets`] in AVX2
/// lanes (the same operations in the same order, so the same integers), the pixels gathered
/// as 32-bit words and masked to their first byte, and bit `i` of a byte set where the
/// first point is darker (`movemask` of the lanes' comparison).
///
/// # Safety
/// The CPU must have AVX2, and `smoothed` must hold every byte within
/// `TURNED_REACH · (width + 1) + 3` of `centre`.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn describe_gathered(smoothed: &[u8], width: usize, centre: usize, angle: f32) -> [u8; 32] {
    use std::arch::x86_64::*;
    let (sin, cos) = (angle.sin(), angle.cos());
    let (sin, cos) = (_mm256_set1_ps(sin), _mm256_set1_ps(cos));
    let shift = _mm256_set1_ps(SHIFT);
    let shift_bits = _mm256_set1_epi32(SHIFT.to_bits() as i32);
    let width = _mm256_set1_epi32(width as i32);
    let first_byte = _mm256_set1_epi32(0xFF);
    let [a0, a1, b0, b1] = &AXES;
    // SAFETY (of the pointer arithmetic and the gathers): see the function's contract.
    let base = unsafe { smoothed.as_ptr().add(centre) }.cast::<i32>();
    let pixels = |p0: &[f32; 256], p1: &[f32; 256], k: usize| {
        let (x0, x1) = unsafe {
            (
                _mm256_loadu_ps(p0.as_ptr().add(8 * k)),
                _mm256_loadu_ps(p1.as_ptr().add(8 * k)),
            )
        };
        let round =
            |x: __m256| _mm256_sub_epi32(_mm256_castps_si256(_mm256_add_ps(x, shift)), shift_bits);
        let row = round(_mm256_add_ps(
            _mm256_mul_ps(sin, x0),
            _mm256_mul_ps(cos, x1),
        ));
        let col = round(_mm256_sub_ps(
            _mm256_mul_ps(cos, x0),
            _mm256_mul_ps(sin, x1),
        ));
        let offsets = _mm256_add_epi32(_mm256_mullo_epi32(row, width), col);
        let words = unsafe { _mm256_i32gather_epi32::<1>(base, offsets) };
        _mm256_and_si256(words, first_byte)
    };
    let mut descriptor = [0u8; 32];
    for (k, byte) in descriptor.iter_mut().enumerate() {
        let (first, second) = (pixels(a0, a1, k), pixels(b0, b1, k));
        let darker = _mm256_cmpgt_epi32(second, first);
        *byte = _mm256_movemask_ps(_mm256_castsi256_ps(darker)) as u8;
    }
    descriptor
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::matching::test_pixels::random_words;
    use proptest::prelude::*;

    proptest! {
        /// The shifted addition rounds as `f32::round_ties_even` does.
        #[test]
        fn rounding_matches_the_standard_library(x in -64.0f32..64.0) {
            prop_assert_eq!(round_ties_even(x), x.round_ties_even() as i32);
            let half = (x * 2.0).round() / 2.0;
            prop_assert_eq!(round_ties_even(half), half.round_ties_even() as i32);
        }

        /// Random images, keypoints (up to the border) and angles: the 8-bit path's
        /// descriptors are the generic ones, whichever instructions the CPU has.
        #[test]
        fn the_8_bit_descriptors_are_the_generic_ones(
            width in 40usize..90,
            height in 40usize..90,
            seed in any::<u64>(),
            keypoints in proptest::collection::vec((0usize..90, 0usize..90, -3.2f32..3.2), 1..20),
        ) {
            let pixels: Vec<u8> = random_words(seed, width * height).map(|w| (w >> 32) as u8).collect();
            for (row, col, angle) in keypoints {
                let (row, col) = (row % height, col % width);
                prop_assert_eq!(
                    describe_u8(&pixels, width, (row, col), angle),
                    describe(&pixels, width, (row, col), angle)
                );
            }
        }
    }
}
