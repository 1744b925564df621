//! Walls → image (`REFERENCE_IMPL.md` §2.2): obstacle cells become white pixels, then a 2×2
//! dilation and a 3×3 Gaussian blur (σ = 0.5) give the feature detectors smooth wall edges.
//! Free space is ignored. Pixel `(col, row)` of the image is grid cell `(row, col)`.

use crate::grid::{Cell, LocalGrid};
use kornia_image::{Image, ImageSize};

const WALL: u8 = 255;

/// 3×3 Gaussian kernel with σ = 0.5, one axis; normalised.
const BLUR_KERNEL: [f32; 3] = [0.106_506_98, 0.786_986_05, 0.106_506_98];

/// The blurred wall image of a grid.
pub fn wall_image(grid: &LocalGrid) -> Image<u8, 1> {
    let size = grid.size();
    let mut walls = vec![0u8; size * size];
    // 2×2 dilation: a wall cell also lights its right, lower and lower-right neighbours.
    for row in 0..size {
        for col in 0..size {
            if grid.get(row, col) != Cell::Occupied {
                continue;
            }
            for (dr, dc) in [(0, 0), (0, 1), (1, 0), (1, 1)] {
                let (r, c) = (row + dr, col + dc);
                if r < size && c < size {
                    walls[r * size + c] = WALL;
                }
            }
        }
    }
    let blurred = separable_blur(&walls, size);
    let image_size = ImageSize {
        width: size,
        height: size,
    };
    // The buffer has exactly width·height pixels, so construction cannot fail.
    Image::new(image_size, blurred).unwrap_or_else(|_| unreachable!("size matches"))
}

fn separable_blur(pixels: &[u8], size: usize) -> Vec<u8> {
    let mut horizontal = vec![0f32; size * size];
    for row in 0..size {
        for col in 0..size {
            let mut sum = 0.0;
            for (k, weight) in BLUR_KERNEL.iter().enumerate() {
                let c = (col + k).saturating_sub(1).min(size - 1);
                sum += weight * f32::from(pixels[row * size + c]);
            }
            horizontal[row * size + col] = sum;
        }
    }
    let mut out = vec![0u8; size * size];
    for row in 0..size {
        for col in 0..size {
            let mut sum = 0.0;
            for (k, weight) in BLUR_KERNEL.iter().enumerate() {
                let r = (row + k).saturating_sub(1).min(size - 1);
                sum += weight * horizontal[r * size + col];
            }
            out[row * size + col] = sum.round().clamp(0.0, 255.0) as u8;
        }
    }
    out
}
