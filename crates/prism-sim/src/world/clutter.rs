//! Seeded clutter: furniture-sized boxes (0.4–1.2 m wide, 0.4–1.2 m tall) placed flush
//! against walls inside rooms. A box is kept only when every free cell that the robot could
//! reach before (with its clearance) is still reachable, apart from the box's own surroundings,
//! so clutter never cuts a room off.

use super::{ClutterBox, Material, Rect, World};
use crate::distance;
use crate::tour::ROBOT_CLEARANCE;
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

/// Attempts per box before giving up.
const ATTEMPTS: usize = 12;
/// Free space kept between two boxes, metres.
const GAP: f64 = 0.5;
/// Free area per box for worlds that do not know their rooms, m².
const AREA_PER_BOX: f64 = 25.0;

/// Adds up to `max_per_room` boxes to each room (or one box per 25 m² of workspace when the
/// world knows no rooms).
pub(crate) fn furnish(world: &mut World, max_per_room: usize, seed: u64) {
    let mut rng = StdRng::seed_from_u64(seed ^ 0xc1u64.rotate_left(56));
    let regions: Vec<(Rect, usize)> = if world.rooms.is_empty() {
        let extent = world.extent();
        let count = (world.free_area() / AREA_PER_BOX).round() as usize;
        vec![(Rect::new([0.0, 0.0], extent), count)]
    } else {
        world
            .rooms
            .clone()
            .iter()
            .map(|room| (room.area, rng.random_range(0..=max_per_room)))
            .collect()
    };
    let mut reachable_cells = reachable_count(world);
    for (region, count) in regions {
        let mut placed = 0;
        for _ in 0..count * ATTEMPTS {
            if placed == count {
                break;
            }
            let Some(candidate) = propose(world, region, &mut rng) else {
                continue;
            };
            if let Some(count_after) = try_place(world, candidate, reachable_cells) {
                reachable_cells = count_after;
                placed += 1;
            }
        }
    }
}

/// A box flush against a wall of `region`: a random free cell next to a wall, the box
/// extending away from that wall.
fn propose(world: &World, region: Rect, rng: &mut StdRng) -> Option<ClutterBox> {
    let point = [
        rng.random_range(region.min[0]..region.max[0]),
        rng.random_range(region.min[1]..region.max[1]),
    ];
    let (col, row) = world.cell_of(point)?;
    // Walk to the nearest wall along a random axis direction.
    let (dc, dr) = [(1isize, 0isize), (-1, 0), (0, 1), (0, -1)][rng.random_range(0..4)];
    let (mut c, mut r) = (col as isize, row as isize);
    for _ in 0..200 {
        let (nc, nr) = (c + dc, r + dr);
        if nc < 0 || nr < 0 || world.material(nc as usize, nr as usize) != Material::Free {
            break;
        }
        (c, r) = (nc, nr);
    }
    if !world.is_free(c as usize, r as usize) {
        return None;
    }
    let res = world.resolution();
    let wall_side = world.centre_of(c as usize, r as usize);
    let (depth, breadth) = (rng.random_range(0.4..1.0), rng.random_range(0.4..1.2));
    // The face touching the wall is at the cell's outer border.
    let face = [
        wall_side[0] + dc as f64 * 0.5 * res,
        wall_side[1] + dr as f64 * 0.5 * res,
    ];
    let (a, b) = if dc != 0 {
        (
            [face[0] - dc as f64 * depth, face[1] - 0.5 * breadth],
            [face[0], face[1] + 0.5 * breadth],
        )
    } else {
        (
            [face[0] - 0.5 * breadth, face[1] - dr as f64 * depth],
            [face[0] + 0.5 * breadth, face[1]],
        )
    };
    let shade = rng.random_range(0..3usize);
    let mut colour = [60u8, 60, 60];
    colour[shade] = rng.random_range(120..230);
    Some(ClutterBox {
        footprint: Rect::new(a, b),
        height: rng.random_range(0.4..1.2),
        colour,
    })
}

/// Places `candidate` when its footprint is free, clear of other boxes, and keeps the
/// reachable area; returns the new reachable cell count.
fn try_place(world: &mut World, candidate: ClutterBox, reachable_before: usize) -> Option<usize> {
    let cells = footprint_cells(world, candidate.footprint);
    if cells.is_empty()
        || cells
            .iter()
            .any(|&i| world.cells[i] != Material::Free || !world.workspace[i])
    {
        return None;
    }
    let spaced = world.clutter.iter().all(|other| {
        candidate.footprint.min[0] > other.footprint.max[0] + GAP
            || other.footprint.min[0] > candidate.footprint.max[0] + GAP
            || candidate.footprint.min[1] > other.footprint.max[1] + GAP
            || other.footprint.min[1] > candidate.footprint.max[1] + GAP
    });
    if !spaced {
        return None;
    }
    let label = Material::Clutter(world.clutter.len() as u16);
    for &i in &cells {
        world.cells[i] = label;
    }
    let after = reachable_count(world);
    // Cells lost around the box: its footprint grown by the robot's clearance on each side.
    let grow = 2.0 * f64::from(ROBOT_CLEARANCE) + 2.0 * world.resolution;
    let fp = candidate.footprint;
    let allowance = ((fp.max[0] - fp.min[0] + grow) * (fp.max[1] - fp.min[1] + grow)
        / (world.resolution * world.resolution)) as usize;
    if after + allowance < reachable_before {
        for &i in &cells {
            world.cells[i] = Material::Free;
        }
        return None;
    }
    world.clutter.push(candidate);
    Some(after)
}

fn footprint_cells(world: &World, rect: Rect) -> Vec<usize> {
    let res = world.resolution();
    let (width, height) = world.dimensions();
    let col0 = (rect.min[0] / res).round().max(0.0) as usize;
    let col1 = ((rect.max[0] / res).round() as usize).min(width);
    let row0 = (rect.min[1] / res).round().max(0.0) as usize;
    let row1 = ((rect.max[1] / res).round() as usize).min(height);
    let mut cells = Vec::new();
    for row in row0..row1 {
        for col in col0..col1 {
            cells.push(world.index(col, row));
        }
    }
    cells
}

/// Cells reachable with the robot's clearance from the most open cell.
fn reachable_count(world: &World) -> usize {
    let clearance = distance::clearance(world);
    let start = distance::most_open_cell(&clearance);
    distance::reachable(world, &clearance, ROBOT_CLEARANCE, start)
        .iter()
        .filter(|&&r| r)
        .count()
}
