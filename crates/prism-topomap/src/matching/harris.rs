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
    /// Whether every product is `+0`.
    zero: bool,
}

impl Products {
    fn zeros(width: usize) -> Self {
        Self {
            xx: vec![0.0; width],
            yy: vec![0.0; width],
            xy: vec![0.0; width],
            zero: true,
        }
    }

    /// The products of inner row `row`, or zeros when its rows are dark (`lit` tells which
    /// image rows hold a non-zero pixel): a dark neighbourhood's derivatives are `+0`, so
    /// its products are the zeros that [`Self::clear`] writes.
    fn compute_or_clear(&mut self, pixels: &[u8], width: usize, row: usize, lit: &[bool]) {
        if lit[row - 1..=row + 1].contains(&true) {
            self.compute(pixels, width, row);
        } else {
            self.clear();
        }
    }

    /// The products of inner row `row` (`1 ≤ row < height − 1`).
    fn compute(&mut self, pixels: &[u8], width: usize, row: usize) {
        let inner = width - 2;
        // The neighbourhood's columns c − 1, c and c + 1 of inner column c, as slices of
        // `inner` pixels, so that the loop below indexes within bounds and vectorises.
        let shifted = |r: usize| {
            let line = &pixels[r * width..(r + 1) * width];
            [&line[..inner], &line[1..inner + 1], &line[2..inner + 2]]
        };
        let ([a1, a2, a3], [h1, _, h3], [b1, b2, b3]) =
            (shifted(row - 1), shifted(row), shifted(row + 1));
        let (xx, yy, xy) = (
            &mut self.xx[1..inner + 1],
            &mut self.yy[1..inner + 1],
            &mut self.xy[1..inner + 1],
        );
        self.zero = false;
        for i in 0..inner {
            let v11 = f32::from(a1[i]);
            let v12 = f32::from(a2[i]);
            let v13 = f32::from(a3[i]);
            let v21 = f32::from(h1[i]);
            let v23 = f32::from(h3[i]);
            let v31 = f32::from(b1[i]);
            let v32 = f32::from(b2[i]);
            let v33 = f32::from(b3[i]);
            let dx = (-v33 + v31 - 2.0 * v23 + 2.0 * v21 - v13 + v11) * 0.125;
            let dy = (-v33 - 2.0 * v32 - v31 + v13 + 2.0 * v12 + v11) * 0.125;
            xx[i] = dx * dx;
            yy[i] = dy * dy;
            xy[i] = dx * dy;
        }
    }

    fn clear(&mut self) {
        if self.zero {
            return;
        }
        for values in [&mut self.xx, &mut self.yy, &mut self.xy] {
            values.fill(0.0);
        }
        self.zero = true;
    }
}

/// The 3×3 window sums of one product at columns `1..width − 1` over the rows above, at and
/// below, into `sums[..width − 2]`, in kornia's order (row by row, left to right, from zero),
/// a term at a time over the whole row so that the compiler vectorises it.
fn window_sums(rows: [&[f32]; 3], sums: &mut [f32]) {
    sums.fill(0.0);
    for row in rows {
        let (left, middle, right) = (row, &row[1..], &row[2..]);
        for (sum, ((a, b), c)) in sums.iter_mut().zip(left.iter().zip(middle).zip(right)) {
            *sum += a;
            *sum += b;
            *sum += c;
        }
    }
}

/// The Harris response (module doc) of a row-major `width × height` image with sensitivity
/// `k`; `None` below 2 × 2 pixels or when `pixels` is not `width · height` long (kornia's
/// errors).
pub fn harris_response(pixels: &[u8], width: usize, height: usize, k: f32) -> Option<Vec<f32>> {
    if width < 2 || height < 2 || pixels.len() != width * height {
        return None;
    }
    let mut response = vec![0.0f32; width * height];
    // Rows with a non-zero pixel. Where the three products rows are zero the window sums are
    // `+0`, so is the response (`max(0, +0 − k · 0)`), which `response` holds already.
    let lit: Vec<bool> = pixels
        .chunks_exact(width)
        .map(super::wall_image::is_lit)
        .collect();
    // The products of rows r − 1, r and r + 1 in slots (r − 1) % 3, r % 3 and (r + 1) % 3;
    // row 0 (border) stays zero.
    let mut products = [
        Products::zeros(width),
        Products::zeros(width),
        Products::zeros(width),
    ];
    if height > 2 {
        products[1].compute_or_clear(pixels, width, 1, &lit);
    }
    let inner = width - 2;
    let (mut m11, mut m22, mut m12) = (vec![0.0; inner], vec![0.0; inner], vec![0.0; inner]);
    for row in 1..height - 1 {
        let next = &mut products[(row + 1) % 3];
        if row + 1 < height - 1 {
            next.compute_or_clear(pixels, width, row + 1, &lit);
        } else {
            next.clear();
        }
        if products.iter().all(|p| p.zero) {
            continue;
        }
        let rows =
            |pick: fn(&Products) -> &[f32]| [row - 1, row, row + 1].map(|r| pick(&products[r % 3]));
        window_sums(rows(|p| &p.xx), &mut m11);
        window_sums(rows(|p| &p.yy), &mut m22);
        window_sums(rows(|p| &p.xy), &mut m12);
        let out = &mut response[row * width + 1..][..inner];
        for (value, ((m11, m22), m12)) in out.iter_mut().zip(m11.iter().zip(&m22).zip(&m12)) {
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
        /// Random images, dark stretches and rows, walls and thin strips included: kornia's response,
        /// bit for bit.
        #[test]
        fn the_response_is_kornias(
            width in 2usize..50,
            height in 2usize..50,
            seed in any::<u64>(),
            walls_only in any::<bool>(),
        ) {
            // With walls only, bands of dark rows, as a wall image's crops have.
            let pixels: Vec<u8> = random_words(seed, width * height)
                .enumerate()
                .map(|(i, word)| match (walls_only, word % 4) {
                    (true, _) if (i / width) % 8 >= 3 => 0,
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
