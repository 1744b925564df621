//! A simulated building: a metric raster of walls and free space, extruded to 3D.
//!
//! The raster has square cells of `resolution` metres; cell `(col, row)` covers
//! `x ∈ [col·r, (col+1)·r)`, `y ∈ [row·r, (row+1)·r)` in the world frame (row 0 at y = 0, the
//! bottom of a floor plan). Walls rise from the floor (z = 0) to the ceiling
//! (`wall_height`, 2.5 m); clutter boxes stand on the floor with their own heights. The
//! **workspace** is the largest 4-connected region of non-wall cells that does not touch the
//! raster border (`data/README.md`); cells outside it are never free space for evaluation.

mod appearance;
mod clutter;
pub mod floorplan;
pub mod house_expo;
pub mod procedural;
pub mod ros_map;
pub mod spec;
mod workspace;

pub use appearance::Rgb;

use thiserror::Error;

/// Height of the extruded walls and of the ceiling, metres.
pub const WALL_HEIGHT: f64 = 2.5;

/// What fills a raster cell.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Material {
    /// Open floor.
    Free,
    /// A wall from floor to ceiling.
    Wall,
    /// The footprint of clutter box `k` (index into [`World::clutter`]).
    Clutter(u16),
}

/// An axis-aligned rectangle in world metres.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Rect {
    /// Lower-left corner `[x, y]`.
    pub min: [f64; 2],
    /// Upper-right corner `[x, y]`.
    pub max: [f64; 2],
}

impl Rect {
    /// A rectangle from its corners (in any order).
    pub fn new(a: [f64; 2], b: [f64; 2]) -> Self {
        Self {
            min: [a[0].min(b[0]), a[1].min(b[1])],
            max: [a[0].max(b[0]), a[1].max(b[1])],
        }
    }

    /// Centre point.
    pub fn centre(&self) -> [f64; 2] {
        [
            0.5 * (self.min[0] + self.max[0]),
            0.5 * (self.min[1] + self.max[1]),
        ]
    }

    /// Whether `point` lies inside (borders included).
    pub fn contains(&self, point: [f64; 2]) -> bool {
        (self.min[0]..=self.max[0]).contains(&point[0])
            && (self.min[1]..=self.max[1]).contains(&point[1])
    }

    /// Area, m².
    pub fn area(&self) -> f64 {
        (self.max[0] - self.min[0]) * (self.max[1] - self.min[1])
    }
}

/// A named room of the building (known for procedural and HouseExpo worlds).
#[derive(Clone, Debug)]
pub struct Room {
    /// A label such as `room 3` or `Bedroom`.
    pub name: String,
    /// The room's interior.
    pub area: Rect,
}

/// A furniture-sized box standing on the floor.
#[derive(Clone, Copy, Debug)]
pub struct ClutterBox {
    /// Footprint.
    pub footprint: Rect,
    /// Height of its top above the floor, metres.
    pub height: f64,
    /// Surface colour.
    pub colour: Rgb,
}

/// Why a world could not be built.
#[derive(Debug, Error)]
pub enum WorldError {
    /// The file could not be read.
    #[error("cannot read {path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// The cause.
        source: std::io::Error,
    },
    /// The file is not a valid floor plan of its kind.
    #[error("{path} is not a valid floor plan: {reason}")]
    Invalid {
        /// The file.
        path: String,
        /// What is wrong.
        reason: String,
    },
    /// The plan has no enclosed free space.
    #[error("{0}: no enclosed free space (the workspace must not touch the plan's border)")]
    NoWorkspace(String),
}

/// A building raster with its clutter, rooms and appearance.
#[derive(Clone, Debug)]
pub struct World {
    name: String,
    resolution: f64,
    width: usize,
    height: usize,
    cells: Vec<Material>,
    workspace: Vec<bool>,
    rooms: Vec<Room>,
    clutter: Vec<ClutterBox>,
    appearance_seed: u64,
}

impl World {
    /// A world from a wall raster (`walls[row · width + col]`, row 0 at y = 0) with
    /// `resolution` m cells. Computes the workspace; fails when there is none.
    pub fn from_walls(
        name: impl Into<String>,
        resolution: f64,
        width: usize,
        height: usize,
        walls: &[bool],
        rooms: Vec<Room>,
        appearance_seed: u64,
    ) -> Result<Self, WorldError> {
        let name = name.into();
        assert_eq!(walls.len(), width * height, "wall raster size");
        let cells: Vec<Material> = walls
            .iter()
            .map(|&wall| if wall { Material::Wall } else { Material::Free })
            .collect();
        let workspace = workspace::largest_enclosed_region(width, height, walls);
        if !workspace.iter().any(|&inside| inside) {
            return Err(WorldError::NoWorkspace(name));
        }
        Ok(Self {
            name,
            resolution,
            width,
            height,
            cells,
            workspace,
            rooms,
            clutter: Vec::new(),
            appearance_seed,
        })
    }

    /// An empty rectangular room of `width × height` cells of `resolution` metres whose outer
    /// ring of cells is wall: inner wall faces at `resolution` and `(width − 1)·resolution`
    /// (and likewise in y). For tests and quick experiments.
    pub fn empty_room(width: usize, height: usize, resolution: f64) -> Result<Self, WorldError> {
        let walls: Vec<bool> = (0..width * height)
            .map(|i| {
                let (c, r) = (i % width, i / width);
                c == 0 || r == 0 || c + 1 == width || r + 1 == height
            })
            .collect();
        Self::from_walls("room", resolution, width, height, &walls, Vec::new(), 0)
    }

    /// The world's name (file stem or `procedural-<seed>`).
    pub fn name(&self) -> &str {
        &self.name
    }

    /// Cell size, metres.
    pub fn resolution(&self) -> f64 {
        self.resolution
    }

    /// Raster width and height in cells.
    pub fn dimensions(&self) -> (usize, usize) {
        (self.width, self.height)
    }

    /// Size in metres `[x, y]`.
    pub fn extent(&self) -> [f64; 2] {
        [
            self.width as f64 * self.resolution,
            self.height as f64 * self.resolution,
        ]
    }

    /// The cell holding a world point, if inside the raster.
    pub fn cell_of(&self, point: [f64; 2]) -> Option<(usize, usize)> {
        let col = (point[0] / self.resolution).floor();
        let row = (point[1] / self.resolution).floor();
        (col >= 0.0 && row >= 0.0 && (col as usize) < self.width && (row as usize) < self.height)
            .then_some((col as usize, row as usize))
    }

    /// Centre of cell `(col, row)` in world metres.
    pub fn centre_of(&self, col: usize, row: usize) -> [f64; 2] {
        [
            (col as f64 + 0.5) * self.resolution,
            (row as f64 + 0.5) * self.resolution,
        ]
    }

    /// Flat index of a cell.
    pub fn index(&self, col: usize, row: usize) -> usize {
        row * self.width + col
    }

    /// What fills cell `(col, row)`; outside the raster is wall.
    pub fn material(&self, col: usize, row: usize) -> Material {
        if col < self.width && row < self.height {
            self.cells[self.index(col, row)]
        } else {
            Material::Wall
        }
    }

    /// Whether the cell is in the workspace (walls and clutter excluded): where the robot may
    /// stand and what counts as free space for evaluation.
    pub fn is_free(&self, col: usize, row: usize) -> bool {
        col < self.width
            && row < self.height
            && self.workspace[self.index(col, row)]
            && self.cells[self.index(col, row)] == Material::Free
    }

    /// Whether a world point is in free workspace.
    pub fn is_free_point(&self, point: [f64; 2]) -> bool {
        self.cell_of(point)
            .is_some_and(|(col, row)| self.is_free(col, row))
    }

    /// The free workspace as a raster (`true` = free), row 0 at y = 0.
    pub fn free_raster(&self) -> Vec<bool> {
        (0..self.width * self.height)
            .map(|i| self.workspace[i] && self.cells[i] == Material::Free)
            .collect()
    }

    /// Free workspace area, m².
    pub fn free_area(&self) -> f64 {
        let cells = self.free_raster().iter().filter(|&&free| free).count();
        cells as f64 * self.resolution * self.resolution
    }

    /// The rooms, when the world knows them.
    pub fn rooms(&self) -> &[Room] {
        &self.rooms
    }

    /// The clutter boxes.
    pub fn clutter(&self) -> &[ClutterBox] {
        &self.clutter
    }

    /// Adds seeded furniture-sized clutter boxes flush against walls: up to `max_per_room` in
    /// each known room, or one per 25 m² of workspace when the world knows no rooms. Boxes
    /// that would cut off part of the workspace are not placed.
    pub fn add_clutter(&mut self, max_per_room: usize, seed: u64) {
        clutter::furnish(self, max_per_room, seed);
    }

    /// The colour of a wall surface at world point `point` and height `z`: a seeded tint per
    /// 1 m block of wall with a stripe texture, so that images carry place information.
    pub fn wall_colour(&self, point: [f64; 2], z: f64) -> Rgb {
        appearance::wall_colour(self.appearance_seed, point, z)
    }

    /// Floor (`z = 0`) or ceiling colour at a world point.
    pub fn floor_colour(&self, point: [f64; 2], ceiling: bool) -> Rgb {
        appearance::floor_colour(point, ceiling)
    }
}
