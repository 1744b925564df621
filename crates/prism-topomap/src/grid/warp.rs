//! Nearest-neighbour warping by inverse mapping (`DESIGN.md`: never interpolate labels,
//! never forward-splat).
//!
//! To express a grid recorded in frame `src` in frame `dst`, every cell centre `p` of the
//! destination is pulled back, `q = src_from_dst · p`, and takes the label of the source cell
//! containing `q` (unknown when `q` falls outside the source grid).

use super::{Cell, LocalGrid};
use crate::pose::Pose2;

impl LocalGrid {
    /// Visits every cell of a destination grid with this grid's geometry, passing its
    /// row-major index and the label of `self` found at `src_from_dst · centre`.
    pub(crate) fn for_each_pulled_back(
        &self,
        src_from_dst: Pose2,
        mut visit: impl FnMut(usize, Cell),
    ) {
        let geometry = self.geometry();
        let size = geometry.size;
        let resolution = geometry.resolution;
        let radius = geometry.radius();
        let (sin, cos) = src_from_dst.theta.sin_cos();
        // Column step of the pulled-back point: R · (0, resolution).
        let step = [-sin * resolution, cos * resolution];
        let limit = size as f64;
        for row in 0..size {
            let first = src_from_dst.transform_point(geometry.centre_of(row, 0));
            // Continuous cell coordinates of the pulled-back point in the source grid.
            let mut u = (first[0] + radius) / resolution;
            let mut v = (first[1] + radius) / resolution;
            let du = step[0] / resolution;
            let dv = step[1] / resolution;
            for col in 0..size {
                let cell = if u >= 0.0 && v >= 0.0 && u < limit && v < limit {
                    self.get(u as usize, v as usize)
                } else {
                    Cell::Unknown
                };
                visit(row * size + col, cell);
                u += du;
                v += dv;
            }
        }
    }

    /// This grid (recorded in `src`) expressed in frame `dst`, given `dst_from_src`.
    pub fn warped(&self, dst_from_src: Pose2) -> LocalGrid {
        let mut out = LocalGrid::unknown(self.geometry());
        let cells = &mut out.cells;
        self.for_each_pulled_back(dst_from_src.inverse(), |index, cell| cells[index] = cell);
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grid::GridGeometry;
    use proptest::prelude::*;

    fn sample_grid() -> LocalGrid {
        let mut grid = LocalGrid::unknown(GridGeometry::new(0.1, 6.0));
        for k in 10..100 {
            grid.set(k, 40, Cell::Occupied);
            grid.set(70, k, Cell::Free);
        }
        grid
    }

    #[test]
    fn a_point_moves_with_the_transform() {
        let mut grid = LocalGrid::unknown(GridGeometry::new(0.1, 6.0));
        // A cell centre, so that no rounding is involved.
        let (row, col) = grid.geometry().cell_of([1.05, 0.05]).unwrap();
        grid.set(row, col, Cell::Occupied);
        // d_from_s = (−1, 0, 0): the point (1.05, 0.05) of s lies at (0.05, 0.05) in d.
        let warped = grid.warped(Pose2::new(-1.0, 0.0, 0.0));
        assert_eq!(warped.at_point([0.05, 0.05]), Cell::Occupied);
        assert_eq!(warped.count(Cell::Occupied), 1);
        // Turned by 90°: (1.05, 0.05) → (−0.05, 1.05).
        let turned = grid.warped(Pose2::new(0.0, 0.0, std::f64::consts::FRAC_PI_2));
        assert_eq!(turned.at_point([-0.05, 1.05]), Cell::Occupied);
    }

    #[test]
    fn identity_warp_is_exact() {
        let grid = sample_grid();
        assert_eq!(grid.warped(Pose2::IDENTITY), grid);
    }

    proptest! {
        #[test]
        fn warp_round_trip_keeps_labels(x in -1.0..1.0f64, y in -1.0..1.0f64, theta in -3.1..3.1f64) {
            let grid = sample_grid();
            let dst_from_src = Pose2::new(x, y, theta);
            let back = grid.warped(dst_from_src).warped(dst_from_src.inverse());
            // Nearest-neighbour resampling twice may move a label by one cell, never invent one.
            let occupied = grid.count(Cell::Occupied) as f64;
            let kept = back.count(Cell::Occupied) as f64;
            prop_assert!((kept - occupied).abs() <= 0.5 * occupied, "{kept} vs {occupied}");
            let size = grid.size();
            for row in 1..size - 1 {
                for col in 1..size - 1 {
                    if back.get(row, col) != Cell::Occupied {
                        continue;
                    }
                    let near = (row - 1..=row + 1)
                        .any(|r| (col - 1..=col + 1).any(|c| grid.get(r, c) == Cell::Occupied));
                    prop_assert!(near, "occupied cell ({row}, {col}) invented");
                }
            }
        }
    }
}
