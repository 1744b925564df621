//! Feature detectors on our grids: kornia-imgproc's ORB, which the mapper uses, against
//! imageproc's oriented FAST with BRIEF. Both feed the same matcher (Hamming 2-NN with the
//! ratio test, Algorithm 1, ICP refinement, fitness gate) on the Table IV pairs of one world,
//! so only the detector and descriptor differ.
//!
//! ```text
//! cargo run --release -p prism-eval --features imageproc --example detector_comparison [WORLD]
//! ```
//!
//! `WORLD` is a world spec as `sim` takes it (default `procedural:0`). imageproc is an optional
//! dependency: the tests and the tool do not build it.

use image::GrayImage;
use imageproc::binary_descriptors::brief::{TestPair, brief};
use imageproc::corners::oriented_fast;
use imageproc::point::Point;
use prism_eval::matching::{MatchPair, sample_pairs};
use prism_sim::config::SimConfig;
use prism_sim::tour::Tour;
use prism_topomap::config::Config;
use prism_topomap::grid::LocalGrid;
use prism_topomap::matching::ScanMatcher;
use prism_topomap::matching::features::{Features, metric_point};
use prism_topomap::matching::wall_image::wall_image;
use prism_topomap::pose::Pose2;
use rand::{Rng, SeedableRng};
use std::time::Instant;

/// A returned transform within this of the truth is correct (as in Table IV), metres.
const CORRECT_DISTANCE: f64 = 0.5;
/// BRIEF's 31-pixel patch needs keypoints this far from the image border, pixels.
const BRIEF_BORDER: u32 = 17;
/// Side of BRIEF's patch, pixels.
const BRIEF_PATCH: u32 = 31;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let spec = std::env::args()
        .nth(1)
        .unwrap_or_else(|| "procedural:0".into());
    let sim = SimConfig::default();
    let world = prism_sim::world::spec::load(&spec, None, sim.max_clutter_per_room, sim.seed)?;
    let tour = Tour::explore(&world)?;
    let config = Config::default();
    let pairs = sample_pairs(&world, &tour, &sim, &config);
    println!("{} pairs from {}", pairs.len(), world.name());
    let matcher = ScanMatcher::new(config.scan_matching.clone());
    let max_features = config.scan_matching.max_features;
    let test_pairs = brief_test_pairs(256, 7);
    let kornia = |grid: &LocalGrid| matcher.features(grid);
    let imageproc = |grid: &LocalGrid| imageproc_features(grid, max_features, &test_pairs);
    println!(
        "| detector | precision | recall@IoU>0.5 | recall@IoU>0.25 | returned | features per grid | ms per pair (median) |"
    );
    println!("|---|---|---|---|---|---|---|");
    for (name, detect) in [
        (
            "kornia-imgproc ORB (oriented FAST + rotated BRIEF)",
            &kornia as &dyn Fn(&LocalGrid) -> Features,
        ),
        ("imageproc oriented FAST + BRIEF (unsteered)", &imageproc),
    ] {
        println!("{}", evaluate(name, &pairs, &matcher, detect));
    }
    Ok(())
}

/// The detector's features of both grids of every pair, matched; one Markdown row.
fn evaluate(
    name: &str,
    pairs: &[MatchPair],
    matcher: &ScanMatcher,
    detect: &dyn Fn(&LocalGrid) -> Features,
) -> String {
    let (mut returned, mut correct, mut features) = (0usize, 0usize, 0usize);
    let mut recall = [(0usize, 0usize); 2];
    let mut times = Vec::with_capacity(pairs.len());
    for pair in pairs {
        let (location, current) = (pair.location.unpack(), pair.current.unpack());
        let started = Instant::now();
        let (location_features, current_features) = (detect(&location), detect(&current));
        let estimate: Option<Pose2> = matcher
            .align_features(&current, &current_features, &location, &location_features)
            .ok()
            .map(|a| a.candidate_from_reference);
        times.push(started.elapsed().as_secs_f64() * 1e3);
        features += location_features.len() + current_features.len();
        let hit = estimate.is_some_and(|e| e.distance_to(&pair.truth) < CORRECT_DISTANCE);
        returned += usize::from(estimate.is_some());
        correct += usize::from(hit);
        for (slot, threshold) in recall.iter_mut().zip([0.5, 0.25]) {
            if pair.iou > threshold {
                slot.0 += 1;
                slot.1 += usize::from(hit);
            }
        }
    }
    times.sort_by(f64::total_cmp);
    let share = |part: usize, whole: usize| part as f64 / whole.max(1) as f64;
    format!(
        "| {name} | {:.3} | {:.3} | {:.3} | {returned} | {:.0} | {:.1} |",
        share(correct, returned),
        share(recall[0].1, recall[0].0),
        share(recall[1].1, recall[1].0),
        share(features, 2 * pairs.len()),
        times.get(times.len() / 2).copied().unwrap_or(0.0),
    )
}

/// imageproc's ORB keypoints (oriented FAST-9, the strongest `max_features`) with its BRIEF
/// descriptors, which imageproc does not steer by the keypoint orientation.
fn imageproc_features(grid: &LocalGrid, max_features: usize, test_pairs: &[TestPair]) -> Features {
    let wall = wall_image(grid);
    let (width, height) = (wall.image.width() as u32, wall.image.height() as u32);
    if width <= 2 * BRIEF_BORDER || height <= 2 * BRIEF_BORDER {
        return Features::default();
    }
    let Some(image) = GrayImage::from_raw(width, height, wall.image.as_slice().to_vec()) else {
        return Features::default();
    };
    let corners = oriented_fast(&image, None, max_features, BRIEF_BORDER, Some(0));
    let keypoints: Vec<Point<u32>> = corners
        .iter()
        .map(|c| Point::new(c.corner.x, c.corner.y))
        .collect();
    let test_pairs = test_pairs.to_vec();
    let Ok((descriptors, _)) = brief(&image, &keypoints, 256, Some(&test_pairs)) else {
        return Features::default();
    };
    let geometry = grid.geometry();
    let mut features = Features::default();
    for descriptor in descriptors {
        let mut bytes = [0u8; 32];
        for (chunk, bits) in bytes.chunks_mut(16).zip(&descriptor.bits) {
            chunk.copy_from_slice(&bits.to_le_bytes());
        }
        let (col, row) = (descriptor.corner.x as f32, descriptor.corner.y as f32);
        features
            .points
            .push(metric_point(&geometry, wall.origin, col, row));
        features.descriptors.push(bytes);
    }
    features
}

/// `length` BRIEF test pairs drawn, seeded, from an isotropic Gaussian over the patch (σ = 6.6
/// pixels, as imageproc draws them), shared by every grid so descriptors compare.
fn brief_test_pairs(length: usize, seed: u64) -> Vec<TestPair> {
    let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
    let centre = BRIEF_PATCH as f64 / 2.0;
    let mut draw = || loop {
        // Box–Muller: a standard normal from two uniforms.
        let (u, v): (f64, f64) = (rng.random::<f64>().max(1e-12), rng.random());
        let sample = centre + 6.6 * (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos();
        if (0.0..BRIEF_PATCH as f64).contains(&sample) {
            return sample as u32;
        }
    };
    (0..length)
        .map(|_| TestPair {
            p0: Point::new(draw(), draw()),
            p1: Point::new(draw(), draw()),
        })
        .collect()
}
