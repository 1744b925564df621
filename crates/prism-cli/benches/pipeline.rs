//! Benchmarks of the pipeline's steps on real scans (issue 17): grid ray casting, packing,
//! overlap and warping, a pair's fitness and dense refinement, the wall image, ORB and corner features, descriptor matching, a whole pair by
//! Algorithm 1 and along an edge, Scan Context, and `Mapper::update` over the first frames of
//! a real log. `cargo bench -p prism-cli` (release profile); criterion prints the median of
//! each. The scans are two frames, 1 m apart, of the Intel excerpt that the tests use
//! (`tests/fixtures`, the first 300 frames of the Intel log).

use criterion::{BatchSize, Criterion, criterion_group, criterion_main};
use prism_cli::run_log::{self, OdometrySource};
use prism_io::carmen::LogKind;
use prism_topomap::matching::{ScanMatcher, correspondences, fitness, refine, wall_image};
use prism_topomap::odometry_noise::NoiseLevel;
use prism_topomap::{Config, Frame, LocalGrid, Mapper, PackedGrid, Pose2, place};
use std::hint::black_box;
use std::path::PathBuf;

/// Frames of the log that `Mapper::update` is measured over.
const UPDATE_FRAMES: usize = 60;

fn intel_frames() -> Option<Vec<Frame>> {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures/intel-excerpt-corrected.log.gz");
    let source = OdometrySource {
        kind: LogKind::Corrected,
        noise: NoiseLevel::Large,
        seed: 0,
    };
    let loaded = run_log::load(&path, source, &Config::default().clock).ok()?;
    Some(loaded.in_memory().to_vec())
}

/// Two frames about a metre apart and their relative pose (the reference's).
fn pair(frames: &[Frame]) -> Option<(&Frame, &Frame, Pose2)> {
    let first = frames.get(100)?;
    let start = first.truth?;
    let second = frames[101..]
        .iter()
        .find(|f| f.truth.is_some_and(|t| t.distance_to(&start) >= 1.0))?;
    Some((first, second, start.between(&second.truth?)))
}

fn benchmarks(c: &mut Criterion) {
    let Some(frames) = intel_frames() else {
        return;
    };
    let Some((a, b, b_from_a_truth)) = pair(&frames) else {
        eprintln!("the Intel log has too few frames: no benchmark runs");
        return;
    };
    let config = Config::default();
    let grid_a = LocalGrid::from_range(&a.range, &config.grid);
    let grid_b = LocalGrid::from_range(&b.range, &config.grid);
    let global = ScanMatcher::new(config.scan_matching.clone());
    let along_edge = ScanMatcher::new(config.scan_matching_along_edge.clone());
    let (orb_a, orb_b) = (global.features(&grid_a), global.features(&grid_b));
    let corners_b = along_edge.features(&grid_b);
    let a_from_b = b_from_a_truth.inverse();

    c.bench_function("grid/ray casting", |bench| {
        bench.iter(|| LocalGrid::from_range(black_box(&a.range), &config.grid))
    });
    let packed = PackedGrid::pack(&grid_a);
    c.bench_function("grid/pack", |bench| {
        bench.iter(|| PackedGrid::pack(black_box(&grid_a)))
    });
    c.bench_function("grid/unpack", |bench| {
        bench.iter(|| black_box(&packed).unpack())
    });
    c.bench_function("grid/coverage", |bench| {
        bench.iter(|| grid_a.coverage_of(black_box(&grid_b), a_from_b))
    });
    c.bench_function("grid/warp", |bench| {
        bench.iter(|| black_box(&grid_a).warped(b_from_a_truth))
    });
    c.bench_function("matching/fitness", |bench| {
        bench.iter(|| fitness::fitness(black_box(&grid_a), &grid_b, b_from_a_truth))
    });
    c.bench_function("matching/dense refinement", |bench| {
        bench.iter(|| refine::refine_with_constraint(black_box(&grid_a), &grid_b, b_from_a_truth))
    });
    c.bench_function("matching/wall image", |bench| {
        bench.iter(|| wall_image::wall_image(black_box(&grid_a)))
    });
    c.bench_function("matching/ORB features", |bench| {
        bench.iter(|| global.features(black_box(&grid_a)))
    });
    c.bench_function("matching/corner features", |bench| {
        bench.iter(|| along_edge.features(black_box(&grid_a)))
    });
    let ratio = config.scan_matching.ratio_test;
    c.bench_function("matching/ORB descriptor matching", |bench| {
        bench.iter(|| correspondences::orb_matches(black_box(&orb_a), &orb_b, ratio, None))
    });
    c.bench_function(
        "matching/pair by Algorithm 1 (ORB, features cached)",
        |bench| bench.iter(|| global.align_features(black_box(&grid_a), &orb_a, &grid_b, &orb_b)),
    );
    c.bench_function(
        "matching/pair along an edge (corners, guess off by the odometry)",
        |bench| {
            let guess = b.odom_from_base.between(&a.odom_from_base);
            bench.iter(|| {
                along_edge.align_with_guess(black_box(&grid_a), &grid_b, &corners_b, guess)
            })
        },
    );
    let recognizer = place::recognizer(&config);
    c.bench_function("place/Scan Context", |bench| {
        bench.iter(|| recognizer.describe(black_box(&a.range), &[]))
    });
    let mut group = c.benchmark_group("mapper");
    group.sample_size(10);
    group.bench_function(
        format!("update over {UPDATE_FRAMES} Intel frames"),
        |bench| {
            bench.iter_batched(
                || Mapper::new(config.clone()),
                |mut mapper| {
                    for frame in &frames[..UPDATE_FRAMES.min(frames.len())] {
                        let _ = black_box(mapper.update(frame));
                    }
                    mapper
                },
                BatchSize::LargeInput,
            )
        },
    );
    group.finish();
}

criterion_group!(pipeline, benchmarks);
criterion_main!(pipeline);
