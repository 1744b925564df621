//! The Harris corner response of a `u8` image, giving kornia-imgproc 0.2's
//! `HarrisResponse::compute_u8` value for value (checked below), on the calling thread and
//! three rows at a time.
//!
//! At every inner pixel the Sobel derivatives, scaled by 1/8, are
//! `I_x = (−I₃₃ + I₃₁ − 2·I₂₃ + 2·I₂₁ − I₁₃ + I₁₁) / 8` and
//! `I_y = (−I₃₃ − 2·I₃₂ − I₃₁ + I₁₃ + 2·I₁₂ + I₁₁) / 8` (`I_rc` the 3×3 neighbourhood, row `r`,
//! column `c`), and the structure tensor `M` sums `I_x²`, `I_y²` and `I_x·I_y` over the 3×3
//! window, the image's border pixels contributing zero. The response is
//! `max(0, det M − k·(tr M)²)`, zero on the border. Every sum is taken in kornia's order, so
//! the values are its values bit for bit. kornia splits the rows over rayon's pool and
//! allocates three image-sized buffers a call; the mapper calls it on small crops, where
//! handing rows to other threads costs more than it saves.

/// `I_x²`, `I_y²` and `I_x·I_y` along one image row (zero in the border columns).
struct Products {
    xx: Vec<f32>,
    yy: Vec<f32>,
    xy: Vec<f32>,
}

impl Products {
    fn zeros(width: usize) -> Self {
        Self {
            xx: vec![0.0; width],
            yy: vec![0.0; width],
            xy: vec![0.0; width],
        }
    }

    /// The products of inner row `row` (`1 ≤ row < height − 1`).
    fn compute(&mut self, pixels: &[u8], width: usize, row: usize) {
        let line = |r: usize| &pixels[r * width..(r + 1) * width];
        let (above, here, below) = (line(row - 1), line(row), line(row + 1));
        for col in 1..width - 1 {
            let v11 = f32::from(above[col - 1]);
            let v12 = f32::from(above[col]);
            let v13 = f32::from(above[col + 1]);
            let v21 = f32::from(here[col - 1]);
            let v23 = f32::from(here[col + 1]);
            let v31 = f32::from(below[col - 1]);
            let v32 = f32::from(below[col]);
            let v33 = f32::from(below[col + 1]);
            let dx = (-v33 + v31 - 2.0 * v23 + 2.0 * v21 - v13 + v11) * 0.125;
            let dy = (-v33 - 2.0 * v32 - v31 + v13 + 2.0 * v12 + v11) * 0.125;
            self.xx[col] = dx * dx;
            self.yy[col] = dy * dy;
            self.xy[col] = dx * dy;
        }
    }

    fn clear(&mut self) {
        for values in [&mut self.xx, &mut self.yy, &mut self.xy] {
            values.fill(0.0);
        }
    }
}

/// The 3×3 window sum at `col` of one product over the rows above, at and below, in kornia's
/// order (row by row, left to right, from zero).
fn window_sum(rows: [&[f32]; 3], col: usize) -> f32 {
    let mut sum = 0.0;
    for row in rows {
        sum += row[col - 1];
        sum += row[col];
        sum += row[col + 1];
    }
    sum
}

/// The Harris response (module doc) of a row-major `width × height` image with sensitivity
/// `k`; `None` below 2 × 2 pixels or when `pixels` is not `width · height` long (kornia's
/// errors).
pub fn harris_response(pixels: &[u8], width: usize, height: usize, k: f32) -> Option<Vec<f32>> {
    if width < 2 || height < 2 || pixels.len() != width * height {
        return None;
    }
    let mut response = vec![0.0f32; width * height];
    // The products of rows r − 1, r and r + 1 in slots (r − 1) % 3, r % 3 and (r + 1) % 3;
    // row 0 (border) stays zero.
    let mut products = [
        Products::zeros(width),
        Products::zeros(width),
        Products::zeros(width),
    ];
    if height > 2 {
        products[1].compute(pixels, width, 1);
    }
    for row in 1..height - 1 {
        let next = &mut products[(row + 1) % 3];
        if row + 1 < height - 1 {
            next.compute(pixels, width, row + 1);
        } else {
            next.clear();
        }
        let rows =
            |pick: fn(&Products) -> &[f32]| [row - 1, row, row + 1].map(|r| pick(&products[r % 3]));
        let (xx, yy, xy) = (rows(|p| &p.xx), rows(|p| &p.yy), rows(|p| &p.xy));
        let out = &mut response[row * width..(row + 1) * width];
        for (col, value) in out.iter_mut().enumerate().take(width - 1).skip(1) {
            let m11 = window_sum(xx, col);
            let m22 = window_sum(yy, col);
            let m12 = window_sum(xy, col);
            let det = m11 * m22 - m12 * m12;
            let trace = m11 + m22;
            *value = f32::max(0.0, det - k * trace * trace);
        }
    }
    Some(response)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::matching::test_pixels::random_words;
    use kornia_image::{Image, ImageSize};
    use kornia_imgproc::features::HarrisResponse;
    use proptest::prelude::*;

    proptest! {
        /// Random images, dark stretches, walls and thin strips included: kornia's response,
        /// bit for bit.
        #[test]
        fn the_response_is_kornias(
            width in 2usize..50,
            height in 2usize..50,
            seed in any::<u64>(),
            walls_only in any::<bool>(),
        ) {
            let pixels: Vec<u8> = random_words(seed, width * height)
                .map(|word| match (walls_only, word % 4) {
                    (true, 0) => 255,
                    (true, _) => 0,
                    (false, 0) => 0,
                    (false, _) => (word >> 8) as u8,
                })
                .collect();
            let size = ImageSize { width, height };
            let image = Image::<u8, 1>::new(size, pixels.clone()).unwrap();
            let mut theirs = Image::<f32, 1>::from_size_val(size, 0.0).unwrap();
            HarrisResponse::new(size).with_k(0.04).compute_u8(&image, &mut theirs).unwrap();
            let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            let ours = harris_response(&pixels, width, height, 0.04).unwrap();
            prop_assert_eq!(bits(&ours), bits(theirs.as_slice()));
        }
    }

    #[test]
    fn images_below_two_by_two_have_no_response() {
        assert!(harris_response(&[0, 255], 2, 1, 0.04).is_none());
        assert!(harris_response(&[0, 255], 1, 2, 0.04).is_none());
        assert!(harris_response(&[0; 3], 2, 2, 0.04).is_none());
    }
}
