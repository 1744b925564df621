//! The nearest wall cell to a point, for the dense refinement ([`super::refine`]): the grid's
//! occupied cells as one bit per cell, row by row over the window that holds them, so the
//! search square around a point visits only its wall cells, in the order of a cell-by-cell
//! scan (rows, then columns, ascending), and finds the same cell.

use super::bit_rows::{BitRows, LabelMasks};
use crate::grid::{GridGeometry, LocalGrid, Window};

/// The occupied cells of a grid.
pub struct WallCells {
    geometry: GridGeometry,
    /// The rows and columns that hold every wall cell.
    window: Window,
    /// The walls of `window`, a bit per cell.
    walls: BitRows,
    /// Wall cells before each word of `walls`: a wall's index is its rank in scan order.
    before: Vec<u32>,
    /// How many wall cells there are.
    count: usize,
}

impl WallCells {
    /// The wall cells of `grid`.
    pub fn of(grid: &LocalGrid) -> Self {
        let window = grid.wall_window(0).unwrap_or(Window {
            rows: 0..0,
            cols: 0..0,
        });
        let walls = LabelMasks::of(grid, &window).walls;
        let mut count = 0;
        let before = walls
            .words()
            .iter()
            .map(|word| {
                let here = count;
                count += word.count_ones();
                here
            })
            .collect();
        Self {
            geometry: grid.geometry(),
            window,
            walls,
            before,
            count: count as usize,
        }
    }

    /// How many wall cells there are.
    pub fn len(&self) -> usize {
        self.count
    }

    /// True when the grid has no wall.
    pub fn is_empty(&self) -> bool {
        self.count == 0
    }

    /// The index of wall cell `(row, col)` (its rank in scan order), `None` if it is no wall.
    pub fn index(&self, row: usize, col: usize) -> Option<usize> {
        if !self.window.rows.contains(&row) || !self.window.cols.contains(&col) {
            return None;
        }
        let c = col - self.window.cols.start;
        let word = (row - self.window.rows.start) * self.walls.words_per_row() + c / 64;
        let bits = self.walls.words()[word];
        let bit = 1u64 << (c % 64);
        (bits & bit != 0).then(|| (self.before[word] + (bits & (bit - 1)).count_ones()) as usize)
    }

    /// The wall cells of grid row `row` with columns in `cols` (inclusive), ascending.
    fn in_row(&self, row: usize, cols: (usize, usize)) -> impl Iterator<Item = usize> + '_ {
        let start = self.window.cols.start;
        let first = cols.0.max(start);
        let last = cols.1.min(self.window.cols.end.saturating_sub(1));
        let line = if self.window.rows.contains(&row) && first <= last {
            self.walls.row(row - self.window.rows.start)
        } else {
            &[]
        };
        let (low, high) = (first.saturating_sub(start), last.saturating_sub(start));
        // An empty `line` (a row without walls in reach) yields no word.
        let words = (low / 64..=high / 64).filter_map(|w| Some((w, *line.get(w)?)));
        words.flat_map(move |(w, mut word)| {
            if w == low / 64 {
                word &= u64::MAX << (low % 64);
            }
            if w == high / 64 {
                word &= u64::MAX >> (63 - high % 64);
            }
            std::iter::from_fn(move || {
                (word != 0).then(|| {
                    let bit = word.trailing_zeros() as usize;
                    word &= word - 1;
                    start + w * 64 + bit
                })
            })
        })
    }

    /// The nearest wall cell within `gate` metres of `point` (squared distance between the
    /// point and the cell's centre; the first in scan order among equally near ones), if any.
    ///
    /// The rows of the search square are visited from the point's row outwards. A row's
    /// cells are at least its squared distance along x, `dx²`, away, which grows row by row
    /// in each direction; once it exceeds the nearest distance found (or the gate), no cell
    /// of that row or of the rows beyond can be nearer, or as near. Ties go to the cell first
    /// in scan order, `(row, col)` ascending, as in a scan of the whole square.
    pub fn nearest(&self, point: [f64; 2], gate: f64) -> Option<(usize, usize)> {
        let (row, col) = self.geometry.cell_of(point)?;
        let reach = (gate / self.geometry.resolution).ceil() as usize;
        let last = self.geometry.size - 1;
        let cols = (col.saturating_sub(reach), (col + reach).min(last));
        let gate_squared = gate * gate;
        let mut best: Option<(f64, (usize, usize))> = None;
        // Searches row `r`; false once it and the rows beyond it are too far.
        let mut search_row = |r: usize| -> bool {
            let dx_squared = (self.geometry.centre_of(r, 0)[0] - point[0]).powi(2);
            if dx_squared > gate_squared || best.is_some_and(|(b, _)| dx_squared > b) {
                return false;
            }
            for c in self.in_row(r, cols) {
                let centre = self.geometry.centre_of(r, c);
                let d = (centre[0] - point[0]).powi(2) + (centre[1] - point[1]).powi(2);
                let better = best.is_none_or(|(b, cell)| d < b || (d == b && (r, c) < cell));
                if d <= gate_squared && better {
                    best = Some((d, (r, c)));
                }
            }
            true
        };
        search_row(row);
        let (mut below, mut above) = (true, true);
        for k in 1..=reach {
            below = below && k <= row && search_row(row - k);
            above = above && row + k <= last && search_row(row + k);
            if !below && !above {
                break;
            }
        }
        best.map(|(_, cell)| cell)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grid::Cell;
    use proptest::prelude::*;

    /// The plain search: every cell of the square around the point.
    fn nearest_by_scan(grid: &LocalGrid, point: [f64; 2], gate: f64) -> Option<(usize, usize)> {
        let geometry = grid.geometry();
        let (row, col) = geometry.cell_of(point)?;
        let reach = (gate / geometry.resolution).ceil() as usize;
        let size = grid.size();
        let mut best: Option<((usize, usize), f64)> = None;
        for r in row.saturating_sub(reach)..=(row + reach).min(size - 1) {
            for c in col.saturating_sub(reach)..=(col + reach).min(size - 1) {
                if grid.get(r, c) != Cell::Occupied {
                    continue;
                }
                let centre = geometry.centre_of(r, c);
                let d = (centre[0] - point[0]).powi(2) + (centre[1] - point[1]).powi(2);
                if d <= gate * gate && best.is_none_or(|(_, b)| d < b) {
                    best = Some(((r, c), d));
                }
            }
        }
        best.map(|(cell, _)| cell)
    }

    proptest! {
        /// Random walls (up to the grid's border, across word boundaries) and points: the
        /// cell of the plain search.
        #[test]
        fn the_nearest_wall_is_that_of_the_plain_search(
            walls in proptest::collection::vec((0usize..160, 0usize..160), 0..300),
            points in proptest::collection::vec((-8.5f64..8.5, -8.5f64..8.5), 1..40),
            gate in prop_oneof![Just(0.15), Just(0.5), 0.05f64..1.5],
        ) {
            let mut grid = LocalGrid::unknown(GridGeometry::new(0.1, 8.0));
            for (row, col) in walls {
                if row < grid.size() && col < grid.size() {
                    grid.set(row, col, Cell::Occupied);
                }
            }
            let cells = WallCells::of(&grid);
            for (x, y) in points {
                prop_assert_eq!(cells.nearest([x, y], gate), nearest_by_scan(&grid, [x, y], gate));
                // On cell corners and edge midpoints, where walls tie.
                let snapped = [(x / 0.05).round() * 0.05, (y / 0.05).round() * 0.05];
                prop_assert_eq!(cells.nearest(snapped, gate), nearest_by_scan(&grid, snapped, gate));
            }
            // The indices number the walls in scan order.
            let size = grid.size();
            let indices: Vec<Option<usize>> = (0..size * size)
                .map(|k| cells.index(k / size, k % size))
                .collect();
            let walls: Vec<usize> = indices.iter().flatten().copied().collect();
            prop_assert_eq!(walls, (0..cells.len()).collect::<Vec<_>>());
            prop_assert_eq!(cells.len(), grid.count(Cell::Occupied));
        }
    }
}
