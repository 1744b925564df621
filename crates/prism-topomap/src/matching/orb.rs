//! ORB (oriented FAST and rotated BRIEF, Rublee et al. 2011) over an image pyramid, giving
//! the keypoints and descriptors of kornia-imgproc 0.2's `OrbDetector::detect_and_extract_u8`
//! bit for bit (its defaults: 8 levels of scale 1.2, FAST-9 at 20/255 with a 7/255
//! fallback, ORB-SLAM's quadtree distribution), on the caller's thread.
//!
//! kornia's FAST detector is called as it is. What is ours: the levels run one after the
//! other on the caller's thread instead of as tasks of the shared thread pool (a wall image
//! is small, so the tasks cost more than they save and compete with the mapper's own
//! threads), and so does the blur ([`super::smoothing`]); a level is shrunk only where the
//! walls are ([`super::orb_pyramid`]); the Harris score of each keypoint, which kornia
//! computes and drops, is not computed; the orientation sums a disk row in one fixed-width
//! pass; and the pattern is turned without a rounding call per offset ([`super::brief`]).

use super::brief;
use super::orb_octree::{self, Candidate};
use super::wall_image::{LitWindow, lit_window};
use super::{orb_pyramid, smoothing};
use kornia_image::Image;
use kornia_imgproc::features::{fast_detect_rows_u8_serial, suppress_direct_standalone};
use std::ops::Range;

/// Scale between pyramid levels.
const SCALE_FACTOR: f32 = 1.2;
/// Pyramid levels.
const LEVELS: usize = 8;
/// FAST: contiguous pixels on the circle.
const FAST_ARC: usize = 9;
/// FAST threshold, and the lower one tried when a level gives fewer than
/// [`FEW_CANDIDATES`] candidates (ORB-SLAM's `iniThFAST` and `minThFAST`).
const FAST_THRESHOLD: f32 = 20.0 / 255.0;
const FAST_FALLBACK_THRESHOLD: f32 = 7.0 / 255.0;
const FEW_CANDIDATES: usize = 10;
/// Radius of FAST's circle, pixels.
const FAST_RADIUS: usize = 3;
/// FAST looks this far inside the level's border.
const EDGE: usize = 19;
/// Half-size of the disk whose intensity centroid orients a keypoint.
const ORIENTATION_RADIUS: i32 = 15;
/// Half-widths of that disk's rows, by distance from the centre row (ORB-SLAM's `umax`,
/// symmetric about the diagonal).
const DISK_HALF_WIDTHS: [usize; 16] = [15, 15, 15, 15, 14, 14, 14, 13, 13, 12, 11, 10, 9, 8, 6, 3];
/// A disk row read as one window of this many pixels, `col − 16 ..= col + 15`.
const WINDOW: usize = 32;
/// The window's first pixel, left of the keypoint's column.
const WINDOW_LEFT: usize = 16;
/// Rows of the orientation disk, `dr = −15 ..= 15`.
const DISK_ROWS: usize = 2 * ORIENTATION_RADIUS as usize + 1;
/// Per disk row (index `dr + 15`), the window's weights of the two moments: `dr` for
/// `m₀₁` and the column offset for `m₁₀` inside the disk's row, 0 outside, so that a row
/// adds two fixed-length dot products (packed multiply-adds on x86-64, [`moments`]).
const MOMENT_WEIGHTS: [[[i16; WINDOW]; 2]; DISK_ROWS] = {
    let mut weights = [[[0i16; WINDOW]; 2]; DISK_ROWS];
    let mut k = 0;
    while k < DISK_ROWS {
        let dr = k as i32 - ORIENTATION_RADIUS;
        let half = DISK_HALF_WIDTHS[dr.unsigned_abs() as usize] as i32;
        let mut i = 0;
        while i < WINDOW {
            let offset = i as i32 - WINDOW_LEFT as i32;
            if offset.abs() <= half {
                weights[k][0][i] = dr as i16;
                weights[k][1][i] = offset as i16;
            }
            i += 1;
        }
        k += 1;
    }
    weights
};
// FAST's border keeps a keypoint's windows inside its level ([`orientation`]).
const _: () = assert!(EDGE >= WINDOW_LEFT && EDGE >= WINDOW - WINDOW_LEFT);
const _: () = assert!(EDGE > ORIENTATION_RADIUS as usize);

/// Most keypoints [`detect_and_describe`] reserves room for before it finds them (a
/// configured count far above what a grid gives does not allocate that much).
const MAX_RESERVED: usize = 4096;

/// ORB features of an image, index-aligned.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct OrbKeypoints {
    /// Keypoints `[col, row]`, level-0 pixels.
    pub keypoints_xy: Vec<[f32; 2]>,
    /// Orientations, radians, from the column axis towards the row axis.
    pub orientations: Vec<f32>,
    /// Rotated BRIEF descriptors.
    pub descriptors: Vec<[u8; 32]>,
    /// Pyramid level of each keypoint (0 = full resolution).
    pub octaves: Vec<u8>,
}

/// At most about `wanted` ORB features of `image`, levels in order, on this thread.
pub fn detect_and_describe(image: &Image<u8, 1>, wanted: usize) -> OrbKeypoints {
    // The levels keep about `wanted` keypoints in all: room for them at once.
    let room = wanted.min(MAX_RESERVED);
    let mut features = OrbKeypoints {
        keypoints_xy: Vec::with_capacity(room),
        orientations: Vec::with_capacity(room),
        descriptors: Vec::with_capacity(room),
        octaves: Vec::with_capacity(room),
    };
    let budgets = level_budgets(wanted);
    let base = image.size();
    let mut level_image: Option<Image<u8, 1>> = None;
    // The level's lit window: read by its blur, its FAST rows and the next level's shrinking.
    let mut lit = lit_window(image.as_slice(), base.width, base.height);
    for (level, budget) in budgets.iter().enumerate() {
        if level > 0 {
            let previous = level_image.as_ref().unwrap_or(image);
            let target = orb_pyramid::level_size(base, SCALE_FACTOR, level);
            if target == previous.size() || target.width == 0 || target.height == 0 {
                break;
            }
            let Some(next) = orb_pyramid::reduce(previous, lit.as_ref(), target) else {
                break;
            };
            lit = lit_window(next.as_slice(), target.width, target.height);
            level_image = Some(next);
        }
        let Some(lit) = lit.as_ref() else {
            // A dark level has no corners, nor have the smaller ones made from it.
            break;
        };
        describe_level(
            level_image.as_ref().unwrap_or(image),
            lit,
            level,
            *budget,
            &mut features,
        );
    }
    features
}

/// The keypoints each level may keep: a geometric share of `wanted` (ratio `1/1.2`), the
/// rest to the last level.
fn level_budgets(wanted: usize) -> [usize; LEVELS] {
    let factor = 1.0f32 / SCALE_FACTOR;
    let mut share = (wanted as f32) * (1.0 - factor) / (1.0 - factor.powi(LEVELS as i32));
    let mut budgets = [0usize; LEVELS];
    let mut sum = 0;
    for budget in budgets.iter_mut().take(LEVELS - 1) {
        *budget = share.round().max(0.0) as usize;
        sum += *budget;
        share *= factor;
    }
    budgets[LEVELS - 1] = wanted.saturating_sub(sum);
    budgets
}

/// One level's keypoints (FAST, at most `budget` spread by the quadtree), oriented and
/// described, appended to `features`.
fn describe_level(
    image: &Image<u8, 1>,
    lit: &LitWindow,
    level: usize,
    budget: usize,
    features: &mut OrbKeypoints,
) {
    let keypoints = level_keypoints(image, &lit.0, budget);
    if keypoints.is_empty() {
        return;
    }
    let scale = SCALE_FACTOR.powi(level as i32);
    let inverse = 1.0 / scale;
    let smoothed = smoothing::gaussian_7x7_u8(image, Some(lit));
    let width = image.width();
    for keypoint in keypoints {
        // Level-0 coordinates, and back: the descriptor is read at the rounded pixel.
        let (row, col) = (keypoint.row as f32 * scale, keypoint.col as f32 * scale);
        let pixel = (
            (row * inverse).round() as usize,
            (col * inverse).round() as usize,
        );
        let angle = orientation(image, keypoint.row, keypoint.col);
        // `None` near the border ([`brief::BORDER`]).
        let Some(descriptor) = brief::describe_u8(smoothed.as_slice(), width, pixel, angle) else {
            continue;
        };
        features.keypoints_xy.push([col, row]);
        features.orientations.push(angle);
        features.descriptors.push(descriptor);
        features.octaves.push(level as u8);
    }
}

/// FAST candidates of a level (the fallback threshold adds those not within 3 pixels of
/// one found at the first), the strongest `max(20 · budget, 512)`, spread by the quadtree.
/// FAST looks only at the rows within its circle's radius of the `lit_rows`: a pixel whose
/// circle and itself are dark is no corner.
fn level_keypoints(image: &Image<u8, 1>, lit_rows: &Range<usize>, budget: usize) -> Vec<Candidate> {
    let rows = lit_rows.start.saturating_sub(FAST_RADIUS)..lit_rows.end + FAST_RADIUS;
    let fast =
        |threshold| fast_detect_rows_u8_serial(image, threshold, FAST_ARC, EDGE, rows.clone());
    let mut candidates = fast(FAST_THRESHOLD);
    if candidates.len() < FEW_CANDIDATES {
        for candidate in fast(FAST_FALLBACK_THRESHOLD) {
            let [r0, c0] = candidate.0;
            let near =
                |&([r, c], _): &([usize; 2], f32)| r.abs_diff(r0) <= 3 && c.abs_diff(c0) <= 3;
            if !candidates.iter().any(near) {
                candidates.push(candidate);
            }
        }
    }
    if candidates.is_empty() {
        return Vec::new();
    }
    let strongest = budget.saturating_mul(20).max(512);
    let candidates: Vec<Candidate> =
        suppress_direct_standalone(candidates, strongest, image.width(), image.height(), 1)
            .into_iter()
            .map(|([row, col], response)| Candidate { row, col, response })
            .collect();
    let margin = (EDGE - 3) as i32;
    orb_octree::distribute(
        &candidates,
        (margin, image.width() as i32 - margin),
        (margin, image.height() as i32 - margin),
        budget,
    )
}

/// The keypoint's orientation: the angle of its intensity centroid over the disk of radius
/// [`ORIENTATION_RADIUS`], `atan2(m₀₁, m₁₀)` with `m₀₁ = Σ dr · I` and `m₁₀ = Σ dc · I`,
/// integer sums (so the same in any order). FAST's border ([`EDGE`]) keeps every row's window
/// inside the image.
fn orientation(image: &Image<u8, 1>, row: usize, col: usize) -> f32 {
    let (m01, m10) = moments(image.as_slice(), image.width(), row, col);
    (m01 as f32).atan2(m10 as f32)
}

/// The disk's window rows around `(row, col)`, top to bottom, with their weights.
fn disk_rows(
    pixels: &[u8],
    width: usize,
    row: usize,
    col: usize,
) -> impl Iterator<Item = (&[u8; WINDOW], &[[i16; WINDOW]; 2])> {
    MOMENT_WEIGHTS.iter().enumerate().map(move |(k, weights)| {
        let start = (row + k - ORIENTATION_RADIUS as usize) * width + col - WINDOW_LEFT;
        let window: &[u8; WINDOW] = pixels[start..start + WINDOW]
            .try_into()
            .expect("a window is WINDOW pixels");
        (window, weights)
    })
}

/// `(m₀₁, m₁₀)` of the disk around `(row, col)`, one window row at a time.
#[cfg(not(target_arch = "x86_64"))]
fn moments(pixels: &[u8], width: usize, row: usize, col: usize) -> (i32, i32) {
    moments_scalar(pixels, width, row, col)
}

/// `(m₀₁, m₁₀)` as plain integer sums: the other CPUs' moments, and the tests' reference.
#[cfg_attr(target_arch = "x86_64", allow(dead_code))]
fn moments_scalar(pixels: &[u8], width: usize, row: usize, col: usize) -> (i32, i32) {
    let (mut m01, mut m10) = (0i32, 0i32);
    for (window, [row_weights, column_weights]) in disk_rows(pixels, width, row, col) {
        for ((p, dr), offset) in window.iter().zip(row_weights).zip(column_weights) {
            let p = i32::from(*p);
            m01 += p * i32::from(*dr);
            m10 += p * i32::from(*offset);
        }
    }
    (m01, m10)
}

/// [`moments_scalar`] in SSE2 registers: a window row's 32 pixels widened to four lanes of
/// eight `i16`, each multiplied by its weights and added in pairs into `i32` lanes
/// (`pmaddwd`), the lanes summed at the end. Integer sums, so the same in any order.
#[cfg(target_arch = "x86_64")]
fn moments(pixels: &[u8], width: usize, row: usize, col: usize) -> (i32, i32) {
    use std::arch::x86_64::*;
    // SAFETY: SSE2 is part of x86-64's baseline; every load reads inside a `[u8; 32]` or
    // `[i16; 32]` (16 bytes at offsets 0 and 16, 8 lanes at offsets 0, 8, 16 and 24).
    unsafe {
        let zero = _mm_setzero_si128();
        let (mut m01, mut m10) = (zero, zero);
        for (window, [row_weights, column_weights]) in disk_rows(pixels, width, row, col) {
            let bytes = window.as_ptr().cast::<__m128i>();
            let (left, right) = (_mm_loadu_si128(bytes), _mm_loadu_si128(bytes.add(1)));
            let lanes = [
                _mm_unpacklo_epi8(left, zero),
                _mm_unpackhi_epi8(left, zero),
                _mm_unpacklo_epi8(right, zero),
                _mm_unpackhi_epi8(right, zero),
            ];
            let (rows, columns) = (
                row_weights.as_ptr().cast::<__m128i>(),
                column_weights.as_ptr().cast::<__m128i>(),
            );
            for (k, p) in lanes.into_iter().enumerate() {
                m01 = _mm_add_epi32(m01, _mm_madd_epi16(p, _mm_loadu_si128(rows.add(k))));
                m10 = _mm_add_epi32(m10, _mm_madd_epi16(p, _mm_loadu_si128(columns.add(k))));
            }
        }
        let sum = |v: __m128i| {
            let v = _mm_add_epi32(v, _mm_shuffle_epi32::<0b01_00_11_10>(v));
            _mm_cvtsi128_si32(_mm_add_epi32(v, _mm_shuffle_epi32::<0b10_11_00_01>(v)))
        };
        (sum(m01), sum(m10))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grid::{Cell, GridGeometry, LocalGrid};
    use crate::matching::test_pixels::random_words;
    use crate::matching::wall_image::wall_image;
    use kornia_image::ImageSize;
    use kornia_imgproc::features::OrbDetector;
    use proptest::prelude::*;

    /// kornia's detector on `image`, in our type.
    fn kornia(image: &Image<u8, 1>, wanted: usize) -> OrbKeypoints {
        let detector = OrbDetector {
            n_keypoints: wanted,
            ..OrbDetector::default()
        };
        let orb = detector.detect_and_extract_u8(image).unwrap();
        OrbKeypoints {
            keypoints_xy: orb.keypoints_xy,
            orientations: orb.orientations,
            descriptors: orb.descriptors,
            octaves: orb.octaves,
        }
    }

    /// Ours against kornia's; only where kornia blurs as we do (its AVX2 path,
    /// [`smoothing::gaussian_7x7_u8`]).
    fn assert_same(ours: &OrbKeypoints, theirs: &OrbKeypoints) {
        if !smoothing::kornia_blurs_with_avx2() {
            return;
        }
        assert_eq!(ours.keypoints_xy, theirs.keypoints_xy);
        let bits = |angles: &[f32]| angles.iter().map(|a| a.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&ours.orientations), bits(&theirs.orientations));
        assert_eq!(ours.descriptors, theirs.descriptors);
        assert_eq!(ours.octaves, theirs.octaves);
    }

    #[test]
    fn a_dark_or_tiny_image_has_no_features() {
        let dark = Image::from_size_val(
            ImageSize {
                width: 120,
                height: 90,
            },
            0u8,
        )
        .unwrap();
        assert!(detect_and_describe(&dark, 500).keypoints_xy.is_empty());
        let tiny = Image::from_size_val(
            ImageSize {
                width: 3,
                height: 2,
            },
            200u8,
        )
        .unwrap();
        assert!(detect_and_describe(&tiny, 500).keypoints_xy.is_empty());
    }

    #[test]
    fn the_level_budgets_sum_to_the_wanted_count() {
        for wanted in [100, 500, 2000] {
            assert_eq!(level_budgets(wanted).iter().sum::<usize>(), wanted);
        }
    }

    proptest! {
        /// The moments in packed registers are the scalar sums, on images with dark
        /// stretches and bright pixels (the largest products).
        #[test]
        fn packed_moments_are_the_scalar_sums(
            width in 32usize..80,
            height in 31usize..80,
            seed in any::<u64>(),
            at in any::<(u16, u16)>(),
        ) {
            let pixels = crate::matching::test_pixels::sparse_pixels(seed, width * height, 2);
            let reach = ORIENTATION_RADIUS as usize;
            let row = reach + usize::from(at.0) % (height - 2 * reach);
            let col = WINDOW_LEFT + usize::from(at.1) % (width - WINDOW + 1);
            prop_assert_eq!(
                moments(&pixels, width, row, col),
                moments_scalar(&pixels, width, row, col)
            );
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(48))]

        /// Wall images of random walls: kornia's features, keypoint for keypoint.
        #[test]
        fn wall_images_give_kornias_features(
            walls in proptest::collection::vec((0usize..150, 0usize..150, 1usize..60, any::<bool>()), 1..25),
            wanted in prop_oneof![Just(500usize), 20usize..800],
        ) {
            let mut grid = LocalGrid::unknown(GridGeometry::new(0.1, 8.0));
            for (row, col, length, along_rows) in walls {
                for step in 0..length {
                    let (r, c) = if along_rows { (row + step, col) } else { (row, col + step) };
                    if r < grid.size() && c < grid.size() {
                        grid.set(r, c, Cell::Occupied);
                    }
                }
            }
            let image = wall_image(&grid).image;
            assert_same(&detect_and_describe(&image, wanted), &kornia(&image, wanted));
        }

        /// Textured images (many FAST corners, so the quadtree splits deeply, and the
        /// fallback threshold on faint ones): kornia's features.
        #[test]
        fn textured_images_give_kornias_features(
            width in 20usize..160,
            height in 20usize..160,
            contrast in prop_oneof![Just(255u32), 6u32..40],
            seed in any::<u64>(),
            wanted in 10usize..600,
        ) {
            let pixels: Vec<u8> = random_words(seed, width * height)
                .map(|word| (100 + (word % u64::from(contrast)) as u32).min(255) as u8)
                .collect();
            let image = Image::new(ImageSize { width, height }, pixels).unwrap();
            let theirs = kornia(&image, wanted);
            if contrast == 255 && width.min(height) >= 60 {
                prop_assert!(theirs.keypoints_xy.len() >= wanted.min(50) / 2);
            }
            assert_same(&detect_and_describe(&image, wanted), &theirs);
        }
    }
}
