//! Feature detection on wall images, wrapped behind our own types so that the detector crate
//! (kornia-imgproc 0.2) can change without touching the matcher.
//!
//! - ORB (oriented FAST + rotated BRIEF, 8-level pyramid) for matching without a guess.
//! - Harris corners, non-maximum suppressed, with **unsteered** BRIEF descriptors for matching
//!   with an initial guess (the grids are pre-aligned, so orientation would only add noise).
//!
//! Keypoints are returned as metric points of the grid frame.

use super::wall_image::WallImage;
use crate::grid::GridGeometry;
use kornia_image::{Image, ImageSize};
use kornia_imgproc::features::{HarrisResponse, OrbDetector};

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
    let image = &wall_image.image;
    let detector = OrbDetector {
        n_keypoints: max_features,
        ..OrbDetector::default()
    };
    let Ok(orb) = detector.detect_and_extract_u8(image) else {
        return Features::default();
    };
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
    let size = image.size();
    let Ok(mut response) = Image::<f32, 1>::from_size_val(size, 0.0) else {
        return Features::default();
    };
    if HarrisResponse::new(size)
        .with_k(HARRIS_K)
        .compute_u8(image, &mut response)
        .is_err()
    {
        return Features::default();
    }
    let corners = strongest_local_maxima(response.as_slice(), size, max_features);
    if corners.is_empty() {
        return Features::default();
    }
    let pixels: Vec<f32> = image
        .as_slice()
        .iter()
        .map(|p| f32::from(*p) / 255.0)
        .collect();
    let Ok(image_f32) = Image::<f32, 1>::new(size, pixels) else {
        return Features::default();
    };
    let detector = OrbDetector {
        n_scales: 1,
        ..OrbDetector::default()
    };
    let keypoints: Vec<(f32, f32)> = corners
        .iter()
        .map(|(row, col)| (*row as f32, *col as f32))
        .collect();
    let scales = vec![1.0; keypoints.len()];
    let orientations = vec![0.0; keypoints.len()];
    let Ok((descriptors, computed)) =
        detector.extract(&image_f32, &keypoints, &scales, &orientations)
    else {
        return Features::default();
    };
    // `extract` returns descriptors only for keypoints it could compute, in order.
    let mut features = Features::default();
    let mut next_descriptor = descriptors.into_iter();
    for ((row, col), ok) in corners.iter().zip(computed) {
        if !ok {
            continue;
        }
        let Some(descriptor) = next_descriptor.next() else {
            break;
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

/// Pixels `(row, col)` whose response is a strict local maximum in a `(2·NMS_RADIUS+1)²`
/// window and above the relative threshold, strongest first, at most `limit`.
fn strongest_local_maxima(response: &[f32], size: ImageSize, limit: usize) -> Vec<(usize, usize)> {
    let (width, height) = (size.width, size.height);
    let strongest = response.iter().copied().fold(0.0f32, f32::max);
    if strongest <= 0.0 {
        return Vec::new();
    }
    let threshold = HARRIS_RELATIVE_THRESHOLD * strongest;
    let mut maxima = Vec::new();
    for row in NMS_RADIUS..height.saturating_sub(NMS_RADIUS) {
        for col in NMS_RADIUS..width.saturating_sub(NMS_RADIUS) {
            let value = response[row * width + col];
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
