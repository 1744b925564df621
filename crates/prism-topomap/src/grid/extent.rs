//! What a grid's cells add up to, remembered: the window of its known cells, the window of its
//! walls and the number of known cells. A grid is read far more often than it is written
//! (a frame's grid is warped and scored against several locations, a location's grid against
//! every frame that tracks in it), and each of these is otherwise a pass over every cell.
//! They are computed on first use and forgotten when a cell changes, so they always equal a
//! fresh scan.

use super::{Cell, LocalGrid, Window};
use std::sync::OnceLock;

/// The remembered sums of one grid (module doc). Two grids with the same cells are equal
/// whatever each has remembered.
#[derive(Clone, Debug, Default)]
pub(super) struct Extent {
    known: OnceLock<Option<Window>>,
    walls: OnceLock<Option<Window>>,
    known_count: OnceLock<usize>,
}

impl PartialEq for Extent {
    fn eq(&self, _: &Self) -> bool {
        true
    }
}

impl Extent {
    /// What a grid whose known cells are exactly `window` remembers from the start.
    pub(super) fn with_known_window(window: Option<Window>) -> Self {
        let extent = Self::default();
        let _ = extent.known.set(window);
        extent
    }

    /// Forgets everything; called whenever a cell may have changed.
    pub(super) fn forget(&mut self) {
        self.known.take();
        self.walls.take();
        self.known_count.take();
    }
}

impl LocalGrid {
    /// The smallest window holding every known (free or occupied) cell, grown by `margin`
    /// cells and clipped to the grid; `None` when no cell is known. Equal to
    /// `bounding_window(margin, Cell::is_known)`, computed once.
    pub fn known_window(&self, margin: usize) -> Option<Window> {
        let window = self
            .extent
            .known
            .get_or_init(|| self.bounding_window(0, Cell::is_known));
        window.as_ref().map(|w| w.grown(margin, self.size()))
    }

    /// [`Self::known_window`] of the occupied cells.
    pub fn wall_window(&self, margin: usize) -> Option<Window> {
        let window = self
            .extent
            .walls
            .get_or_init(|| self.bounding_window(0, |cell| cell == Cell::Occupied));
        window.as_ref().map(|w| w.grown(margin, self.size()))
    }

    /// Number of observed (free or occupied) cells.
    pub fn known_cells(&self) -> usize {
        *self.extent.known_count.get_or_init(|| {
            let Some(window) = self.known_window(0) else {
                return 0;
            };
            let size = self.size();
            window
                .rows
                .map(|row| {
                    self.cells[row * size..][window.cols.clone()]
                        .iter()
                        .filter(|c| c.is_known())
                        .count()
                })
                .sum()
        })
    }
}

impl Window {
    /// This window grown by `margin` cells on every side, clipped to a `size`-cell grid.
    pub fn grown(&self, margin: usize, size: usize) -> Window {
        Window {
            rows: self.rows.start.saturating_sub(margin)..(self.rows.end + margin).min(size),
            cols: self.cols.start.saturating_sub(margin)..(self.cols.end + margin).min(size),
        }
    }
}

#[cfg(test)]
mod tests {
    use crate::grid::{Cell, GridGeometry, LocalGrid};
    use crate::pose::Pose2;
    use proptest::prelude::*;

    fn fresh(grid: &LocalGrid) -> LocalGrid {
        let mut copy = LocalGrid::unknown(grid.geometry());
        let size = grid.size();
        for row in 0..size {
            for col in 0..size {
                copy.set(row, col, grid.get(row, col));
            }
        }
        copy
    }

    proptest! {
        /// After any sequence of writes, warps and fusions, the remembered sums are those of a
        /// grid with the same cells that remembered nothing.
        #[test]
        fn remembered_sums_follow_every_change(
            writes in proptest::collection::vec((0usize..30, 0usize..30, 0u8..3), 0..12),
            x in -1.0..1.0f64,
            theta in -3.2..3.2f64,
            margin in 0usize..4,
        ) {
            let mut grid = LocalGrid::unknown(GridGeometry::new(0.1, 1.5));
            let check = |grid: &LocalGrid| {
                let plain = fresh(grid);
                assert_eq!(grid.known_window(margin), plain.bounding_window(margin, Cell::is_known));
                assert_eq!(grid.wall_window(margin), plain.bounding_window(margin, |c| c == Cell::Occupied));
                assert_eq!(grid.known_cells(), plain.cells().iter().filter(|c| c.is_known()).count());
            };
            for (row, col, code) in writes {
                check(&grid);
                grid.set(row, col, Cell::from_code(code));
            }
            check(&grid);
            let warped = grid.warped(Pose2::new(x, 0.3, theta));
            check(&warped);
            grid.fill_unknown_from(&warped, Pose2::new(0.2, x, -theta));
            check(&grid);
            check(&crate::grid::PackedGrid::pack(&grid).unpack());
        }
    }
}
