//! Fusing a second scan into a grid where the grid saw nothing: a location's grid built from
//! one scan of a 180° laser covers only the half-plane ahead of its origin, so the scans taken
//! just before it (which saw the area behind the origin) complete it.

use super::{Cell, LocalGrid};
use crate::pose::Pose2;

impl LocalGrid {
    /// Fills the unknown cells of this grid with the labels of `other` (recorded in its own
    /// frame), pulled in through `self_from_other` by nearest-neighbour inverse mapping.
    /// Observed cells keep their labels: the grid's own scan always wins.
    pub fn fill_unknown_from(&mut self, other: &LocalGrid, self_from_other: Pose2) {
        // Outside the window `other` can reach, it is unknown and would change nothing.
        let Some(window) = other.reachable_window(self_from_other) else {
            return;
        };
        self.extent.forget();
        let size = self.size();
        let cells = &mut self.cells;
        other.for_each_pulled_back_in(self_from_other.inverse(), &window, |row, col, cell| {
            let own = &mut cells[row * size + col];
            if *own == Cell::Unknown {
                *own = cell;
            }
        });
    }
}

#[cfg(test)]
mod tests {
    use crate::grid::{Cell, GridGeometry, LocalGrid};
    use crate::pose::Pose2;

    #[test]
    fn fills_only_unknown_cells_at_the_right_place() {
        let geometry = GridGeometry::new(0.1, 2.0);
        let mut grid = LocalGrid::unknown(geometry);
        grid.set(20, 20, Cell::Free);
        let mut other = LocalGrid::unknown(geometry);
        other.set(20, 20, Cell::Occupied);
        other.set(10, 20, Cell::Occupied);
        // `other` was recorded 1 m ahead of `grid`'s origin: its cell (10, 20) at x = −0.95 m
        // lands at x = 0.05 m, cell (20, 20), which `grid` observed itself and keeps; its
        // origin cell lands 1 m ahead, cell (30, 20).
        grid.fill_unknown_from(&other, Pose2::new(1.0, 0.0, 0.0));
        assert_eq!(grid.get(20, 20), Cell::Free);
        assert_eq!(grid.get(30, 20), Cell::Occupied);
        assert_eq!(grid.known_cells(), 2);
    }
}
