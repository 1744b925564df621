//! RANSAC on nearest-neighbour correspondences + ICP, the global baseline of Table IV (after
//! the FPFH + RANSAC + ICP pipelines that the paper compares with, written for 2D grids).
//!
//! Each keypoint (a subsample of the occupied cells) gets a rotation-invariant local
//! descriptor: the histogram of distances to the occupied points within
//! [`DESCRIPTOR_RADIUS`], in [`DESCRIPTOR_BINS`] rings, normalised. Every current keypoint is
//! paired with the location keypoint nearest in descriptor space (L2). RANSAC draws two pairs,
//! fits the rigid transform, counts the pairs it maps within [`RANSAC_INLIER`], keeps the best
//! of [`RANSAC_ITERATIONS`], and ICP refines it.

use super::icp::{icp, rigid_fit};
use super::nearest::NearestPoints;
use prism_topomap::Pose2;
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

const DESCRIPTOR_RADIUS: f64 = 2.0;
const DESCRIPTOR_BINS: usize = 10;
const KEYPOINTS: usize = 300;
const RANSAC_ITERATIONS: usize = 1000;
const RANSAC_INLIER: f64 = 0.3;
const MIN_RANSAC_INLIERS: usize = 8;

/// Global registration of `current` onto `location` (both occupied-point sets); `None` when
/// RANSAC finds no consensus or ICP does not accept the result.
pub fn ransac_icp(
    current: &[[f64; 2]],
    location: &[[f64; 2]],
    location_index: &NearestPoints,
    seed: u64,
) -> Option<Pose2> {
    let current_keys = subsample(current, KEYPOINTS);
    let location_keys = subsample(location, KEYPOINTS);
    if current_keys.len() < 3 || location_keys.len() < 3 {
        return None;
    }
    let current_index = NearestPoints::new(current);
    let describe = |points: &[[f64; 2]], index: &NearestPoints| -> Vec<[f32; DESCRIPTOR_BINS]> {
        points.iter().map(|p| descriptor(*p, index)).collect()
    };
    let current_descriptors = describe(&current_keys, &current_index);
    let location_descriptors = describe(&location_keys, location_index);
    let pairs: Vec<([f64; 2], [f64; 2])> = current_keys
        .iter()
        .zip(&current_descriptors)
        .filter_map(|(p, d)| {
            let best = location_descriptors
                .iter()
                .enumerate()
                .map(|(k, e)| (k, distance(d, e)))
                .min_by(|a, b| a.1.total_cmp(&b.1))?;
            Some((*p, location_keys[best.0]))
        })
        .collect();
    let mut rng = StdRng::seed_from_u64(seed);
    let mut best: Option<(Pose2, usize)> = None;
    for _ in 0..RANSAC_ITERATIONS {
        let (a, b) = (
            rng.random_range(0..pairs.len()),
            rng.random_range(0..pairs.len()),
        );
        if a == b {
            continue;
        }
        let Some(model) = rigid_fit(&[pairs[a], pairs[b]]) else {
            continue;
        };
        let inliers = pairs
            .iter()
            .filter(|(p, q)| {
                let m = model.transform_point(*p);
                (m[0] - q[0]).hypot(m[1] - q[1]) <= RANSAC_INLIER
            })
            .count();
        if best.is_none_or(|(_, n)| inliers > n) {
            best = Some((model, inliers));
        }
    }
    let (model, inliers) = best?;
    if inliers < MIN_RANSAC_INLIERS {
        return None;
    }
    icp(current, location_index, model)
}

fn subsample(points: &[[f64; 2]], count: usize) -> Vec<[f64; 2]> {
    let step = points.len().div_ceil(count.max(1)).max(1);
    points.iter().step_by(step).copied().collect()
}

fn descriptor(point: [f64; 2], index: &NearestPoints) -> [f32; DESCRIPTOR_BINS] {
    let mut histogram = [0f32; DESCRIPTOR_BINS];
    for neighbour in index.within(point, DESCRIPTOR_RADIUS) {
        let d = (neighbour[0] - point[0]).hypot(neighbour[1] - point[1]);
        let bin = ((d / DESCRIPTOR_RADIUS) * DESCRIPTOR_BINS as f64) as usize;
        histogram[bin.min(DESCRIPTOR_BINS - 1)] += 1.0;
    }
    let total: f32 = histogram.iter().sum();
    if total > 0.0 {
        histogram.iter_mut().for_each(|h| *h /= total);
    }
    histogram
}

fn distance(a: &[f32; DESCRIPTOR_BINS], b: &[f32; DESCRIPTOR_BINS]) -> f32 {
    a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum()
}
