//! Tour waypoints: the most open point of every known room, then a greedy set cover of the
//! free space: candidate points on a 1 m lattice (each the most open reachable cell of its
//! square) are added, best first, until 97 % of the free space (sampled every 0.5 m) is in
//! line of sight within the view radius of some waypoint, or no candidate adds 1 m². The view
//! radius grows with the building, `area / 140 m` clamped to 1.75–3.5 m, so that paper-sized
//! buildings (100–700 m²) get tours of 100–300 m.

use crate::world::{Material, World};

/// Bounds of the view radius of a waypoint for coverage, metres.
const VIEW_RADIUS: [f64; 2] = [1.75, 3.5];

/// How far a waypoint "sees" for coverage in `world`, metres.
fn view_radius(world: &World) -> f64 {
    (world.free_area() / 140.0).clamp(VIEW_RADIUS[0], VIEW_RADIUS[1])
}
/// Spacing of the coverage samples, metres.
const SAMPLE_SPACING: f64 = 0.5;
/// Spacing of the candidate lattice, metres.
const CANDIDATE_SPACING: f64 = 1.0;
/// Coverage at which the greedy cover stops.
const TARGET_COVERAGE: f64 = 0.97;

pub(super) fn waypoints(world: &World, clearance: &[f32], reachable: &[bool]) -> Vec<[f64; 2]> {
    let mut waypoints: Vec<[f64; 2]> = world
        .rooms()
        .iter()
        .filter_map(|room| most_open_in(world, clearance, reachable, room.area.min, room.area.max))
        .collect();
    let samples = free_samples(world);
    if samples.is_empty() {
        return waypoints;
    }
    let extent = world.extent();
    let mut candidates = Vec::new();
    let mut y = 0.0;
    while y < extent[1] {
        let mut x = 0.0;
        while x < extent[0] {
            let max = [x + CANDIDATE_SPACING, y + CANDIDATE_SPACING];
            if let Some(point) = most_open_in(world, clearance, reachable, [x, y], max) {
                candidates.push(point);
            }
            x += CANDIDATE_SPACING;
        }
        y += CANDIDATE_SPACING;
    }
    let radius = view_radius(world);
    let views: Vec<Vec<usize>> = candidates
        .iter()
        .map(|&c| visible_samples(world, c, &samples, radius))
        .collect();
    let mut covered = vec![false; samples.len()];
    for &w in &waypoints {
        for k in visible_samples(world, w, &samples, radius) {
            covered[k] = true;
        }
    }
    let minimum_gain = (1.0 / (SAMPLE_SPACING * SAMPLE_SPACING)) as usize;
    loop {
        let count = covered.iter().filter(|&&c| c).count();
        if count as f64 >= TARGET_COVERAGE * samples.len() as f64 {
            break;
        }
        let best = views
            .iter()
            .enumerate()
            .map(|(k, view)| (k, view.iter().filter(|&&s| !covered[s]).count()))
            .max_by_key(|&(k, gain)| (gain, usize::MAX - k));
        match best {
            Some((k, gain)) if gain >= minimum_gain => {
                waypoints.push(candidates[k]);
                for &s in &views[k] {
                    covered[s] = true;
                }
            }
            _ => break,
        }
    }
    waypoints
}

/// The reachable cell of greatest clearance in the box `[min, max)`.
fn most_open_in(
    world: &World,
    clearance: &[f32],
    reachable: &[bool],
    min: [f64; 2],
    max: [f64; 2],
) -> Option<[f64; 2]> {
    let res = world.resolution();
    let (width, height) = world.dimensions();
    let (col0, row0) = (
        (min[0] / res).max(0.0) as usize,
        (min[1] / res).max(0.0) as usize,
    );
    let col1 = ((max[0] / res).ceil() as usize).min(width);
    let row1 = ((max[1] / res).ceil() as usize).min(height);
    let mut best: Option<(usize, f32)> = None;
    for row in row0..row1 {
        for col in col0..col1 {
            let index = world.index(col, row);
            if reachable[index] && best.is_none_or(|(_, c)| clearance[index] > c) {
                best = Some((index, clearance[index]));
            }
        }
    }
    best.map(|(index, _)| world.centre_of(index % width, index / width))
}

/// Free workspace points every 0.5 m.
fn free_samples(world: &World) -> Vec<[f64; 2]> {
    let extent = world.extent();
    let mut samples = Vec::new();
    let mut y = 0.5 * SAMPLE_SPACING;
    while y < extent[1] {
        let mut x = 0.5 * SAMPLE_SPACING;
        while x < extent[0] {
            if world.is_free_point([x, y]) {
                samples.push([x, y]);
            }
            x += SAMPLE_SPACING;
        }
        y += SAMPLE_SPACING;
    }
    samples
}

fn visible_samples(world: &World, from: [f64; 2], samples: &[[f64; 2]], radius: f64) -> Vec<usize> {
    samples
        .iter()
        .enumerate()
        .filter(|(_, s)| {
            let d = (s[0] - from[0]).hypot(s[1] - from[1]);
            d <= radius && line_of_sight(world, from, **s)
        })
        .map(|(k, _)| k)
        .collect()
}

/// Whether no wall lies on the segment (clutter is low and does not block the view).
fn line_of_sight(world: &World, a: [f64; 2], b: [f64; 2]) -> bool {
    let length = (b[0] - a[0]).hypot(b[1] - a[1]);
    let steps = (length / (0.5 * world.resolution())).ceil().max(1.0) as usize;
    (0..=steps).all(|k| {
        let t = k as f64 / steps as f64;
        let point = [a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])];
        world
            .cell_of(point)
            .is_some_and(|(c, r)| world.material(c, r) != Material::Wall)
    })
}
