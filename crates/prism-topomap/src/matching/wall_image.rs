//! Walls → image, as in the authors' code
//! (`docs/reference-differences.md#scan-matching-what-is-kept`): obstacle cells become white
//! pixels, then a 2×2 dilation and a 3×3 Gaussian blur (σ = 0.5) give the feature detectors
//! smooth wall edges. Free space is ignored. Only the window around the walls is imaged (a
//! scan fills a small part of its 36 m grid), so pixel `(col, row)` of the image is grid cell
//! `(row + origin.0, col + origin.1)`.

use crate::grid::{Cell, LocalGrid};
use kornia_image::{Image, ImageSize};
use std::ops::Range;

const WALL: u8 = 255;
/// Cells kept around the walls: room for the detectors' borders (ORB's 31-pixel patch).
const MARGIN: usize = 40;

/// A wall image of a window of a grid.
pub struct WallImage {
    /// The blurred wall image.
    pub image: Image<u8, 1>,
    /// Grid cell `(row, col)` of the image's pixel `(0, 0)`.
    pub origin: (usize, usize),
    /// A window outside which every pixel is dark (the blur's reach); `None` when the image
    /// is dark.
    pub(super) dark_outside: Option<LitWindow>,
}

/// 3×3 Gaussian kernel with σ = 0.5, one axis; normalised.
const BLUR_KERNEL: [f32; 3] = [0.106_506_98, 0.786_986_05, 0.106_506_98];

/// The blurred wall image of the window around a grid's walls (the whole grid when it has
/// no wall).
pub fn wall_image(grid: &LocalGrid) -> WallImage {
    let size = grid.size();
    let window = grid.wall_window(MARGIN).unwrap_or(crate::grid::Window {
        rows: 0..size,
        cols: 0..size,
    });
    let (height, width) = (window.rows.len(), window.cols.len());
    // 2×2 dilation: a wall cell also lights its right, lower and lower-right neighbours, so a
    // pixel is lit when its cell, the one to its left, above or above-left is a wall. Each
    // row is the OR of its walls and those of the row above, each moved one column right.
    let mut walls = vec![0u8; width * height];
    let mut previous = vec![0u8; width];
    let mut current = vec![0u8; width];
    for row in 0..height {
        let line = &grid.cells()[(row + window.rows.start) * size..][window.cols.clone()];
        for (lit, cell) in current.iter_mut().zip(line) {
            *lit = if *cell == Cell::Occupied { WALL } else { 0 };
        }
        // `previous` becomes the OR of the two rows, then each pixel ORs in its left one.
        for (both, lit) in previous.iter_mut().zip(&current) {
            *both |= lit;
        }
        let out = &mut walls[row * width..][..width];
        out[0] = previous[0];
        for ((pixel, here), left) in out[1..].iter_mut().zip(&previous[1..]).zip(&previous) {
            *pixel = here | left;
        }
        std::mem::swap(&mut previous, &mut current);
    }
    let (blurred, dark_outside) = separable_blur(&walls, width, height);
    let image_size = ImageSize { width, height };
    WallImage {
        // The buffer has exactly width·height pixels, so construction cannot fail.
        image: Image::new(image_size, blurred).unwrap_or_else(|_| unreachable!("size matches")),
        origin: (window.rows.start, window.cols.start),
        dark_outside,
    }
}

/// The 3×3 blur of `pixels` (borders replicated), computed only over the lit pixels' bounding
/// box one pixel wider: every other pixel reads dark pixels only and stays 0, and so does the
/// horizontal pass of every row outside the box, which is therefore kept for the box's rows
/// only. Each pass adds the kernel's three terms in order from zero, a tap at a time over a
/// whole row, so the compiler vectorises it and every pixel gets the sum of the plain
/// per-pixel loop. Returns the blurred pixels and the window outside which they are dark
/// (that box), `None` when the image is dark.
fn separable_blur(pixels: &[u8], width: usize, height: usize) -> (Vec<u8>, Option<LitWindow>) {
    let mut out = vec![0u8; width * height];
    let Some((rows, cols)) = lit_window(pixels, width, height) else {
        return (out, None);
    };
    let span = cols.len();
    // Whether each row of the box has a lit pixel (rows and columns outside it are dark). A
    // dark row's horizontal pass is zero (replicated borders included), and an output row
    // whose three source rows are dark stays 0: both are skipped.
    let lit_rows: Vec<bool> = rows
        .clone()
        .map(|row| is_lit(&pixels[row * width..][cols.clone()]))
        .collect();
    let lit = |row: usize| {
        row.checked_sub(rows.start)
            .is_some_and(|i| lit_rows.get(i) == Some(&true))
    };
    // Row `rows.start + i` of the horizontal pass over the box's columns at `i · span`.
    let mut horizontal = vec![0f32; rows.len() * span];
    let mut padded = vec![0f32; span + 2];
    for (row, sums) in rows.clone().zip(horizontal.chunks_exact_mut(span)) {
        if !lit(row) {
            continue;
        }
        let line = &pixels[row * width..][..width];
        // Columns cols.start − 1 ..= cols.end, clamped to the image (borders replicated).
        padded[0] = f32::from(line[cols.start.saturating_sub(1)]);
        for (value, pixel) in padded[1..=span].iter_mut().zip(&line[cols.clone()]) {
            *value = f32::from(*pixel);
        }
        padded[span + 1] = f32::from(line[cols.end.min(width - 1)]);
        for (k, weight) in BLUR_KERNEL.iter().enumerate() {
            for (sum, value) in sums.iter_mut().zip(&padded[k..k + span]) {
                *sum += weight * value;
            }
        }
    }
    let dark = vec![0f32; span];
    let horizontal_row = |row: usize| -> &[f32] {
        match row.checked_sub(rows.start).filter(|i| *i < rows.len()) {
            Some(i) => &horizontal[i * span..][..span],
            None => &dark,
        }
    };
    let mut sums = vec![0f32; span];
    for row in rows.clone() {
        let sources = (0..BLUR_KERNEL.len()).map(|k| (row + k).saturating_sub(1).min(height - 1));
        if !sources.clone().any(lit) {
            continue;
        }
        sums.fill(0.0);
        for (weight, source) in BLUR_KERNEL.iter().zip(sources) {
            for (sum, value) in sums.iter_mut().zip(horizontal_row(source)) {
                *sum += weight * value;
            }
        }
        for (pixel, sum) in out[row * width + cols.start..][..span]
            .iter_mut()
            .zip(&sums)
        {
            *pixel = round_to_u8(*sum);
        }
    }
    (out, Some((rows, cols)))
}

/// `f32::round` (halves away from zero) of `x ≥ 0`, clamped to `0..=255`: the integer part
/// plus one when the fraction, exact for `x < 2²³`, is at least one half; without the call
/// that `round` is on CPUs before SSE4.1.
fn round_to_u8(x: f32) -> u8 {
    let x = x.clamp(0.0, 255.0);
    let whole = x as u8;
    whole + u8::from(x - f32::from(whole) >= 0.5)
}

/// Rows and columns of an image's lit pixels' bounding box, one pixel wider within the
/// image: outside it every pixel is dark.
pub(super) type LitWindow = (Range<usize>, Range<usize>);

/// The [`LitWindow`] of a row-major image `width` pixels wide, `None` when it is dark.
pub(super) fn lit_window(pixels: &[u8], width: usize, height: usize) -> Option<LitWindow> {
    lit_box(pixels, width, height, 1)
}

/// Rows and columns of the lit pixels' bounding box, `pad` wider on every side within the
/// image (`bounding_box` of the lit pixels); `None` when every pixel is dark.
pub(super) fn lit_box(
    pixels: &[u8],
    width: usize,
    height: usize,
    pad: usize,
) -> Option<(Range<usize>, Range<usize>)> {
    let size = ImageSize { width, height };
    lit_box_within(pixels, size, &(0..height, 0..width), pad)
}

/// Whether a row of pixels holds a lit one: a branch-free OR over the row, which the compiler
/// vectorises (most rows of a wall image are dark).
pub(super) fn is_lit(line: &[u8]) -> bool {
    line.iter().fold(0, |acc, p| acc | p) != 0
}

/// [`lit_box`] of an image whose pixels outside `window` are dark, reading only the window.
///
/// The box's first and last rows are the first lit rows from the top and from the bottom.
/// Between them, a row can only widen the box: it is read left of the box's first column so
/// far and right of its last, so that once the box spans the walls the rows cost little.
pub(super) fn lit_box_within(
    pixels: &[u8],
    size: ImageSize,
    (rows, cols): &LitWindow,
    pad: usize,
) -> Option<(Range<usize>, Range<usize>)> {
    let line = |row: usize| &pixels[row * size.width..][cols.clone()];
    let top = rows.clone().find(|&row| is_lit(line(row)))?;
    let bottom = (top..rows.end).rev().find(|&row| is_lit(line(row)))?;
    // The box's first and last lit columns so far, counted from `cols.start`.
    let (mut first, mut last) = (cols.len(), 0);
    for row in top..=bottom {
        let line = line(row);
        if let Some(left) = line[..first].iter().position(|p| *p > 0) {
            first = left;
        }
        if let Some(right) = line[last..].iter().rposition(|p| *p > 0) {
            last += right;
        }
    }
    let ends = [(top, cols.start + first), (bottom, cols.start + last)];
    bounding_box(ends.into_iter(), pad, size)
}

/// `(row, col)` of the lit pixels of a row-major image `width` pixels wide.
#[cfg(test)]
pub(super) fn lit_pixels(pixels: &[u8], width: usize) -> impl Iterator<Item = (usize, usize)> {
    pixels
        .iter()
        .enumerate()
        .filter(|(_, p)| **p > 0)
        .map(move |(k, _)| (k / width, k % width))
}

/// Rows and columns of the bounding box of `pixels` (row, column), `pad` wider on every side
/// within an image of `size`; `None` when there are none.
pub(super) fn bounding_box(
    pixels: impl Iterator<Item = (usize, usize)>,
    pad: usize,
    size: ImageSize,
) -> Option<(Range<usize>, Range<usize>)> {
    let (mut rows, mut cols) = ((usize::MAX, 0), (usize::MAX, 0));
    for (row, col) in pixels {
        rows = (rows.0.min(row), rows.1.max(row));
        cols = (cols.0.min(col), cols.1.max(col));
    }
    let side = |(low, high): (usize, usize), length: usize| {
        low.saturating_sub(pad)..(high + pad + 1).min(length)
    };
    (rows.0 != usize::MAX).then(|| (side(rows, size.height), side(cols, size.width)))
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// The plain computation: the blur over every pixel.
    fn blur_everywhere(pixels: &[u8], width: usize, height: usize) -> Vec<u8> {
        let at = |row: usize, col: usize| f32::from(pixels[row * width + col]);
        let horizontal: Vec<f32> = (0..width * height)
            .map(|k| {
                let (row, col) = (k / width, k % width);
                (0..3).fold(0.0, |sum, t| {
                    sum + BLUR_KERNEL[t] * at(row, (col + t).saturating_sub(1).min(width - 1))
                })
            })
            .collect();
        (0..width * height)
            .map(|k| {
                let (row, col) = (k / width, k % width);
                let sum = (0..3).fold(0.0, |sum, t| {
                    let r = (row + t).saturating_sub(1).min(height - 1);
                    sum + BLUR_KERNEL[t] * horizontal[r * width + col]
                });
                sum.round().clamp(0.0, 255.0) as u8
            })
            .collect()
    }

    /// The plain 2×2 dilation: every wall cell lights itself and its right, lower and
    /// lower-right neighbours.
    fn dilated_plain(
        grid: &LocalGrid,
        origin: (usize, usize),
        width: usize,
        height: usize,
    ) -> Vec<u8> {
        let mut walls = vec![0u8; width * height];
        for row in 0..height {
            for col in 0..width {
                if grid.get(row + origin.0, col + origin.1) != Cell::Occupied {
                    continue;
                }
                for (dr, dc) in [(0, 0), (0, 1), (1, 0), (1, 1)] {
                    let (r, c) = (row + dr, col + dc);
                    if r < height && c < width {
                        walls[r * width + c] = WALL;
                    }
                }
            }
        }
        walls
    }

    proptest! {
        #[test]
        fn the_wall_image_is_the_blur_of_the_dilated_walls(
            walls in proptest::collection::vec((0usize..100, 0usize..100), 0..30),
        ) {
            let mut grid = LocalGrid::unknown(crate::grid::GridGeometry::new(0.1, 5.0));
            for (row, col) in walls {
                grid.set(row, col, Cell::Occupied);
            }
            let image = wall_image(&grid);
            let size = image.image.size();
            let dilated = dilated_plain(&grid, image.origin, size.width, size.height);
            prop_assert_eq!(
                image.image.as_slice(),
                &blur_everywhere(&dilated, size.width, size.height)[..]
            );
            let pixels = image.image.as_slice();
            let whole = lit_box(pixels, size.width, size.height, 4);
            let within = image
                .dark_outside
                .as_ref()
                .and_then(|window| lit_box_within(pixels, size, window, 4));
            prop_assert_eq!(within, whole);
        }

        #[test]
        fn the_lit_box_bounds_the_lit_pixels(
            width in 1usize..80,
            height in 1usize..10,
            lit in proptest::collection::vec((0usize..10, 0usize..80), 0..5),
            pad in 0usize..6,
        ) {
            let mut pixels = vec![0u8; width * height];
            for (row, col) in lit {
                if row < height && col < width {
                    pixels[row * width + col] = 1;
                }
            }
            prop_assert_eq!(
                lit_box(&pixels, width, height, pad),
                bounding_box(lit_pixels(&pixels, width), pad, ImageSize { width, height })
            );
        }

        #[test]
        fn rounding_is_rounding(x in 0.0f32..256.0) {
            prop_assert_eq!(round_to_u8(x), x.round().clamp(0.0, 255.0) as u8);
            let half = (x * 2.0).floor() / 2.0;
            prop_assert_eq!(round_to_u8(half), half.round().clamp(0.0, 255.0) as u8);
        }

        #[test]
        fn blur_of_the_lit_window_is_the_blur_of_the_image(
            width in 1usize..14,
            height in 1usize..14,
            lit in proptest::collection::vec((0usize..14, 0usize..14, 1u8..=255), 0..6),
        ) {
            let mut pixels = vec![0u8; width * height];
            for (row, col, value) in lit {
                if row < height && col < width {
                    pixels[row * width + col] = value;
                }
            }
            prop_assert_eq!(
                separable_blur(&pixels, width, height).0,
                blur_everywhere(&pixels, width, height)
            );
        }
    }
}
