//! What a grid's cells add up to, remembered: the window of its known cells, the window of its
//! walls and the number of known cells. A grid is read far more often than it is written
//! (a frame's grid is warped and scored against several locations, a location's grid against
//! every frame that tracks in it), and each of these is otherwise a pass over every cell.
//! They are computed on first use and forgotten when a cell changes, so they always equal a
//! fresh scan. Other modules keep what they derive from the cells alone the same way
//! ([`LocalGrid::derived`]: the matcher's masks and wall cells of a location's grid).

use super::{Cell, LocalGrid, Window};
use std::any::Any;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, OnceLock};

/// Data derived from a grid's cells, one value of each type.
type Derived = Vec<Arc<dyn Any + Send + Sync>>;

/// The remembered sums of one grid (module doc). Two grids with the same cells are equal
/// whatever each has remembered.
#[derive(Debug, Default)]
pub(super) struct Extent {
    known: OnceLock<Option<Window>>,
    walls: OnceLock<Option<Window>>,
    known_count: OnceLock<usize>,
    derived: Mutex<Derived>,
    /// Set once anything is remembered, so that forgetting nothing (a grid being built cell
    /// by cell) is one test.
    remembers: AtomicBool,
}

impl Clone for Extent {
    /// A copy of the grid has the same cells, so it may share what was derived from them.
    fn clone(&self) -> Self {
        Self {
            known: self.known.clone(),
            walls: self.walls.clone(),
            known_count: self.known_count.clone(),
            derived: Mutex::new(lock(&self.derived).clone()),
            remembers: AtomicBool::new(self.remembers.load(Ordering::Relaxed)),
        }
    }
}

/// The derived values, also after a thread panicked while holding them (they are only ever
/// added whole, so they are never half-written).
fn lock(derived: &Mutex<Derived>) -> std::sync::MutexGuard<'_, Derived> {
    derived
        .lock()
        .unwrap_or_else(|poisoned| poisoned.into_inner())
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
        extent.remember();
        extent
    }

    fn remember(&self) {
        self.remembers.store(true, Ordering::Relaxed);
    }

    /// Forgets everything; called whenever a cell may have changed.
    pub(super) fn forget(&mut self) {
        if !std::mem::take(self.remembers.get_mut()) {
            return;
        }
        self.known.take();
        self.walls.take();
        self.known_count.take();
        self.derived
            .get_mut()
            .unwrap_or_else(|poisoned| poisoned.into_inner())
            .clear();
    }
}

impl LocalGrid {
    /// The smallest window holding every known (free or occupied) cell, grown by `margin`
    /// cells and clipped to the grid; `None` when no cell is known. Equal to
    /// `bounding_window(margin, Cell::is_known)`, computed once.
    pub fn known_window(&self, margin: usize) -> Option<Window> {
        let window = self.extent.known.get_or_init(|| {
            self.extent.remember();
            self.bounding_window(0, Cell::is_known)
        });
        window.as_ref().map(|w| w.grown(margin, self.size()))
    }

    /// [`Self::known_window`] of the occupied cells.
    pub fn wall_window(&self, margin: usize) -> Option<Window> {
        let window = self.extent.walls.get_or_init(|| {
            self.extent.remember();
            self.bounding_window(0, |cell| cell == Cell::Occupied)
        });
        window.as_ref().map(|w| w.grown(margin, self.size()))
    }

    /// `derive(self)`, computed on the first call for this grid and type `T` and shared by
    /// later ones until a cell changes. `derive` must depend on the cells and geometry
    /// alone.
    pub fn derived<T: Any + Send + Sync>(&self, derive: impl FnOnce(&LocalGrid) -> T) -> Arc<T> {
        let find = |derived: &Derived| {
            derived
                .iter()
                .find_map(|value| value.clone().downcast::<T>().ok())
        };
        if let Some(value) = find(&lock(&self.extent.derived)) {
            return value;
        }
        // Not held while deriving: `derive` may ask for other derived values of this grid.
        let value = Arc::new(derive(self));
        let mut derived = lock(&self.extent.derived);
        match find(&derived) {
            Some(earlier) => earlier,
            None => {
                self.extent.remember();
                derived.push(value.clone());
                value
            }
        }
    }

    /// Number of observed (free or occupied) cells.
    pub fn known_cells(&self) -> usize {
        *self.extent.known_count.get_or_init(|| {
            self.extent.remember();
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

    #[test]
    fn derived_values_are_kept_per_type_until_a_cell_changes() {
        let mut grid = LocalGrid::unknown(GridGeometry::new(0.1, 1.0));
        grid.set(3, 4, Cell::Occupied);
        let walls = |grid: &LocalGrid| grid.count(Cell::Occupied);
        assert_eq!(*grid.derived(walls), 1);
        assert_eq!(*grid.derived(|_| "other type"), "other type");
        // Kept: a different function of the same type is not called again.
        assert_eq!(*grid.derived(|_| 7usize), 1);
        let copy = grid.clone();
        grid.set(5, 5, Cell::Occupied);
        assert_eq!(*grid.derived(walls), 2);
        assert_eq!(*copy.derived(|_| 7usize), 1);
    }
}
