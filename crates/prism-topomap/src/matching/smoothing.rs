//! The 7 × 7 Gaussian smoothing (σ = 2) that BRIEF descriptors are read from, giving
//! kornia-imgproc 0.2's blurs pixel for pixel (checked below), in row passes that the
//! compiler vectorises, on the caller's thread.
//!
//! Separable: each pixel is first `Σₖ I(r, c + k − 3) · gₖ` along its row, then the same sum
//! down its column.
//!
//! - [`gaussian_7x7`] (`f32`, corner descriptors): `k` ascending and from zero, with `g`
//!   kornia's normalised kernel, as its `gaussian_blur`. kornia leaves out the terms that fall
//!   outside the image; here they read zeros instead, which adds `+0` to a sum of
//!   non-negative terms and leaves it unchanged, so the image must hold no negative values
//!   (intensities do not).
//! - [`gaussian_7x7_u8`] (ORB's levels): `g` quantised to integers summing to 256, each pass
//!   `(Σₖ I · gₖ + 128) >> 8`, the image's border pixels repeated outside it, as kornia's
//!   `gaussian_blur_u8` computes a 7 × 7 blur on a CPU with AVX2. kornia splits that blur's
//!   rows over rayon's pool, which costs a wake-up of the pool's threads at each call and
//!   competes with the mapper's threads; a wall image is small and mostly dark, so this one
//!   runs serially and only near its lit pixels (a dark neighbourhood blurs to 0).

use super::wall_image::LitWindow;
use kornia_image::Image;
use kornia_imgproc::filter::kernels::gaussian_kernel_1d;
use std::ops::Range;

/// Kernel size.
const SIZE: usize = 7;
/// Kernel radius.
const RADIUS: usize = SIZE / 2;
/// Kernel standard deviation, pixels.
const SIGMA: f32 = 2.0;

/// `image` (row-major, `width` pixels a row, values ≥ 0) smoothed.
pub fn gaussian_7x7(image: &[f32], width: usize) -> Vec<f32> {
    let kernel = gaussian_kernel_1d(SIZE, SIGMA);
    let height = image.len() / width.max(1);
    // A dark row (all zeros) smooths to zeros along itself, and adds `+0` to every sum down
    // a column: both passes leave it out, which changes no bit (the sums are non-negative).
    let lit: Vec<bool> = image
        .chunks_exact(width.max(1))
        .map(|row| row.iter().fold(false, |any, value| any | (*value != 0.0)))
        .collect();
    let mut along_rows = vec![0.0f32; image.len()];
    let mut padded = vec![0.0f32; width + 2 * RADIUS];
    for ((row, out), _) in image
        .chunks_exact(width)
        .zip(along_rows.chunks_exact_mut(width))
        .zip(&lit)
        .filter(|(_, lit)| **lit)
    {
        padded[RADIUS..RADIUS + width].copy_from_slice(row);
        for (k, weight) in kernel.iter().enumerate() {
            for (sum, value) in out.iter_mut().zip(&padded[k..k + width]) {
                *sum += value * weight;
            }
        }
    }
    let mut smoothed = vec![0.0f32; image.len()];
    for (r, out) in smoothed.chunks_exact_mut(width).enumerate() {
        for (k, weight) in kernel.iter().enumerate() {
            let Some(source) = (r + k)
                .checked_sub(RADIUS)
                .filter(|s| *s < height && lit[*s])
            else {
                continue;
            };
            let source = &along_rows[source * width..][..width];
            for (sum, value) in out.iter_mut().zip(source) {
                *sum += value * weight;
            }
        }
    }
    smoothed
}

/// The kernel in Q8: `⌊256 · gₖ + ½⌋`, the centre weight taking up the rounding so that the
/// weights sum to 256 (kornia's quantisation).
fn kernel_q8() -> [u16; SIZE] {
    let kernel = gaussian_kernel_1d(SIZE, SIGMA);
    let mut weights: [u16; SIZE] =
        std::array::from_fn(|k| u16::from((kernel[k] * 256.0 + 0.5) as u8));
    let sum: u16 = weights.iter().sum();
    weights[RADIUS] = (weights[RADIUS] + 256).saturating_sub(sum).min(255);
    weights
}

/// One Q8 pass over seven taps, rounded: `(Σₖ tₖ · gₖ + 128) >> 8`, at most 255 since the
/// weights sum to 256, for each index of the seven equally long tap slices (the `k`-th holds
/// tap `k` of every output) into `out`. The symmetric taps are paired as kornia pairs them
/// (integers: the sum is the same in any order).
///
/// The outputs go in fixed blocks of [`BLOCK`], which compile to whole vector registers
/// without a scalar loop over the remainder: the last block ends at the last output and
/// overlaps the one before it (an output depends only on its own taps, so the overlap writes
/// the same values again), and a row shorter than a block is computed in a zero-padded one.
#[inline(always)]
fn tap_sums(taps: [&[u8]; SIZE], weights: &[u16; SIZE], out: &mut [u8]) {
    let n = out.len();
    if n < BLOCK {
        let mut padded = [[0u8; BLOCK]; SIZE];
        for (block, tap) in padded.iter_mut().zip(taps) {
            block[..n].copy_from_slice(&tap[..n]);
        }
        let mut sums = [0u8; BLOCK];
        block_sums(padded.each_ref(), weights, &mut sums);
        out.copy_from_slice(&sums[..n]);
        return;
    }
    let block_at = |start: usize, out: &mut [u8]| {
        let taps = taps
            .map(|tap| -> &[u8; BLOCK] { tap[start..start + BLOCK].try_into().expect("a block") });
        let out = (&mut out[start..start + BLOCK])
            .try_into()
            .expect("a block");
        block_sums(taps, weights, out);
    };
    let mut start = 0;
    while start + BLOCK <= n {
        block_at(start, out);
        start += BLOCK;
    }
    if start < n {
        block_at(n - BLOCK, out);
    }
}

/// Outputs [`tap_sums`] computes at once.
const BLOCK: usize = 16;

/// [`tap_sums`] of one block.
#[inline(always)]
fn block_sums(taps: [&[u8; BLOCK]; SIZE], weights: &[u16; SIZE], out: &mut [u8; BLOCK]) {
    let [t0, t1, t2, t3, t4, t5, t6] = taps;
    for i in 0..BLOCK {
        let pair = |a: &[u8; BLOCK], b: &[u8; BLOCK]| u16::from(a[i]) + u16::from(b[i]);
        let sum = pair(t0, t6) * weights[0]
            + pair(t1, t5) * weights[1]
            + pair(t2, t4) * weights[2]
            + u16::from(t3[i]) * weights[3];
        out[i] = ((sum + 128) >> 8) as u8;
    }
}

/// `image` smoothed by the Q8 kernel, border pixels repeated (the module doc's rule); `lit`
/// is the image's [`LitWindow`] (`None` when it is dark).
pub fn gaussian_7x7_u8(image: &Image<u8, 1>, lit: Option<&LitWindow>) -> Image<u8, 1> {
    let (width, height) = (image.width(), image.height());
    let mut smoothed = vec![0u8; width * height];
    if let Some((rows, cols)) = lit.cloned() {
        let widen = |range: Range<usize>, limit: usize| {
            range.start.saturating_sub(RADIUS)..(range.end + RADIUS).min(limit)
        };
        let (rows, cols) = (widen(rows, height), widen(cols, width));
        let weights = kernel_q8();
        let along_rows = row_pass(
            image.as_slice(),
            width,
            &weights,
            rows.clone(),
            cols.clone(),
        );
        column_pass(
            &along_rows,
            width,
            height,
            &weights,
            rows,
            cols,
            &mut smoothed,
        );
    }
    Image::new(image.size(), smoothed).expect("the size is the image's")
}

/// The row pass of `rows`, over `cols` (the rest of the image stays 0): the pixels of a row,
/// its first and last repeated [`RADIUS`] times outside it.
fn row_pass(
    pixels: &[u8],
    width: usize,
    weights: &[u16; SIZE],
    rows: Range<usize>,
    cols: Range<usize>,
) -> Vec<u8> {
    let mut along_rows = vec![0u8; pixels.len()];
    let mut padded = vec![0u8; width + 2 * RADIUS];
    for row in rows {
        let line = &pixels[row * width..][..width];
        padded[..RADIUS].fill(line[0]);
        padded[RADIUS..RADIUS + width].copy_from_slice(line);
        padded[RADIUS + width..].fill(line[width - 1]);
        // Output column `c` reads padded pixels `c ..= c + 6`.
        let taps = std::array::from_fn(|k| &padded[cols.start + k..cols.end + k]);
        tap_sums(taps, weights, &mut along_rows[row * width..][cols.clone()]);
    }
    along_rows
}

/// The column pass of `rows` over `cols` into `smoothed`, rows above and below the image
/// repeating its first and last. Rows of `along_rows` outside the row pass's are 0, as the
/// row pass of a dark row is.
fn column_pass(
    along_rows: &[u8],
    width: usize,
    height: usize,
    weights: &[u16; SIZE],
    rows: Range<usize>,
    cols: Range<usize>,
    smoothed: &mut [u8],
) {
    for row in rows {
        let taps = std::array::from_fn(|k| {
            let source = (row + k).saturating_sub(RADIUS).min(height - 1);
            &along_rows[source * width..][cols.clone()]
        });
        tap_sums(taps, weights, &mut smoothed[row * width..][cols.clone()]);
    }
}

/// Whether kornia's `gaussian_blur_u8` takes the AVX2 path that [`gaussian_7x7_u8`] follows
/// (its other paths may round differently), for the tests that compare with it.
#[cfg(test)]
pub(super) fn kornia_blurs_with_avx2() -> bool {
    #[cfg(target_arch = "x86_64")]
    return std::is_x86_feature_detected!("avx2");
    #[cfg(not(target_arch = "x86_64"))]
    false
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::matching::test_pixels::{random_words, sparse_pixels};
    use kornia_image::{Image, ImageSize};
    use kornia_imgproc::filter::{gaussian_blur, gaussian_blur_u8};
    use proptest::prelude::*;

    proptest! {
        /// Random sparse intensities (dark stretches, lit borders): kornia's `u8` blur, pixel
        /// for pixel, where kornia takes its AVX2 path (the one this blur follows).
        #[test]
        fn the_u8_smoothing_is_kornias(
            width in 1usize..90,
            height in 1usize..70,
            density in 1u64..6,
            seed in any::<u64>(),
        ) {
            if !kornia_blurs_with_avx2() {
                return Ok(());
            }
            let pixels = sparse_pixels(seed, width * height, density);
            let image = Image::<u8, 1>::new(ImageSize { width, height }, pixels).unwrap();
            let mut theirs = Image::<u8, 1>::from_size_val(image.size(), 0).unwrap();
            gaussian_blur_u8(&image, &mut theirs, (7, 7), (2.0, 2.0)).unwrap();
            let lit = crate::matching::wall_image::lit_window(image.as_slice(), width, height);
            let ours = gaussian_7x7_u8(&image, lit.as_ref());
            prop_assert_eq!(ours.as_slice(), theirs.as_slice());
        }

        /// Random intensities, dark stretches, dark rows and borders included: kornia's pixels,
        /// bit for bit.
        #[test]
        fn the_smoothing_is_kornias(
            width in 1usize..60,
            height in 1usize..60,
            seed in any::<u64>(),
        ) {
            // Every fourth row dark, as most rows of a wall image's crop are.
            let pixels: Vec<f32> = random_words(seed, width * height)
                .enumerate()
                .map(|(i, word)| match (i / width) % 4 != 1 && word % 3 == 0 {
                    true => f32::from((word >> 8) as u8) / 255.0,
                    false => 0.0,
                })
                .collect();
            let size = ImageSize { width, height };
            let image = Image::<f32, 1>::new(size, pixels.clone()).unwrap();
            let mut theirs = Image::<f32, 1>::from_size_val(size, 0.0).unwrap();
            gaussian_blur(&image, &mut theirs, (7, 7), (2.0, 2.0)).unwrap();
            let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            prop_assert_eq!(bits(&gaussian_7x7(&pixels, width)), bits(theirs.as_slice()));
        }
    }
}
