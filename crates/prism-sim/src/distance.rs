//! Distances on the free grid: clearance (distance to the nearest non-free cell), regions
//! reachable with a given clearance, and geodesic distances (for SPL, Sec. III).
//!
//! Clearance is a two-pass chamfer distance transform with weights 1 and √2 (within 8 % of
//! the Euclidean distance); geodesic distances are Dijkstra over the 8-connected free cells,
//! a diagonal step costing √2 cells.

use crate::world::World;
use std::cmp::Reverse;
use std::collections::BinaryHeap;

const DIAGONAL: f32 = std::f32::consts::SQRT_2;
/// The 8 neighbours with their step lengths in cells.
pub(crate) const NEIGHBOURS: [(isize, isize, f32); 8] = [
    (1, 0, 1.0),
    (-1, 0, 1.0),
    (0, 1, 1.0),
    (0, -1, 1.0),
    (1, 1, DIAGONAL),
    (1, -1, DIAGONAL),
    (-1, 1, DIAGONAL),
    (-1, -1, DIAGONAL),
];

/// Distance from every cell centre to the nearest non-free cell, metres (0 on non-free cells).
pub fn clearance(world: &World) -> Vec<f32> {
    let (width, height) = world.dimensions();
    let free = world.free_raster();
    let mut distance: Vec<f32> = free
        .iter()
        .map(|&f| if f { f32::INFINITY } else { 0.0 })
        .collect();
    let forward: [(isize, isize, f32); 4] = [
        (-1, 0, 1.0),
        (0, -1, 1.0),
        (-1, -1, DIAGONAL),
        (1, -1, DIAGONAL),
    ];
    let sweep = |distance: &mut Vec<f32>, col: usize, row: usize, steps: &[(isize, isize, f32)]| {
        let index = row * width + col;
        let mut best = distance[index];
        for &(dc, dr, cost) in steps {
            let (c, r) = (col as isize + dc, row as isize + dr);
            let value = if c < 0 || r < 0 || c >= width as isize || r >= height as isize {
                0.0
            } else {
                distance[r as usize * width + c as usize]
            };
            best = best.min(value + cost);
        }
        distance[index] = best;
    };
    for row in 0..height {
        for col in 0..width {
            sweep(&mut distance, col, row, &forward);
        }
    }
    let backward: Vec<(isize, isize, f32)> = forward
        .iter()
        .map(|&(dc, dr, cost)| (-dc, -dr, cost))
        .collect();
    for row in (0..height).rev() {
        for col in (0..width).rev() {
            sweep(&mut distance, col, row, &backward);
        }
    }
    let resolution = world.resolution() as f32;
    // A cell next to a wall is half a cell from its surface.
    distance
        .iter()
        .map(|&d| if d > 0.0 { (d - 0.5) * resolution } else { 0.0 })
        .collect()
}

/// Cells 8-connected to `start` through cells of clearance ≥ `min_clearance`.
pub fn reachable(world: &World, clearance: &[f32], min_clearance: f32, start: usize) -> Vec<bool> {
    let (width, height) = world.dimensions();
    let mut seen = vec![false; width * height];
    if clearance.get(start).is_none_or(|&c| c < min_clearance) {
        return seen;
    }
    let mut stack = vec![start];
    seen[start] = true;
    while let Some(index) = stack.pop() {
        let (col, row) = ((index % width) as isize, (index / width) as isize);
        for &(dc, dr, _) in &NEIGHBOURS {
            let (c, r) = (col + dc, row + dr);
            if c < 0 || r < 0 || c >= width as isize || r >= height as isize {
                continue;
            }
            let next = r as usize * width + c as usize;
            if !seen[next] && clearance[next] >= min_clearance {
                seen[next] = true;
                stack.push(next);
            }
        }
    }
    seen
}

/// The cell of greatest clearance (ties: the lowest index).
pub fn most_open_cell(clearance: &[f32]) -> usize {
    clearance
        .iter()
        .enumerate()
        .fold((0, f32::NEG_INFINITY), |best, (i, &c)| {
            if c > best.1 { (i, c) } else { best }
        })
        .0
}

/// Shortest-path tree over cells where `cost_of(cell)` is finite: returns the distance of
/// every cell from `start` (in metres, a step's length times the mean cost of its two cells)
/// and each cell's predecessor (`usize::MAX` for none). Costs must be non-negative: the heap
/// orders distances by their bit patterns, which for non-negative floats is their order.
pub fn dijkstra(
    world: &World,
    start: usize,
    cost_of: impl Fn(usize) -> f32,
) -> (Vec<f32>, Vec<usize>) {
    let (width, height) = world.dimensions();
    let resolution = world.resolution() as f32;
    let mut distance = vec![f32::INFINITY; width * height];
    let mut parent = vec![usize::MAX; width * height];
    if !cost_of(start).is_finite() {
        return (distance, parent);
    }
    let mut heap = BinaryHeap::new();
    distance[start] = 0.0;
    heap.push(Reverse((0f32.to_bits(), start)));
    while let Some(Reverse((key, index))) = heap.pop() {
        let d = f32::from_bits(key);
        if d > distance[index] {
            continue;
        }
        let (col, row) = ((index % width) as isize, (index / width) as isize);
        let here = cost_of(index);
        for &(dc, dr, step) in &NEIGHBOURS {
            let (c, r) = (col + dc, row + dr);
            if c < 0 || r < 0 || c >= width as isize || r >= height as isize {
                continue;
            }
            let next = r as usize * width + c as usize;
            let there = cost_of(next);
            if !there.is_finite() {
                continue;
            }
            let candidate = d + step * resolution * 0.5 * (here + there);
            if candidate < distance[next] {
                distance[next] = candidate;
                parent[next] = index;
                heap.push(Reverse((candidate.to_bits(), next)));
            }
        }
    }
    (distance, parent)
}

/// Geodesic distance (metres) from a world point to every free cell over the free workspace;
/// infinite where unreachable or when `from` is not free.
pub fn geodesic_from(world: &World, from: [f64; 2]) -> Vec<f32> {
    let free = world.free_raster();
    let (width, height) = world.dimensions();
    let Some((col, row)) = world.cell_of(from) else {
        return vec![f32::INFINITY; width * height];
    };
    let cost = |index: usize| if free[index] { 1.0 } else { f32::INFINITY };
    dijkstra(world, row * width + col, cost).0
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 10 m × 4 m room at 0.1 m cells, walls one cell thick.
    fn corridor() -> World {
        World::empty_room(102, 42, 0.1).unwrap()
    }

    #[test]
    fn clearance_and_geodesics_match_the_geometry() {
        let world = corridor();
        let clearance = clearance(&world);
        let centre = world.index(51, 21);
        // 2 m to the long walls from the middle (within a cell).
        assert!(
            (clearance[centre] - 2.0).abs() < 0.1,
            "{}",
            clearance[centre]
        );
        let geodesic = geodesic_from(&world, [1.05, 2.15]);
        let far = geodesic[world.index(91, 21)];
        assert!((far - 8.1).abs() < 0.05, "{far}");
        assert!(geodesic[world.index(0, 0)].is_infinite());
    }
}
