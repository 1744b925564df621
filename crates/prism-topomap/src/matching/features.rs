//! Feature detection on wall images, behind our own types so that the detector crate
//! (kornia-imgproc 0.2, whose FAST and blur are used, and whose Harris response
//! [`super::harris`] gives value for value) can change without touching the matcher.
//!
//! - ORB (oriented FAST + rotated BRIEF, 8-level pyramid, [`super::orb`]) for matching without
//!   a guess.
//! - Harris corners, non-maximum suppressed, with **unsteered** BRIEF descriptors
//!   ([`super::brief`]) for matching with an initial guess (the grids are pre-aligned, so
//!   orientation would only add noise).
//!
//! Keypoints are returned as metric points of the grid frame.

use super::wall_image::{WallImage, bounding_box, lit_box_within};
use super::{brief, harris, smoothing};
use crate::grid::GridGeometry;
use kornia_image::{Image, ImageSize};

/// A 256-bit BRIEF descriptor.
pub type BinaryDescriptor = [u8; 32];

/// Keypoints (metric, grid frame) and their descriptors, index-aligned.
#[derive(Clone, Debug, Default)]
pub struct Features {
    /// Keypoint positions `[x, y]`, metres, in the grid frame.
    pub points: Vec<[f64; 2]>,
    /// One descriptor per keypoint.
    pub descriptors: Vec<BinaryDescriptor>,
    /// Keypoint orientations (ORB's intensity centroid), radians, in the grid frame: a grid
    /// turned by `θ` turns them by `θ`. Zero for unsteered corners.
    pub angles: Vec<f64>,
    /// Pyramid level each keypoint was found at (0 for corners).
    pub octaves: Vec<u8>,
}

impl Features {
    /// Number of features.
    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// True when there are no features.
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }
}

/// Harris sensitivity `k` (OpenCV's and the reference's 0.04).
const HARRIS_K: f32 = 0.04;
/// A corner's response must reach this share of the image's strongest response.
const HARRIS_RELATIVE_THRESHOLD: f32 = 0.01;
/// Non-maximum suppression half-window, pixels.
const NMS_RADIUS: usize = 2;

/// The metric point (grid frame) of pixel `(col, row)` of a wall image whose pixel `(0, 0)`
/// is grid cell `origin`.
pub fn metric_point(
    geometry: &GridGeometry,
    origin: (usize, usize),
    col: f32,
    row: f32,
) -> [f64; 2] {
    let radius = geometry.radius();
    [
        (f64::from(row) + origin.0 as f64 + 0.5) * geometry.resolution - radius,
        (f64::from(col) + origin.1 as f64 + 0.5) * geometry.resolution - radius,
    ]
}

/// ORB features of a wall image.
pub fn orb_features(
    wall_image: &WallImage,
    geometry: &GridGeometry,
    max_features: usize,
) -> Features {
    let orb = super::orb::detect_and_describe(&wall_image.image, max_features);
    Features {
        points: orb
            .keypoints_xy
            .iter()
            .map(|[col, row]| metric_point(geometry, wall_image.origin, *col, *row))
            .collect(),
        descriptors: orb.descriptors,
        // kornia measures the angle from the column axis towards the row axis; the grid
        // frame has x along rows and y along columns.
        angles: orb
            .orientations
            .iter()
            .map(|a| crate::pose::wrap_angle(std::f64::consts::FRAC_PI_2 - f64::from(*a)))
            .collect(),
        octaves: orb.octaves,
    }
}

/// Harris corners of a wall image, strongest first, with unsteered BRIEF descriptors.
pub fn corner_features(
    wall_image: &WallImage,
    geometry: &GridGeometry,
    max_features: usize,
) -> Features {
    let image = &wall_image.image;
    let corners = harris_corners(wall_image, max_features);
    if corners.is_empty() {
        return Features::default();
    }
    let descriptors = corner_descriptors(image, &corners);
    let mut features = Features::default();
    for ((row, col), descriptor) in corners.iter().zip(descriptors) {
        let Some(descriptor) = descriptor else {
            continue;
        };
        features.points.push(metric_point(
            geometry,
            wall_image.origin,
            *col as f32,
            *row as f32,
        ));
        features.descriptors.push(descriptor);
        features.angles.push(0.0);
        features.octaves.push(0);
    }
    features
}

/// The corners' unsteered BRIEF descriptors ([`super::brief`] on the image smoothed as
/// kornia's extractor smooths it, [`smoothing`], intensities in [0, 1]), `None` within
/// [`brief::BORDER`] of the image's border (kornia's border rule). Each group of nearby
/// corners ([`nearby_groups`]) gets the crop around it, that pad wider, so the blur covers the
/// corners' neighbourhoods rather than the bounding box of all of them. A descriptor reads
/// only pixels within that pad of its corner, so every grouping gives the whole image's
/// descriptors.
fn corner_descriptors(
    image: &Image<u8, 1>,
    corners: &[(usize, usize)],
) -> Vec<Option<BinaryDescriptor>> {
    let mut descriptors = vec![None; corners.len()];
    for group in nearby_groups(corners, 2 * Crop::DESCRIPTOR_PAD) {
        let members: Vec<(usize, usize)> = group.iter().map(|i| corners[*i]).collect();
        let crop = Crop::around(&members, Crop::DESCRIPTOR_PAD, image.size());
        let smoothed = crop.smoothed_intensities(image);
        for (index, (row, col)) in group.iter().zip(members) {
            let pixel = (row - crop.rows.start, col - crop.cols.start);
            descriptors[*index] = brief::describe(&smoothed, crop.cols.len(), pixel, 0.0);
        }
    }
    descriptors
}

/// The corners (indices, ascending) in groups, one per square cell of `cell` pixels that
/// holds any.
fn nearby_groups(corners: &[(usize, usize)], cell: usize) -> Vec<Vec<usize>> {
    let mut cells: std::collections::BTreeMap<(usize, usize), Vec<usize>> = Default::default();
    for (index, (row, col)) in corners.iter().enumerate() {
        cells
            .entry((row / cell, col / cell))
            .or_default()
            .push(index);
    }
    cells.into_values().collect()
}

/// Harris corners of a wall image (pixel `(row, col)`), strongest first, at most `limit`
/// ([`strongest_local_maxima`]). The response is computed over the crop around the lit
/// pixels only ([`Crop::HARRIS_PAD`]): a wall image is mostly dark, and the response of a
/// pixel whose 5×5 neighbourhood is dark is zero, which neither sets the threshold nor is a
/// maximum above it. So the corners are those of the whole image.
fn harris_corners(wall_image: &WallImage, limit: usize) -> Vec<(usize, usize)> {
    let image = &wall_image.image;
    let size = image.size();
    let lit = wall_image
        .dark_outside
        .as_ref()
        .and_then(|window| lit_box_within(image.as_slice(), size, window, Crop::HARRIS_PAD));
    let Some((rows, cols)) = lit else {
        return Vec::new();
    };
    let crop = Crop { rows, cols };
    let crop_size = crop.size();
    let pixels = crop.values(image, |p| p);
    let response = harris::harris_response(&pixels, crop_size.width, crop_size.height, HARRIS_K);
    let Some(response) = response else {
        return Vec::new();
    };
    strongest_local_maxima(&response, crop_size, limit)
        .into_iter()
        .map(|(row, col)| (row + crop.rows.start, col + crop.cols.start))
        .collect()
}

/// A rectangle of an image: the pixels that a detector step needs, so that it runs over a
/// fraction of a mostly dark wall image with the results of the whole image.
struct Crop {
    rows: std::ops::Range<usize>,
    cols: std::ops::Range<usize>,
}

impl Crop {
    /// Pad around the lit pixels for the Harris response: two pixels of Sobel and window
    /// sum, and the non-maximum suppression's two.
    const HARRIS_PAD: usize = 4;

    /// Pad around the corners for their descriptors. The crop is blurred (7×7, σ = 2) before
    /// the BRIEF pattern is sampled; the descriptors of the crop are those of the whole image,
    /// bit for bit: BRIEF samples lie within 13 pixels of their keypoint and each blurred
    /// sample reads 3 more, so no sample's blur reaches a side cut inside the image; keypoints
    /// within [`brief::BORDER`] of the border are dropped, as kornia's extractor drops them,
    /// and a cut side lies this far from every corner, while a side at the image border is the
    /// same border.
    const DESCRIPTOR_PAD: usize = brief::BORDER;

    /// The bounding box of `pixels` (row, column), `pad` wider on every side within the
    /// image; `None` when there are none.
    fn spanning(
        pixels: impl Iterator<Item = (usize, usize)>,
        pad: usize,
        size: ImageSize,
    ) -> Option<Self> {
        bounding_box(pixels, pad, size).map(|(rows, cols)| Self { rows, cols })
    }

    /// [`Self::spanning`] the corners (at least one).
    fn around(corners: &[(usize, usize)], pad: usize, size: ImageSize) -> Self {
        Self::spanning(corners.iter().copied(), pad, size).unwrap_or(Self {
            rows: 0..size.height,
            cols: 0..size.width,
        })
    }

    fn size(&self) -> ImageSize {
        ImageSize {
            width: self.cols.len(),
            height: self.rows.len(),
        }
    }

    fn values<T>(&self, image: &Image<u8, 1>, value: impl Fn(u8) -> T) -> Vec<T> {
        let width = image.size().width;
        let mut values = Vec::with_capacity(self.rows.len() * self.cols.len());
        for row in self.rows.clone() {
            let line = &image.as_slice()[row * width..][self.cols.clone()];
            values.extend(line.iter().map(|p| value(*p)));
        }
        values
    }

    /// The crop of `image` as intensities in [0, 1], smoothed for the descriptors.
    fn smoothed_intensities(&self, image: &Image<u8, 1>) -> Vec<f32> {
        let intensities = self.values(image, |p| f32::from(p) / 255.0);
        smoothing::gaussian_7x7(&intensities, self.cols.len())
    }
}

/// The largest of `values` (at least 0), in eight interleaved running maxima that the
/// compiler vectorises rather than one chain of comparisons; the maximum of a set does not
/// depend on the order it is taken in.
fn largest(values: &[f32]) -> f32 {
    let mut lanes = [0.0f32; 8];
    let chunks = values.chunks_exact(lanes.len());
    let tail = chunks.remainder();
    for chunk in chunks {
        for (lane, value) in lanes.iter_mut().zip(chunk) {
            *lane = lane.max(*value);
        }
    }
    lanes
        .into_iter()
        .chain(tail.iter().copied())
        .fold(0.0, f32::max)
}

/// Pixels `(row, col)` whose response is a strict local maximum in a `(2·NMS_RADIUS+1)²`
/// window and above the relative threshold, strongest first, at most `limit`.
fn strongest_local_maxima(response: &[f32], size: ImageSize, limit: usize) -> Vec<(usize, usize)> {
    let (width, height) = (size.width, size.height);
    let strongest = largest(response);
    if strongest <= 0.0 {
        return Vec::new();
    }
    let threshold = HARRIS_RELATIVE_THRESHOLD * strongest;
    let mut maxima = Vec::new();
    for row in NMS_RADIUS..height.saturating_sub(NMS_RADIUS) {
        let line = &response[row * width..][..width];
        // Most rows of a wall image's response hold no value above the threshold.
        if !line
            .iter()
            .fold(false, |any, value| any | (*value > threshold))
        {
            continue;
        }
        let inner = NMS_RADIUS..width.saturating_sub(NMS_RADIUS);
        let values = line.get(inner.clone()).unwrap_or_default();
        for (col, &value) in inner.zip(values) {
            if value <= threshold {
                continue;
            }
            let mut is_max = true;
            'window: for r in row - NMS_RADIUS..=row + NMS_RADIUS {
                for c in col - NMS_RADIUS..=col + NMS_RADIUS {
                    let other = response[r * width + c];
                    // Ties are broken by scan order so that plateaus keep one pixel.
                    if other > value || (other == value && (r, c) < (row, col)) {
                        is_max = false;
                        break 'window;
                    }
                }
            }
            if is_max {
                maxima.push((value, row, col));
            }
        }
    }
    maxima.sort_by(|a, b| b.0.total_cmp(&a.0));
    maxima.truncate(limit);
    maxima.into_iter().map(|(_, row, col)| (row, col)).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grid::{Cell, GridGeometry, LocalGrid};
    use crate::matching::wall_image::wall_image;
    use kornia_imgproc::features::{HarrisResponse, OrbDetector};
    use proptest::prelude::*;

    #[test]
    fn responses_narrower_than_the_suppression_window_have_no_maxima() {
        for (width, height) in [(1, 9), (3, 9), (9, 3), (2 * NMS_RADIUS, 9)] {
            let response = vec![1.0f32; width * height];
            let size = ImageSize { width, height };
            assert!(strongest_local_maxima(&response, size, 10).is_empty());
        }
    }

    /// The plain computation: kornia's extractor over the whole wall image.
    fn descriptors_of_whole_image(
        wall_image: &WallImage,
        corners: &[(usize, usize)],
    ) -> Vec<BinaryDescriptor> {
        let image = &wall_image.image;
        let pixels = image.as_slice().iter().map(|p| f32::from(*p) / 255.0);
        let image_f32 = Image::<f32, 1>::new(image.size(), pixels.collect()).unwrap();
        let keypoints: Vec<(f32, f32)> = corners
            .iter()
            .map(|(row, col)| (*row as f32, *col as f32))
            .collect();
        let ones = vec![1.0; keypoints.len()];
        let zeros = vec![0.0; keypoints.len()];
        let detector = OrbDetector {
            n_scales: 1,
            ..OrbDetector::default()
        };
        detector
            .extract(&image_f32, &keypoints, &ones, &zeros)
            .unwrap()
            .0
    }

    proptest! {
        /// Walls anywhere in the grid, up to its border: the corners and descriptors of the
        /// crops are those of the whole image, keypoint for keypoint.
        #[test]
        fn cropped_corners_and_descriptors_are_those_of_the_whole_image(
            walls in proptest::collection::vec((0usize..120, 0usize..120, 1usize..40, any::<bool>()), 1..12),
        ) {
            let mut grid = LocalGrid::unknown(GridGeometry::new(0.1, 6.0));
            for (row, col, length, along_rows) in walls {
                for step in 0..length {
                    let (r, c) = if along_rows { (row + step, col) } else { (row, col + step) };
                    if r < grid.size() && c < grid.size() {
                        grid.set(r, c, Cell::Occupied);
                    }
                }
            }
            let image = wall_image(&grid);
            let features = corner_features(&image, &grid.geometry(), 500);
            let mut response = Image::<f32, 1>::from_size_val(image.image.size(), 0.0).unwrap();
            HarrisResponse::new(image.image.size())
                .with_k(HARRIS_K)
                .compute_u8(&image.image, &mut response)
                .unwrap();
            let corners = strongest_local_maxima(response.as_slice(), image.image.size(), 500);
            prop_assert_eq!(&harris_corners(&image, 500), &corners);
            prop_assert_eq!(features.descriptors, descriptors_of_whole_image(&image, &corners));
        }

        /// The groups partition the corners, each within one cell.
        #[test]
        fn nearby_groups_partition_the_corners(
            corners in proptest::collection::vec((0usize..300, 0usize..300), 0..60),
        ) {
            let groups = nearby_groups(&corners, 40);
            let mut all: Vec<usize> = groups.iter().flatten().copied().collect();
            all.sort_unstable();
            prop_assert_eq!(all, (0..corners.len()).collect::<Vec<_>>());
            for group in &groups {
                let cell = |i: &usize| (corners[*i].0 / 40, corners[*i].1 / 40);
                prop_assert!(group.iter().all(|i| cell(i) == cell(&group[0])));
            }
        }
    }
}
