//! The 7 × 7 Gaussian smoothing (σ = 2) that BRIEF descriptors are read from, giving
//! kornia-imgproc 0.2's `gaussian_blur` pixel for pixel (checked below), in row passes that
//! the compiler vectorises.
//!
//! Separable: each pixel is first `Σₖ I(r, c + k − 3) · gₖ` along its row, then the same sum
//! down its column, `k` ascending and from zero, with `g` kornia's normalised kernel. kornia
//! leaves out the terms that fall outside the image; here they read zeros instead, which adds
//! `+0` to a sum of non-negative terms and leaves it unchanged, so the image must hold no
//! negative values (intensities do not).

use kornia_imgproc::filter::kernels::gaussian_kernel_1d;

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
    let mut along_rows = vec![0.0f32; image.len()];
    let mut padded = vec![0.0f32; width + 2 * RADIUS];
    for (row, out) in image
        .chunks_exact(width)
        .zip(along_rows.chunks_exact_mut(width))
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
            let Some(source) = (r + k).checked_sub(RADIUS).filter(|s| *s < height) else {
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::matching::test_pixels::random_words;
    use kornia_image::{Image, ImageSize};
    use kornia_imgproc::filter::gaussian_blur;
    use proptest::prelude::*;

    proptest! {
        /// Random intensities, dark stretches and borders included: kornia's pixels, bit for bit.
        #[test]
        fn the_smoothing_is_kornias(
            width in 1usize..60,
            height in 1usize..60,
            seed in any::<u64>(),
        ) {
            let pixels: Vec<f32> = random_words(seed, width * height)
                .map(|word| if word % 3 == 0 { f32::from((word >> 8) as u8) / 255.0 } else { 0.0 })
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
