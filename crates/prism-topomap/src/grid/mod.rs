//! Local occupancy grid of a location (Sec. IV-C; only the occupancy the authors' code keeps
//! among its layers, `docs/reference-differences.md#grid-storage`).
//!
//! A grid is square and centred on the robot at the moment it was built: `size = 2·radius /
//! resolution` cells per side (360 for 18 m at 0.1 m). Cell `(row, col)` covers the metric
//! square whose centre is `x = (row + ½)·resolution − radius`, `y = (col + ½)·resolution −
//! radius` in the grid's own frame, so rows run along x (forward) and columns along y (left).
//! The same floor-based rounding is used for projection, the inside test and warping (the
//! authors' code mixes round, floor and truncation,
//! `docs/reference-differences.md#warping-and-rounding`).

mod extent;
mod fuse;
mod iou;
mod packed;
mod raycast;
mod warp;

pub use packed::PackedGrid;

use serde::{Deserialize, Serialize};

/// Label of one grid cell.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[repr(u8)]
pub enum Cell {
    /// Never observed.
    #[default]
    Unknown = 0,
    /// Observed free space.
    Free = 1,
    /// An obstacle (wall) return.
    Occupied = 2,
}

impl Cell {
    /// Free or occupied.
    pub fn is_known(self) -> bool {
        self != Cell::Unknown
    }

    /// The label of a 2-bit code; code 3 is unused and reads as unknown.
    pub fn from_code(code: u8) -> Cell {
        match code {
            1 => Cell::Free,
            2 => Cell::Occupied,
            _ => Cell::Unknown,
        }
    }
}

/// Geometry shared by every grid of a map.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct GridGeometry {
    /// Metres per cell.
    pub resolution: f64,
    /// Cells per side.
    pub size: usize,
}

impl GridGeometry {
    /// The geometry of a grid of `radius` metres half-size at `resolution` metres per cell.
    pub fn new(resolution: f64, radius: f64) -> Self {
        let half = (radius / resolution).round().max(1.0) as usize;
        Self {
            resolution,
            size: 2 * half,
        }
    }

    /// Half-size of the grid, metres.
    pub fn radius(&self) -> f64 {
        self.size as f64 * self.resolution / 2.0
    }

    /// The cell containing a metric point of the grid frame, if inside the grid: the floor of
    /// its continuous cell coordinates `(p + radius) / resolution`. Those are tested against
    /// `[0, size)` first, and the cast then takes the floor (it truncates, and they are not
    /// negative): `⌊u⌋ ∈ [0, size) ⟺ u ∈ [0, size)` for an integer `size`. This runs at every
    /// step of every ray, so it saves the rounding there.
    pub fn cell_of(&self, point: [f64; 2]) -> Option<(usize, usize)> {
        let [row, col] = self.cell_coordinates(point);
        self.cell_at(row, col)
    }

    /// The continuous cell coordinates `(p + radius) / resolution` of a metric point, whose
    /// floors are its cell's row and column ([`Self::cell_at`]).
    #[inline(always)]
    pub fn cell_coordinates(&self, point: [f64; 2]) -> [f64; 2] {
        let radius = self.radius();
        [
            (point[0] + radius) / self.resolution,
            (point[1] + radius) / self.resolution,
        ]
    }

    /// The cell at continuous cell coordinates `(row, col)`, if inside the grid.
    #[inline(always)]
    pub fn cell_at(&self, row: f64, col: f64) -> Option<(usize, usize)> {
        let limit = self.size as f64;
        if row >= 0.0 && col >= 0.0 && row < limit && col < limit {
            Some((row as usize, col as usize))
        } else {
            None
        }
    }

    /// Metric centre of a cell in the grid frame.
    pub fn centre_of(&self, row: usize, col: usize) -> [f64; 2] {
        let radius = self.radius();
        [
            (row as f64 + 0.5) * self.resolution - radius,
            (col as f64 + 0.5) * self.resolution - radius,
        ]
    }
}

/// A robot-centred occupancy grid, one label per cell, row-major.
#[derive(Clone, Debug, PartialEq)]
pub struct LocalGrid {
    geometry: GridGeometry,
    cells: Vec<Cell>,
    /// Sums of the cells, remembered until a cell changes.
    extent: extent::Extent,
}

impl LocalGrid {
    /// An all-unknown grid.
    pub fn unknown(geometry: GridGeometry) -> Self {
        Self {
            geometry,
            cells: vec![Cell::Unknown; geometry.size * geometry.size],
            extent: extent::Extent::default(),
        }
    }

    /// The grid's geometry.
    pub fn geometry(&self) -> GridGeometry {
        self.geometry
    }

    /// Cells per side.
    pub fn size(&self) -> usize {
        self.geometry.size
    }

    /// All cells, row-major.
    pub fn cells(&self) -> &[Cell] {
        &self.cells
    }

    /// Metric centres (grid frame) of the occupied cells, row-major.
    pub fn wall_points(&self) -> Vec<[f64; 2]> {
        let Some(window) = self.wall_window(0) else {
            return Vec::new();
        };
        let geometry = self.geometry;
        let mut points = Vec::new();
        for row in window.rows {
            let line = &self.cells[row * geometry.size..][window.cols.clone()];
            for (col, cell) in (window.cols.start..).zip(line) {
                if *cell == Cell::Occupied {
                    points.push(geometry.centre_of(row, col));
                }
            }
        }
        points
    }

    /// The label at `(row, col)`.
    pub fn get(&self, row: usize, col: usize) -> Cell {
        self.cells[row * self.geometry.size + col]
    }

    /// Sets the label at `(row, col)`.
    pub fn set(&mut self, row: usize, col: usize, cell: Cell) {
        let size = self.geometry.size;
        self.cells[row * size + col] = cell;
        self.extent.forget();
    }

    /// The label of the cell containing a metric point of the grid frame (unknown outside).
    pub fn at_point(&self, point: [f64; 2]) -> Cell {
        match self.geometry.cell_of(point) {
            Some((row, col)) => self.get(row, col),
            None => Cell::Unknown,
        }
    }

    /// True when the point (grid frame, metres) lies in the observed area (free or occupied),
    /// the authors' "inside" test (`docs/reference-differences.md#leaving-a-location`).
    pub fn contains_point(&self, point: [f64; 2]) -> bool {
        self.at_point(point).is_known()
    }

    /// True when some observed cell lies within `radius` metres of the point (grid frame):
    /// the inside test for a robot of that footprint. `radius` 0 is [`Self::contains_point`].
    pub fn observed_near(&self, point: [f64; 2], radius: f64) -> bool {
        if self.contains_point(point) {
            return true;
        }
        let resolution = self.geometry.resolution;
        let reach = (radius / resolution).ceil() as isize;
        let Some((row, col)) = self.geometry.cell_of(point) else {
            return false;
        };
        let size = self.geometry.size as isize;
        for dr in -reach..=reach {
            for dc in -reach..=reach {
                let (r, c) = (row as isize + dr, col as isize + dc);
                if r < 0 || c < 0 || r >= size || c >= size {
                    continue;
                }
                let centre = self.geometry.centre_of(r as usize, c as usize);
                let near = (centre[0] - point[0]).hypot(centre[1] - point[1]) <= radius;
                if near && self.get(r as usize, c as usize).is_known() {
                    return true;
                }
            }
        }
        false
    }

    /// Number of cells with the given label.
    pub fn count(&self, cell: Cell) -> usize {
        self.cells.iter().filter(|c| **c == cell).count()
    }

    /// The smallest window holding every cell that satisfies `keep`, grown by `margin` cells
    /// and clipped to the grid; `None` when no cell does.
    pub fn bounding_window(&self, margin: usize, keep: impl Fn(Cell) -> bool) -> Option<Window> {
        let size = self.size();
        let wanted = [Cell::Unknown, Cell::Free, Cell::Occupied].map(&keep);
        let (mut rows, mut cols) = ((usize::MAX, 0), (usize::MAX, 0));
        for (row, line) in self.cells.chunks_exact(size).enumerate() {
            if !holds_any(line, wanted) {
                continue;
            }
            // The first and last kept cells, looked for a block at a time.
            let blocks = || line.chunks(SEARCH_BLOCK).enumerate();
            let held = |(_, block): &(usize, &[Cell])| holds_any(block, wanted);
            let Some(first) = blocks().find(held).and_then(|(k, block)| {
                let at = block.iter().position(|cell| keep(*cell))?;
                Some(k * SEARCH_BLOCK + at)
            }) else {
                continue;
            };
            let last = blocks()
                .rev()
                .find(held)
                .and_then(|(k, block)| {
                    let at = block.iter().rposition(|cell| keep(*cell))?;
                    Some(k * SEARCH_BLOCK + at)
                })
                .unwrap_or(first);
            rows = (rows.0.min(row), rows.1.max(row));
            cols = (cols.0.min(first), cols.1.max(last));
        }
        (rows.0 != usize::MAX).then(|| Window {
            rows: rows.0.saturating_sub(margin)..(rows.1 + margin + 1).min(size),
            cols: cols.0.saturating_sub(margin)..(cols.1 + margin + 1).min(size),
        })
    }
}

/// Cells of a row that [`LocalGrid::bounding_window`] tests at once for a kept one before
/// it looks cell by cell.
const SEARCH_BLOCK: usize = 32;

/// Whether `line` holds a cell of a label marked in `wanted` (indexed by label code): the
/// OR of the codes (Free sets bit 0, Occupied bit 1) and their minimum (0 for Unknown) are
/// two passes without a branch, which the compiler vectorizes, so rows without such a cell,
/// most of a grid's, cost a fraction of a cell-by-cell search.
fn holds_any(line: &[Cell], wanted: [bool; 3]) -> bool {
    let codes = line.iter().map(|cell| *cell as u8);
    let either = codes.clone().fold(0u8, |acc, code| acc | code);
    (wanted[1] && either & 1 != 0)
        || (wanted[2] && either & 2 != 0)
        || (wanted[0] && codes.fold(u8::MAX, u8::min) == 0)
}

/// A rectangle of cells, `rows × cols` (half-open ranges).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Window {
    /// Row range.
    pub rows: std::ops::Range<usize>,
    /// Column range.
    pub cols: std::ops::Range<usize>,
}

impl Window {
    /// The smallest window holding both.
    pub fn union(&self, other: &Window) -> Window {
        Window {
            rows: self.rows.start.min(other.rows.start)..self.rows.end.max(other.rows.end),
            cols: self.cols.start.min(other.cols.start)..self.cols.end.max(other.cols.end),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        /// Points inside, outside and on the cell borders of the grid: the cell is the floor
        /// of the continuous coordinates, when that lies in the grid.
        #[test]
        fn the_cell_of_a_point_is_the_floor_of_its_coordinates(
            cells in (-3i32..40, -3i32..40),
            offsets in (prop_oneof![Just(0.0), Just(-1e-12), Just(1e-12), -1.0..1.0f64], -1.0..1.0f64),
        ) {
            let geometry = GridGeometry::new(0.1, 1.5);
            let radius = geometry.radius();
            let point = [
                (f64::from(cells.0) + offsets.0) * 0.1 - radius,
                (f64::from(cells.1) + offsets.1) * 0.1 - radius,
            ];
            let floor = |x: f64| ((x + radius) / geometry.resolution).floor();
            let (row, col) = (floor(point[0]), floor(point[1]));
            let limit = geometry.size as f64;
            let expected = (row >= 0.0 && col >= 0.0 && row < limit && col < limit)
                .then_some((row as usize, col as usize));
            prop_assert_eq!(geometry.cell_of(point), expected);
        }

        /// The window of every label set, cell by cell.
        #[test]
        fn bounding_window_holds_exactly_the_kept_cells(
            cells in proptest::collection::vec((0usize..20, 0usize..20, 0u8..3), 0..8),
            margin in 0usize..3,
        ) {
            let mut grid = LocalGrid::unknown(GridGeometry::new(0.1, 1.0));
            for (row, col, code) in cells {
                grid.set(row, col, Cell::from_code(code));
            }
            let size = grid.size();
            let keeps: [fn(Cell) -> bool; 3] =
                [Cell::is_known, |c| c == Cell::Occupied, |c| c == Cell::Unknown];
            for keep in keeps {
                let kept: Vec<(usize, usize)> = (0..size * size)
                    .map(|k| (k / size, k % size))
                    .filter(|&(r, c)| keep(grid.get(r, c)))
                    .collect();
                let expected = (!kept.is_empty()).then(|| {
                    let rows = kept.iter().map(|p| p.0);
                    let cols = kept.iter().map(|p| p.1);
                    Window {
                        rows: rows.clone().min().unwrap().saturating_sub(margin)
                            ..(rows.max().unwrap() + margin + 1).min(size),
                        cols: cols.clone().min().unwrap().saturating_sub(margin)
                            ..(cols.max().unwrap() + margin + 1).min(size),
                    }
                });
                prop_assert_eq!(grid.bounding_window(margin, keep), expected);
            }
            let walls: Vec<[f64; 2]> = (0..size * size)
                .filter(|k| grid.cells[*k] == Cell::Occupied)
                .map(|k| grid.geometry.centre_of(k / size, k % size))
                .collect();
            prop_assert_eq!(grid.wall_points(), walls);
        }
    }

    #[test]
    fn observed_near_looks_around_the_point_within_the_radius() {
        let mut grid = LocalGrid::unknown(GridGeometry::new(0.1, 2.0));
        // Observed: the half plane x ≥ 0 (rows 20 and up), as a forward 180° scan sees it.
        for row in 20..40 {
            for col in 0..40 {
                grid.set(row, col, Cell::Free);
            }
        }
        let behind = [-0.2, 0.0];
        assert!(!grid.contains_point(behind));
        assert!(grid.observed_near(behind, 0.5));
        assert!(!grid.observed_near(behind, 0.1));
        assert!(!grid.observed_near([-1.5, 0.0], 0.5));
        assert!(grid.observed_near([0.5, 0.5], 0.0));
    }
}
