//! Seeded procedural buildings: rooms of varied size off one or two corridors, doors, and
//! furniture-sized clutter, 100–700 m² as in the paper's scenes.
//!
//! Layout (metres): each corridor runs along x with a row of rooms below and above it; with
//! two corridors the rows are stacked and a vertical corridor at the left joins them. Every
//! room has a door onto its corridor and sometimes one onto its neighbour. Walls are
//! [`WALL_THICKNESS`] thick. The same seed always gives the same building.

use super::clutter;
use super::{Rect, Room, World};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

/// Wall thickness, metres.
pub const WALL_THICKNESS: f64 = 0.15;
/// Cell size of procedural worlds, metres.
pub const RESOLUTION: f64 = 0.05;
/// Door width, metres.
const DOOR_WIDTH: f64 = 1.0;
/// Solid margin around the building, metres.
const MARGIN: f64 = 0.5;

/// Parameters of the generator.
#[derive(Clone, Debug)]
pub struct ProceduralConfig {
    /// Seed of every random choice.
    pub seed: u64,
    /// Number of corridors (1 or 2); `None` draws it from the seed.
    pub corridors: Option<usize>,
    /// Corridor length range, metres.
    pub corridor_length: [f64; 2],
    /// Room width range along the corridor, metres.
    pub room_width: [f64; 2],
    /// Room depth range away from the corridor, metres.
    pub room_depth: [f64; 2],
    /// Clutter boxes per room, at most.
    pub max_clutter_per_room: usize,
}

impl ProceduralConfig {
    /// The default generator for `seed`.
    pub fn new(seed: u64) -> Self {
        Self {
            seed,
            corridors: None,
            corridor_length: [12.0, 24.0],
            room_width: [3.0, 6.0],
            room_depth: [3.0, 5.5],
            max_clutter_per_room: 3,
        }
    }
}

/// Generates the building of `config`.
pub fn generate(config: &ProceduralConfig) -> World {
    let mut rng = StdRng::seed_from_u64(config.seed);
    let draw = |range: [f64; 2], rng: &mut StdRng| rng.random_range(range[0]..=range[1]);
    let corridors = config
        .corridors
        .unwrap_or_else(|| 1 + usize::from(rng.random_bool(0.5)))
        .clamp(1, 2);
    let length = draw(config.corridor_length, &mut rng);
    let vertical_width = if corridors == 2 {
        draw([1.8, 2.2], &mut rng)
    } else {
        0.0
    };
    let rows_start = if corridors == 2 {
        MARGIN + vertical_width + WALL_THICKNESS
    } else {
        MARGIN
    };
    let mut carved: Vec<Rect> = Vec::new();
    let mut rooms: Vec<Room> = Vec::new();
    let mut y = MARGIN;
    let mut corridor_rects = Vec::new();
    for _ in 0..corridors {
        let width = draw([1.8, 2.4], &mut rng);
        let below_depth = draw(config.room_depth, &mut rng);
        let above_depth = draw(config.room_depth, &mut rng);
        let below = Rect::new([rows_start, y], [rows_start + length, y + below_depth]);
        let corridor_y = y + below_depth + WALL_THICKNESS;
        let corridor = Rect::new(
            [MARGIN, corridor_y],
            [rows_start + length, corridor_y + width],
        );
        let above_y = corridor_y + width + WALL_THICKNESS;
        let above = Rect::new(
            [rows_start, above_y],
            [rows_start + length, above_y + above_depth],
        );
        for (row, door_at_top) in [(below, true), (above, false)] {
            let door_y = if door_at_top {
                [row.max[1], row.max[1] + WALL_THICKNESS]
            } else {
                [row.min[1] - WALL_THICKNESS, row.min[1]]
            };
            split_row(
                &mut rng,
                row,
                config.room_width,
                door_y,
                &mut rooms,
                &mut carved,
            );
        }
        carved.push(corridor);
        corridor_rects.push(corridor);
        y = above_y + above_depth + WALL_THICKNESS;
    }
    if corridors == 2 {
        let (first, second) = (corridor_rects[0], corridor_rects[1]);
        carved.push(Rect::new(
            [MARGIN, first.min[1]],
            [MARGIN + vertical_width, second.max[1]],
        ));
    }
    let total = [rows_start + length + MARGIN, y - WALL_THICKNESS + MARGIN];
    let width = (total[0] / RESOLUTION).ceil() as usize;
    let height = (total[1] / RESOLUTION).ceil() as usize;
    let mut walls = vec![true; width * height];
    for rect in &carved {
        let col0 = (rect.min[0] / RESOLUTION).round() as usize;
        let col1 = ((rect.max[0] / RESOLUTION).round() as usize).min(width);
        let row0 = (rect.min[1] / RESOLUTION).round() as usize;
        let row1 = ((rect.max[1] / RESOLUTION).round() as usize).min(height);
        for row in row0..row1 {
            for cell in &mut walls[row * width + col0..row * width + col1] {
                *cell = false;
            }
        }
    }
    let name = format!("procedural-{}", config.seed);
    let mut world = World::from_walls(name, RESOLUTION, width, height, &walls, rooms, config.seed)
        .unwrap_or_else(|_| unreachable!("a procedural building always has rooms"));
    clutter::furnish(&mut world, config.max_clutter_per_room, config.seed);
    world
}

/// Splits a row of rooms into rooms along x and carves each with its door(s).
fn split_row(
    rng: &mut StdRng,
    row: Rect,
    room_width: [f64; 2],
    door_y: [f64; 2],
    rooms: &mut Vec<Room>,
    carved: &mut Vec<Rect>,
) {
    let mut x = row.min[0];
    while row.max[0] - x > 0.5 {
        let mut width = rng.random_range(room_width[0]..=room_width[1]);
        if row.max[0] - (x + width) < room_width[0] {
            width = row.max[0] - x;
        }
        let interior = Rect::new([x, row.min[1]], [x + width, row.max[1]]);
        let door_x = rng.random_range(x + 0.3..=(x + width - 0.3 - DOOR_WIDTH).max(x + 0.3));
        carved.push(interior);
        carved.push(Rect::new(
            [door_x, door_y[0]],
            [door_x + DOOR_WIDTH, door_y[1]],
        ));
        let next = x + width + WALL_THICKNESS;
        // Sometimes a door onto the next room of the row.
        if row.max[0] - next > 0.5 && rng.random_bool(0.3) {
            let y0 = rng.random_range(
                row.min[1] + 0.3..=(row.max[1] - 0.3 - DOOR_WIDTH).max(row.min[1] + 0.3),
            );
            carved.push(Rect::new([x + width, y0], [next, y0 + DOOR_WIDTH]));
        }
        rooms.push(Room {
            name: format!("room {}", rooms.len()),
            area: interior,
        });
        x = next;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn buildings_have_paper_sized_areas_and_are_reproducible() {
        for seed in 0..6 {
            let world = generate(&ProceduralConfig::new(seed));
            let area = world.free_area();
            assert!((100.0..=700.0).contains(&area), "seed {seed}: {area} m²");
            assert!(world.rooms().len() >= 4, "seed {seed}");
            let again = generate(&ProceduralConfig::new(seed));
            assert_eq!(again.free_raster(), world.free_raster());
        }
    }
}
