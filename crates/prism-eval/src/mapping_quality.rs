//! Mapping quality, the paper's Table V (Sec. III), against the simulator's ground truth.
//!
//! - `N_comp`: connected components of the graph.
//! - `coverage = |∪_{v ∈ main component} region(v)| / |W|`, where `region(v)` is the location's
//!   free cells placed by its true pose, intersected with the true free space `W`
//!   ([`crate::location_regions`]).
//! - `SPL = (1/N) Σ I_cons(Path_G) · |Path_M| / max(|Path_G|, |Path_M|)` over `N` pairs of
//!   trajectory points: `Path_M` is the geodesic shortest path on the true free grid; `Path_G`
//!   goes from the start to a location containing it (geodesic to the location's true
//!   position), along a graph path (each edge as long as the geodesic between its locations'
//!   true positions) to a location containing the goal, and on to the goal, minimised over
//!   those locations; when one location contains both, `Path_G = Path_M`. `I_cons` is 0 when
//!   the path uses an inconsistent edge (its locations' regions do not overlap) or when no
//!   path exists.
//!
//! Pairs are drawn with a seed: `N/10` start frames with 10 goal frames each, so that one
//! geodesic field per start serves ten pairs.

use crate::location_regions::{Region, location_regions};
use prism_sim::distance::geodesic_from;
use prism_sim::world::World;
use prism_topomap::Pose2;
use prism_topomap::graph::{LocationId, TopoMap};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use serde::Serialize;
use std::cmp::Reverse;
use std::collections::BinaryHeap;

/// Goals per start in the SPL sample.
const GOALS_PER_START: usize = 10;
/// Pairs closer than this along the true free space are redrawn, metres.
const MIN_PAIR_DISTANCE: f32 = 1.0;

/// The figures of Table V for one map.
#[derive(Clone, Debug, Serialize)]
pub struct MappingQuality {
    /// Connected components.
    pub n_comp: usize,
    /// Share of the true free space covered by the main component's locations.
    pub coverage: f64,
    /// Success weighted by path length.
    pub spl: f64,
    /// Edges whose two locations' true free regions do not overlap.
    pub inconsistent_edges: usize,
    /// Locations in the map.
    pub locations: usize,
    /// Edges in the map.
    pub edges: usize,
    /// Locations per 100 m of trajectory.
    pub locations_per_100m: f64,
    /// Length of the true trajectory, metres.
    pub trajectory_length: f64,
    /// Pairs used for SPL.
    pub spl_pairs: usize,
}

/// Evaluates `map` built along the true trajectory `trajectory` in `world`, with `pairs`
/// SPL pairs drawn from `seed`.
pub fn evaluate_map(
    map: &TopoMap,
    world: &World,
    trajectory: &[Pose2],
    pairs: usize,
    seed: u64,
) -> MappingQuality {
    let regions = location_regions(map, world);
    let labels = component_labels(map);
    let n_comp = labels.iter().copied().max().map_or(0, |m| m + 1);
    let coverage = coverage(world, &regions, &labels);
    let edges = map.edges();
    let inconsistent_edges = edges
        .iter()
        .filter(|e| !consistent(&regions, e.u, e.v))
        .count();
    let trajectory_length: f64 = trajectory
        .windows(2)
        .map(|pair| pair[0].distance_to(&pair[1]))
        .sum();
    let (spl, spl_pairs) = spl(map, world, trajectory, &regions, pairs, seed);
    MappingQuality {
        n_comp,
        coverage,
        spl,
        inconsistent_edges,
        locations: map.len(),
        edges: edges.len(),
        locations_per_100m: map.len() as f64 / (trajectory_length / 100.0).max(1e-9),
        trajectory_length,
        spl_pairs,
    }
}

fn consistent(regions: &[Option<Region>], u: LocationId, v: LocationId) -> bool {
    match (&regions[u], &regions[v]) {
        (Some(a), Some(b)) => a.overlaps(b),
        _ => false,
    }
}

/// Component label of every location (0-based, in order of first appearance).
fn component_labels(map: &TopoMap) -> Vec<usize> {
    let mut label = vec![usize::MAX; map.len()];
    let mut next = 0;
    for start in 0..map.len() {
        if label[start] != usize::MAX {
            continue;
        }
        label[start] = next;
        let mut stack = vec![start];
        while let Some(u) = stack.pop() {
            for (v, _) in map.neighbours(u) {
                if label[*v] == usize::MAX {
                    label[*v] = next;
                    stack.push(*v);
                }
            }
        }
        next += 1;
    }
    label
}

fn coverage(world: &World, regions: &[Option<Region>], labels: &[usize]) -> f64 {
    let Some(main) = largest_component(labels) else {
        return 0.0;
    };
    let mut union: Option<Region> = None;
    for (region, _) in regions.iter().zip(labels).filter(|(_, l)| **l == main) {
        if let Some(region) = region {
            match &mut union {
                Some(u) => u.union_with(region),
                None => union = Some(region.clone()),
            }
        }
    }
    let free = world.free_raster().iter().filter(|&&f| f).count();
    union.map_or(0.0, |u| u.len() as f64 / free.max(1) as f64)
}

fn largest_component(labels: &[usize]) -> Option<usize> {
    let count = labels.iter().copied().max()? + 1;
    let mut sizes = vec![0usize; count];
    for &l in labels {
        sizes[l] += 1;
    }
    (0..count).max_by_key(|&l| (sizes[l], usize::MAX - l))
}

fn spl(
    map: &TopoMap,
    world: &World,
    trajectory: &[Pose2],
    regions: &[Option<Region>],
    pairs: usize,
    seed: u64,
) -> (f64, usize) {
    if trajectory.len() < 2 || pairs == 0 {
        return (0.0, 0);
    }
    let cell = |p: [f64; 2]| world.cell_of(p).map(|(c, r)| world.index(c, r));
    // Geodesic fields from every location's true position: legs and edge lengths.
    let fields: Vec<Option<Vec<f32>>> = map
        .locations()
        .iter()
        .map(|l| l.truth.map(|t| geodesic_from(world, [t.x, t.y])))
        .collect();
    let position_cell: Vec<Option<usize>> = map
        .locations()
        .iter()
        .map(|l| l.truth.and_then(|t| cell([t.x, t.y])))
        .collect();
    let mut rng = StdRng::seed_from_u64(seed);
    let starts = pairs.div_ceil(GOALS_PER_START);
    let (mut total, mut used) = (0.0, 0usize);
    for _ in 0..starts {
        let start = trajectory[rng.random_range(0..trajectory.len())];
        let Some(start_cell) = cell([start.x, start.y]) else {
            continue;
        };
        let field = geodesic_from(world, [start.x, start.y]);
        for _ in 0..GOALS_PER_START.min(pairs - used) {
            // Redraw goals too close to the start (a few tries).
            let goal = (0..8)
                .map(|_| trajectory[rng.random_range(0..trajectory.len())])
                .find(|g| {
                    cell([g.x, g.y])
                        .is_some_and(|c| field[c].is_finite() && field[c] >= MIN_PAIR_DISTANCE)
                });
            let Some(goal) = goal else {
                continue;
            };
            let goal_cell = cell([goal.x, goal.y]).unwrap_or(start_cell);
            let shortest = f64::from(field[goal_cell]);
            let graph = graph_path_length(
                map,
                regions,
                &fields,
                &position_cell,
                &field,
                start_cell,
                goal_cell,
            );
            used += 1;
            if let Some(length) = graph {
                total += shortest / length.max(shortest);
            }
        }
    }
    (if used == 0 { 0.0 } else { total / used as f64 }, used)
}

/// `|Path_G|` from the start cell to the goal cell, or `None` when no path exists or the
/// shortest one uses an inconsistent edge. `start_field` holds geodesics from the start.
fn graph_path_length(
    map: &TopoMap,
    regions: &[Option<Region>],
    fields: &[Option<Vec<f32>>],
    position_cell: &[Option<usize>],
    start_field: &[f32],
    start_cell: usize,
    goal_cell: usize,
) -> Option<f64> {
    let holds = |v: usize, c: usize| regions[v].as_ref().is_some_and(|r| r.contains(c));
    let containing_start: Vec<usize> = (0..map.len()).filter(|&v| holds(v, start_cell)).collect();
    if containing_start.iter().any(|&v| holds(v, goal_cell)) {
        return Some(f64::from(start_field[goal_cell]));
    }
    // Multi-source Dijkstra over locations, from the start's containing locations (lengths are
    // non-negative, so their bit patterns order like their values).
    let mut distance = vec![f64::INFINITY; map.len()];
    let mut parent = vec![usize::MAX; map.len()];
    let mut heap = BinaryHeap::new();
    for &v in &containing_start {
        let leg = position_cell[v].map_or(f64::INFINITY, |c| f64::from(start_field[c]));
        if leg < distance[v] {
            distance[v] = leg;
            heap.push(Reverse((leg.to_bits(), v)));
        }
    }
    while let Some(Reverse((key, u))) = heap.pop() {
        let d = f64::from_bits(key);
        if d > distance[u] {
            continue;
        }
        let Some(field) = &fields[u] else { continue };
        for (v, _) in map.neighbours(u) {
            let step = position_cell[*v].map_or(f64::INFINITY, |c| f64::from(field[c]));
            if d + step < distance[*v] {
                distance[*v] = d + step;
                parent[*v] = u;
                heap.push(Reverse(((d + step).to_bits(), *v)));
            }
        }
    }
    let (best, length) = (0..map.len())
        .filter(|&g| holds(g, goal_cell))
        .filter_map(|g| {
            let leg = fields[g].as_ref().map(|f| f64::from(f[goal_cell]))?;
            let total = distance[g] + leg;
            total.is_finite().then_some((g, total))
        })
        .min_by(|a, b| a.1.total_cmp(&b.1))?;
    // I_cons: every edge of the chosen path must be consistent.
    let mut v = best;
    while parent[v] != usize::MAX {
        let u = parent[v];
        if !(regions[u].as_ref().zip(regions[v].as_ref())).is_some_and(|(a, b)| a.overlaps(b)) {
            return None;
        }
        v = u;
    }
    Some(length)
}

#[cfg(test)]
mod tests {
    use super::*;
    use prism_topomap::config::GridConfig;
    use prism_topomap::graph::Location;
    use prism_topomap::{Cell, LocalGrid, PackedGrid};

    /// A 10 m × 6 m room (one-cell walls, 0.05 m cells).
    fn room() -> World {
        World::empty_room(200, 120, 0.05).unwrap()
    }

    /// A location at `world_from_location` whose grid is free where `free(x, y)` holds (world
    /// coordinates).
    fn location(world_from_location: Pose2, free: impl Fn(f64, f64) -> bool) -> Location {
        let geometry = GridConfig::default().geometry();
        let mut grid = LocalGrid::unknown(geometry);
        for row in 0..geometry.size {
            for col in 0..geometry.size {
                let p = world_from_location.transform_point(geometry.centre_of(row, col));
                if free(p[0], p[1]) {
                    grid.set(row, col, Cell::Free);
                }
            }
        }
        Location {
            grid: PackedGrid::pack(&grid),
            descriptor: Vec::new(),
            odom_from_location: world_from_location,
            odometer_at_creation: 0.0,
            created_at_frame: 0,
            created_at_stamp: 0.0,
            truth: Some(world_from_location),
        }
    }

    #[test]
    fn one_location_covering_the_workspace_has_coverage_and_spl_one() {
        let world = room();
        let mut map = TopoMap::new();
        map.add_location(location(Pose2::new(5.0, 3.0, 0.3), |_, _| true));
        let trajectory: Vec<Pose2> = (0..40)
            .map(|k| Pose2::new(1.0 + 0.2 * k as f64, 1.0 + 0.1 * k as f64, 0.0))
            .collect();
        let quality = evaluate_map(&map, &world, &trajectory, 200, 0);
        assert_eq!(quality.n_comp, 1);
        assert!((quality.coverage - 1.0).abs() < 1e-9, "{quality:?}");
        assert!((quality.spl - 1.0).abs() < 1e-9, "{quality:?}");
        assert_eq!(quality.inconsistent_edges, 0);
        assert!(quality.spl_pairs > 100);
    }

    #[test]
    fn an_edge_between_disjoint_locations_is_inconsistent_and_paths_across_it_score_zero() {
        let world = room();
        let mut map = TopoMap::new();
        let left = map.add_location(location(Pose2::new(2.0, 3.0, 0.0), |x, _| x < 4.5));
        let right = map.add_location(location(Pose2::new(8.0, 3.0, 0.0), |x, _| x > 5.5));
        map.add_edge(left, right, Pose2::new(-6.0, 0.0, 0.0));
        // Only two trajectory points, one in each location: every pair crosses the edge.
        let trajectory = vec![Pose2::new(2.0, 3.0, 0.0), Pose2::new(8.0, 3.0, 0.0)];
        let quality = evaluate_map(&map, &world, &trajectory, 100, 1);
        assert_eq!(quality.inconsistent_edges, 1);
        assert_eq!(quality.n_comp, 1);
        assert!(quality.spl_pairs > 0);
        assert_eq!(quality.spl, 0.0, "{quality:?}");
        // Each covers its side: coverage is the share of the room outside the gap.
        assert!((0.7..0.9).contains(&quality.coverage), "{quality:?}");

        // With overlapping locations the same pairs succeed, at a path-length ratio ≤ 1.
        let mut map = TopoMap::new();
        let left = map.add_location(location(Pose2::new(2.0, 3.0, 0.0), |x, _| x < 5.5));
        let right = map.add_location(location(Pose2::new(8.0, 3.0, 0.0), |x, _| x > 4.5));
        map.add_edge(left, right, Pose2::new(-6.0, 0.0, 0.0));
        let quality = evaluate_map(&map, &world, &trajectory, 100, 1);
        assert_eq!(quality.inconsistent_edges, 0);
        assert!(quality.spl > 0.95 && quality.spl <= 1.0, "{quality:?}");
    }
}
