//! Paths on the clearance-inflated free grid: Dijkstra over cells reachable with
//! [`ROBOT_CLEARANCE`], each cell costing `1 + 3·max(0, 0.8 − c)/0.8` per metre at clearance
//! `c` so that paths keep to the middle of corridors and doors, then smoothed by string
//! pulling: a run of path cells is replaced by a straight segment when every cell on the
//! segment has at least the clearance of the run (capped at 0.5 m).

use super::ROBOT_CLEARANCE;
use crate::distance;
use crate::world::World;

/// Clearance beyond which a cell costs its plain length, metres.
const COMFORT_CLEARANCE: f32 = 0.8;
/// The clearance a smoothed segment needs at most, metres.
const SMOOTHING_CLEARANCE: f32 = 0.5;

pub(super) struct Planner<'a> {
    world: &'a World,
    clearance: &'a [f32],
    reachable: &'a [bool],
}

/// A tour's polyline and the waypoints it visited, in order.
pub(super) struct TourPath {
    pub points: Vec<[f64; 2]>,
    pub visited: Vec<[f64; 2]>,
}

impl<'a> Planner<'a> {
    pub fn new(world: &'a World, clearance: &'a [f32], reachable: &'a [bool]) -> Self {
        Self {
            world,
            clearance,
            reachable,
        }
    }

    fn cost(&self, index: usize) -> f32 {
        if !self.reachable[index] {
            return f32::INFINITY;
        }
        1.0 + 3.0 * (COMFORT_CLEARANCE - self.clearance[index]).max(0.0) / COMFORT_CLEARANCE
    }

    fn cell(&self, point: [f64; 2]) -> Option<usize> {
        let (col, row) = self.world.cell_of(point)?;
        let index = self.world.index(col, row);
        self.reachable[index].then_some(index)
    }

    fn point(&self, index: usize) -> [f64; 2] {
        let (width, _) = self.world.dimensions();
        self.world.centre_of(index % width, index / width)
    }

    /// The smoothed path from `a` to `b`, both included.
    pub fn path(&self, a: [f64; 2], b: [f64; 2]) -> Option<Vec<[f64; 2]>> {
        let (start, goal) = (self.cell(a)?, self.cell(b)?);
        let (distance, parent) = distance::dijkstra(self.world, start, |i| self.cost(i));
        distance[goal]
            .is_finite()
            .then(|| self.smoothed(&backtrack(&parent, goal)))
    }

    /// From `start`, repeatedly drives to the nearest remaining target (by path cost), then
    /// back to `start` (a closed tour revisits its beginning); unreachable targets are
    /// dropped.
    pub fn greedy_tour(&self, start: [f64; 2], targets: Vec<[f64; 2]>) -> TourPath {
        let mut remaining: Vec<(usize, [f64; 2])> = targets
            .into_iter()
            .filter_map(|t| self.cell(t).map(|cell| (cell, t)))
            .collect();
        let mut points = vec![start];
        let mut visited = Vec::new();
        let Some(mut current) = self.cell(start) else {
            return TourPath { points, visited };
        };
        while !remaining.is_empty() {
            let (distance, parent) = distance::dijkstra(self.world, current, |i| self.cost(i));
            let nearest = remaining
                .iter()
                .enumerate()
                .filter(|(_, (cell, _))| distance[*cell].is_finite())
                .min_by(|a, b| distance[a.1.0].total_cmp(&distance[b.1.0]))
                .map(|(k, _)| k);
            let Some(k) = nearest else {
                tracing::debug!("{} tour waypoints unreachable; dropped", remaining.len());
                break;
            };
            let (cell, target) = remaining.swap_remove(k);
            let leg = self.smoothed(&backtrack(&parent, cell));
            points.extend(leg.into_iter().skip(1));
            visited.push(target);
            current = cell;
        }
        if let Some(home) = self.cell(start) {
            let (_, parent) = distance::dijkstra(self.world, current, |i| self.cost(i));
            if parent[home] != usize::MAX {
                let leg = self.smoothed(&backtrack(&parent, home));
                points.extend(leg.into_iter().skip(1));
            }
        }
        TourPath { points, visited }
    }

    /// String pulling over a cell path.
    fn smoothed(&self, cells: &[usize]) -> Vec<[f64; 2]> {
        let Some(&first) = cells.first() else {
            return Vec::new();
        };
        let mut points = vec![self.point(first)];
        let mut i = 0;
        while i + 1 < cells.len() {
            let mut best = i + 1;
            let mut run_clearance = self.clearance[cells[i]];
            for j in i + 1..cells.len() {
                run_clearance = run_clearance.min(self.clearance[cells[j]]);
                let needed = run_clearance.clamp(ROBOT_CLEARANCE, SMOOTHING_CLEARANCE);
                if self.segment_clear(self.point(cells[i]), self.point(cells[j]), needed) {
                    best = j;
                } else if j > best + 8 {
                    break;
                }
            }
            points.push(self.point(cells[best]));
            i = best;
        }
        points
    }

    fn segment_clear(&self, a: [f64; 2], b: [f64; 2], needed: f32) -> bool {
        let length = (b[0] - a[0]).hypot(b[1] - a[1]);
        let steps = (length / (0.5 * self.world.resolution())).ceil().max(1.0) as usize;
        (0..=steps).all(|k| {
            let t = k as f64 / steps as f64;
            let point = [a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])];
            self.world.cell_of(point).is_some_and(|(c, r)| {
                let index = self.world.index(c, r);
                self.reachable[index] && self.clearance[index] >= needed
            })
        })
    }
}

fn backtrack(parent: &[usize], goal: usize) -> Vec<usize> {
    let mut cells = vec![goal];
    let mut current = goal;
    while parent[current] != usize::MAX {
        current = parent[current];
        cells.push(current);
    }
    cells.reverse();
    cells
}
