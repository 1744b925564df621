//! Overlap of two grids: intersection over union of the known (free or occupied) cells, after
//! expressing one grid in the other's frame, and the share of one grid's known cells that the
//! other observed too (what leaving a location tests,
//! `docs/reference-differences.md#leaving-a-location`).

use super::LocalGrid;
use crate::pose::Pose2;

impl LocalGrid {
    /// `|known_a ∧ known_b| / |known_a ∨ known_b|` over the cells of `self` (= a), with `other`
    /// (= b) pulled into a's frame through `self_from_other`. Returns 0 when both are empty.
    pub fn iou(&self, other: &LocalGrid, self_from_other: Pose2) -> f64 {
        let counts = self.overlap(other, self_from_other);
        share(counts.both, counts.either)
    }

    /// `|known_a ∧ known_b| / |known_b|`: the share of `other`'s (= b) observed cells that
    /// `self` (= a) observed too, with b pulled into a's frame through `self_from_other`.
    /// Returns 0 when b is empty.
    pub fn coverage_of(&self, other: &LocalGrid, self_from_other: Pose2) -> f64 {
        let counts = self.overlap(other, self_from_other);
        share(counts.both, counts.other)
    }

    /// The counts over the cells that `other` can reach ([`LocalGrid::reachable_window`]);
    /// every other cell of a sees b unknown and adds its own known cells to the union only.
    fn overlap(&self, other: &LocalGrid, self_from_other: Pose2) -> OverlapCounts {
        let mut counts = OverlapCounts {
            either: self.known_cells(),
            ..OverlapCounts::default()
        };
        let Some(window) = other.reachable_window(self_from_other) else {
            return counts;
        };
        let (cells, size) = (self.cells(), self.size());
        other.for_each_pulled_back_in(self_from_other.inverse(), &window, |row, col, cell_b| {
            let known_a = cells[row * size + col].is_known();
            let known_b = cell_b.is_known();
            counts.both += usize::from(known_a && known_b);
            counts.either += usize::from(!known_a && known_b);
            counts.other += usize::from(known_b);
        });
        counts
    }
}

/// Observed-cell counts of two grids in one frame.
#[derive(Default)]
struct OverlapCounts {
    both: usize,
    either: usize,
    other: usize,
}

fn share(part: usize, whole: usize) -> f64 {
    if whole == 0 {
        0.0
    } else {
        part as f64 / whole as f64
    }
}

#[cfg(test)]
mod tests {
    use crate::grid::{Cell, GridGeometry, LocalGrid};
    use crate::pose::Pose2;

    fn square(offset_rows: usize) -> LocalGrid {
        let mut grid = LocalGrid::unknown(GridGeometry::new(0.1, 5.0));
        for row in 20 + offset_rows..40 + offset_rows {
            for col in 20..40 {
                grid.set(row, col, Cell::Free);
            }
        }
        grid
    }

    #[test]
    fn iou_of_identical_grids_is_one() {
        let grid = square(0);
        assert!((grid.iou(&grid, Pose2::IDENTITY) - 1.0).abs() < 1e-12);
    }

    #[test]
    fn iou_uses_the_relative_pose() {
        let a = square(0);
        let b = square(10); // the same square 1 m further along x
        assert!((a.iou(&b, Pose2::IDENTITY) - 1.0 / 3.0).abs() < 1e-9);
        // b's frame sits 1 m behind a's: b's content is then exactly a's.
        assert!((a.iou(&b, Pose2::new(-1.0, 0.0, 0.0)) - 1.0).abs() < 1e-9);
        let empty = LocalGrid::unknown(a.geometry());
        assert_eq!(empty.iou(&empty, Pose2::IDENTITY), 0.0);
    }

    #[test]
    fn coverage_is_the_share_of_the_other_grid_observed() {
        let small = square(10);
        let mut large = square(0);
        for row in 40..50 {
            for col in 20..40 {
                large.set(row, col, Cell::Free);
            }
        }
        // `large` holds all of `small` (rows 30..50) and more: full coverage, IoU 2/3.
        assert!((large.coverage_of(&small, Pose2::IDENTITY) - 1.0).abs() < 1e-12);
        assert!((large.iou(&small, Pose2::IDENTITY) - 2.0 / 3.0).abs() < 1e-9);
        // Two thirds of `large` lie in `small`.
        assert!((small.coverage_of(&large, Pose2::IDENTITY) - 2.0 / 3.0).abs() < 1e-9);
        let empty = LocalGrid::unknown(small.geometry());
        assert_eq!(large.coverage_of(&empty, Pose2::IDENTITY), 0.0);
    }

    proptest::proptest! {
        #[test]
        fn overlap_counts_every_cell(x in -6.0..6.0f64, y in -6.0..6.0f64, theta in -3.2..3.2f64) {
            let (a, b) = (square(0), square(15));
            let self_from_other = Pose2::new(x, y, theta);
            // b in a's frame, every cell visited (the warp is tested against that).
            let pulled = b.warped(self_from_other);
            let (mut both, mut either) = (0usize, 0usize);
            for (cell_a, cell_b) in a.cells().iter().zip(pulled.cells()) {
                both += usize::from(cell_a.is_known() && cell_b.is_known());
                either += usize::from(cell_a.is_known() || cell_b.is_known());
            }
            let iou = if either == 0 { 0.0 } else { both as f64 / either as f64 };
            proptest::prop_assert_eq!(a.iou(&b, self_from_other), iou);
        }
    }
}
