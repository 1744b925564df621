//! The levels of ORB's image pyramid: each the previous one shrunk by bilinear
//! interpolation in Q14 fixed point, the pixels of kornia-imgproc 0.2's `resize_fast_u8`
//! byte for byte (checked in the tests below), computed only over the source's lit window: a
//! wall image is mostly dark, and a pixel whose four source pixels are dark is dark.

use super::wall_image::LitWindow;
use kornia_image::{Image, ImageSize};

/// One in Q14 fixed point.
const Q14: u32 = 1 << 14;

/// Level `level`'s size: `base` scaled by `scale^-level`, rounded (ties to even).
pub fn level_size(base: ImageSize, scale: f32, level: usize) -> ImageSize {
    let factor = f64::from(scale).powi(-(level as i32));
    ImageSize {
        width: (base.width as f64 * factor).round_ties_even() as usize,
        height: (base.height as f64 * factor).round_ties_even() as usize,
    }
}

/// The bilinear tap of destination index `i` on an axis of `source` pixels shrunk by
/// `scale = source / destination`: the first of the two source pixels and the second's
/// weight in Q14, sampling at pixel centres (`(i + ½)·scale − ½`, clamped to the axis).
fn tap(i: usize, scale: f64, source: usize) -> (usize, u32) {
    let s = (i as f64 + 0.5) * scale - 0.5;
    let first = s.floor() as i64;
    let (first, fraction) = if first < 0 {
        (0, 0.0)
    } else if first >= source as i64 - 1 {
        (source as i64 - 2, 1.0)
    } else {
        (first, s - first as f64)
    };
    let weight = ((fraction * f64::from(Q14)).round() as u32).min(Q14);
    (first as usize, weight)
}

/// `source` resized to `target` (both sides of the source at least 2 pixels), or `None`;
/// `lit` is the source's [`LitWindow`] (`None` when it is dark).
pub fn reduce(
    source: &Image<u8, 1>,
    lit: Option<&LitWindow>,
    target: ImageSize,
) -> Option<Image<u8, 1>> {
    let (width, height) = (source.width(), source.height());
    if width < 2 || height < 2 || target.width == 0 || target.height == 0 {
        return None;
    }
    let pixels = source.as_slice();
    let mut out = vec![0u8; target.width * target.height];
    // A destination pixel whose four source pixels lie outside the lit window is dark.
    let Some((lit_rows, lit_cols)) = lit else {
        return Image::new(target, out).ok();
    };
    let scale_x = width as f64 / target.width as f64;
    let scale_y = height as f64 / target.height as f64;
    // The destination columns that read the lit window: one run, as the taps' first source
    // column never decreases along the row. Each with its taps' first column and weights.
    let columns: Vec<(usize, (usize, u32))> = (0..target.width)
        .map(|x| (x, tap(x, scale_x, width)))
        .filter(|(_, (col, _))| col + 1 >= lit_cols.start && *col < lit_cols.end)
        .collect();
    let (Some(&(x_first, (first, _))), Some(&(x_last, (last, _)))) =
        (columns.first(), columns.last())
    else {
        return Image::new(target, out).ok();
    };
    // The source columns the taps read, and each tap's first one among them.
    let read = first..last + 2;
    let taps: Vec<(usize, u64, u64)> = columns
        .iter()
        .map(|&(_, (col, fx))| (col - first, u64::from(Q14 - fx), u64::from(fx)))
        .collect();
    let mut blended = vec![0u32; read.len()];
    for (y, out_row) in out.chunks_exact_mut(target.width).enumerate() {
        let (row, fy) = tap(y, scale_y, height);
        if row + 1 < lit_rows.start || row >= lit_rows.end {
            continue;
        }
        let (top, bottom) = (
            &pixels[row * width..][read.clone()],
            &pixels[(row + 1) * width..][read.clone()],
        );
        // Rows first: `top·(1 − fy) + bottom·fy` in Q14, below 2²² so it fits a `u32`, and
        // the columns' blend of these is the same integer as the bilinear sum of the four
        // products (no rounding in between), shifted once at the end.
        let fy1 = Q14 - fy;
        for ((v, t), b) in blended.iter_mut().zip(top).zip(bottom) {
            *v = u32::from(*t) * fy1 + u32::from(*b) * fy;
        }
        for (pixel, &(i, fx1, fx)) in out_row[x_first..=x_last].iter_mut().zip(&taps) {
            let pair = &blended[i..i + 2];
            let sum = u64::from(pair[0]) * fx1 + u64::from(pair[1]) * fx;
            *pixel = ((sum + (1 << 27)) >> 28) as u8;
        }
    }
    Image::new(target, out).ok()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::matching::test_pixels::sparse_pixels;
    use kornia_imgproc::interpolation::InterpolationMode;
    use kornia_imgproc::resize::resize_fast_u8;
    use proptest::prelude::*;

    proptest! {
        /// Random images with dark stretches, shrunk by ORB's factors: kornia's pixels.
        #[test]
        fn the_levels_are_kornias(
            width in 2usize..120,
            height in 2usize..120,
            level in 1usize..8,
            seed in any::<u64>(),
        ) {
            let pixels = sparse_pixels(seed, width * height, 3);
            let source = Image::new(ImageSize { width, height }, pixels).unwrap();
            let target = level_size(source.size(), 1.2, level);
            prop_assume!(target.width > 0 && target.height > 0);
            let mut theirs = Image::from_size_val(target, 0u8).unwrap();
            resize_fast_u8(&source, &mut theirs, InterpolationMode::Bilinear).unwrap();
            let lit = crate::matching::wall_image::lit_window(source.as_slice(), width, height);
            let ours = reduce(&source, lit.as_ref(), target).unwrap();
            prop_assert_eq!(ours.as_slice(), theirs.as_slice());
        }
    }
}
