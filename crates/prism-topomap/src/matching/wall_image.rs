//! Walls → image, as in the authors' code
//! (`docs/reference-differences.md#scan-matching-what-is-kept`): obstacle cells become white
//! pixels, then a 2×2 dilation and a 3×3 Gaussian blur (σ = 0.5) give the feature detectors
//! smooth wall edges. Free space is ignored. Only the window around the walls is imaged (a
//! scan fills a small part of its 36 m grid), so pixel `(col, row)` of the image is grid cell
//! `(row + origin.0, col + origin.1)`.

use crate::grid::{Cell, LocalGrid};
use kornia_image::{Image, ImageSize};

const WALL: u8 = 255;
/// Cells kept around the walls: room for the detectors' borders (ORB's 31-pixel patch).
const MARGIN: usize = 40;

/// A wall image of a window of a grid.
pub struct WallImage {
    /// The blurred wall image.
    pub image: Image<u8, 1>,
    /// Grid cell `(row, col)` of the image's pixel `(0, 0)`.
    pub origin: (usize, usize),
}

/// 3×3 Gaussian kernel with σ = 0.5, one axis; normalised.
const BLUR_KERNEL: [f32; 3] = [0.106_506_98, 0.786_986_05, 0.106_506_98];

/// The blurred wall image of the window around a grid's walls (the whole grid when it has
/// no wall).
pub fn wall_image(grid: &LocalGrid) -> WallImage {
    let size = grid.size();
    let window = grid
        .bounding_window(MARGIN, |cell| cell == Cell::Occupied)
        .unwrap_or(crate::grid::Window {
            rows: 0..size,
            cols: 0..size,
        });
    let (height, width) = (window.rows.len(), window.cols.len());
    let mut walls = vec![0u8; width * height];
    // 2×2 dilation: a wall cell also lights its right, lower and lower-right neighbours.
    for row in 0..height {
        for col in 0..width {
            if grid.get(row + window.rows.start, col + window.cols.start) != Cell::Occupied {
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
    let blurred = separable_blur(&walls, width, height);
    let image_size = ImageSize { width, height };
    WallImage {
        // The buffer has exactly width·height pixels, so construction cannot fail.
        image: Image::new(image_size, blurred).unwrap_or_else(|_| unreachable!("size matches")),
        origin: (window.rows.start, window.cols.start),
    }
}

fn separable_blur(pixels: &[u8], width: usize, height: usize) -> Vec<u8> {
    let mut horizontal = vec![0f32; width * height];
    for row in 0..height {
        for col in 0..width {
            let mut sum = 0.0;
            for (k, weight) in BLUR_KERNEL.iter().enumerate() {
                let c = (col + k).saturating_sub(1).min(width - 1);
                sum += weight * f32::from(pixels[row * width + c]);
            }
            horizontal[row * width + col] = sum;
        }
    }
    let mut out = vec![0u8; width * height];
    for row in 0..height {
        for col in 0..width {
            let mut sum = 0.0;
            for (k, weight) in BLUR_KERNEL.iter().enumerate() {
                let r = (row + k).saturating_sub(1).min(height - 1);
                sum += weight * horizontal[r * width + col];
            }
            out[row * width + col] = sum.round().clamp(0.0, 255.0) as u8;
        }
    }
    out
}
