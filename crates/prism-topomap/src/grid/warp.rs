//! Nearest-neighbour warping by inverse mapping: never interpolate labels, never forward-splat
//! (the authors' code warps bilinearly, `docs/reference-differences.md#warping-and-rounding`).
//!
//! To express a grid recorded in frame `src` in frame `dst`, every cell centre `p` of the
//! destination is pulled back, `q = src_from_dst · p`, and takes the label of the source cell
//! containing `q` (unknown when `q` falls outside the source grid).

use super::{Cell, LocalGrid, Window};
use crate::pose::Pose2;

impl LocalGrid {
    /// Visits the cells of `window` of a destination grid with this grid's geometry, passing
    /// each one's row, column and the label of `self` found at `src_from_dst · centre`.
    ///
    /// The pulled-back point moves by the constant step `R · (0, resolution)` along a row; it
    /// is accumulated from column 0 whatever the window, so that a cell's label does not
    /// depend on the window it was visited in. Rows are visited two at a time, column by
    /// column (the order is otherwise unspecified): each row's accumulation is a chain of
    /// dependent additions, and two chains side by side take the time of one. On x86-64 the
    /// two rows' points share SSE2 registers ([`PulledBackPair`]).
    pub(crate) fn for_each_pulled_back_in(
        &self,
        src_from_dst: Pose2,
        window: &Window,
        mut visit: impl FnMut(usize, usize, Cell),
    ) {
        let geometry = self.geometry();
        let resolution = geometry.resolution;
        let radius = geometry.radius();
        let (sin, cos) = src_from_dst.theta.sin_cos();
        // Column step of the pulled-back point: R · (0, resolution).
        let step = [-sin * resolution, cos * resolution];
        let limit = geometry.size as f64;
        let (du, dv) = (step[0] / resolution, step[1] / resolution);
        // Continuous cell coordinates in the source grid of the pulled-back centre of the
        // window's first column of `row`.
        let start = |row: usize| {
            let first = src_from_dst.transform_point(geometry.centre_of(row, 0));
            let mut u = (first[0] + radius) / resolution;
            let mut v = (first[1] + radius) / resolution;
            for _ in 0..window.cols.start {
                u += du;
                v += dv;
            }
            (u, v)
        };
        let label = |u: f64, v: f64| {
            if u >= 0.0 && v >= 0.0 && u < limit && v < limit {
                self.get(u as usize, v as usize)
            } else {
                Cell::Unknown
            }
        };
        let mut rows = window.rows.clone();
        while let Some(row) = rows.next() {
            let (mut u, mut v) = start(row);
            match rows.next() {
                #[cfg(target_arch = "x86_64")]
                Some(next) => {
                    let mut pair = PulledBackPair::new([(u, v), start(next)], (du, dv), limit);
                    for col in window.cols.clone() {
                        let [here, there] = pair.cells(self);
                        visit(row, col, here);
                        visit(next, col, there);
                        pair.step();
                    }
                }
                #[cfg(not(target_arch = "x86_64"))]
                Some(next) => {
                    let (mut u_next, mut v_next) = start(next);
                    for col in window.cols.clone() {
                        visit(row, col, label(u, v));
                        visit(next, col, label(u_next, v_next));
                        (u, v) = (u + du, v + dv);
                        (u_next, v_next) = (u_next + du, v_next + dv);
                    }
                }
                None => {
                    for col in window.cols.clone() {
                        visit(row, col, label(u, v));
                        (u, v) = (u + du, v + dv);
                    }
                }
            }
        }
    }

    /// The destination cells (a grid of this geometry in frame `dst`) that can take a known
    /// label when this grid is warped by `dst_from_src`: the bounding box of the known
    /// window's rectangle turned into `dst`, grown by a cell against rounding. Every other
    /// destination centre pulls back outside that rectangle, hence onto an unknown cell.
    pub(crate) fn reachable_window(&self, dst_from_src: Pose2) -> Option<Window> {
        let known = self.known_window(0)?;
        let geometry = self.geometry();
        let (resolution, radius) = (geometry.resolution, geometry.radius());
        let metric = |cells: usize| cells as f64 * resolution - radius;
        let (x0, x1) = (metric(known.rows.start), metric(known.rows.end));
        let (y0, y1) = (metric(known.cols.start), metric(known.cols.end));
        let corners =
            [[x0, y0], [x0, y1], [x1, y0], [x1, y1]].map(|p| dst_from_src.transform_point(p));
        let span = |axis: usize| -> std::ops::Range<usize> {
            let low = corners
                .iter()
                .map(|p| p[axis])
                .fold(f64::INFINITY, f64::min);
            let high = corners
                .iter()
                .map(|p| p[axis])
                .fold(f64::NEG_INFINITY, f64::max);
            let first = ((low + radius) / resolution).floor() - 1.0;
            let last = ((high + radius) / resolution).ceil() + 1.0;
            let clamp = |cell: f64| cell.clamp(0.0, geometry.size as f64) as usize;
            clamp(first)..clamp(last)
        };
        let window = Window {
            rows: span(0),
            cols: span(1),
        };
        (!window.rows.is_empty() && !window.cols.is_empty()).then_some(window)
    }

    /// This grid (recorded in `src`) expressed in frame `dst`, given `dst_from_src`.
    pub fn warped(&self, dst_from_src: Pose2) -> LocalGrid {
        let mut out = LocalGrid::unknown(self.geometry());
        let Some(window) = self.reachable_window(dst_from_src) else {
            return out;
        };
        let (cells, size) = (&mut out.cells, self.size());
        self.for_each_pulled_back_in(dst_from_src.inverse(), &window, |row, col, cell| {
            cells[row * size + col] = cell
        });
        out.extent.forget();
        out
    }
}

/// Two rows' pulled-back points side by side in SSE2 registers (x86-64's baseline): the
/// continuous source coordinates `u` of both rows in one register and `v` in another, so that
/// one packed addition advances both rows and one packed comparison tests both points. Each
/// lane holds the same IEEE values as the scalar loop, and a truncating conversion of a
/// value in `[0, size)` is its floor, as `as usize` is: the labels are the scalar loop's.
#[cfg(target_arch = "x86_64")]
struct PulledBackPair {
    u: std::arch::x86_64::__m128d,
    v: std::arch::x86_64::__m128d,
    du: std::arch::x86_64::__m128d,
    dv: std::arch::x86_64::__m128d,
    limit: std::arch::x86_64::__m128d,
}

#[cfg(target_arch = "x86_64")]
impl PulledBackPair {
    /// Both rows' first points `(u, v)`, the column step `(du, dv)`, the grid's size.
    fn new(points: [(f64, f64); 2], (du, dv): (f64, f64), limit: f64) -> Self {
        use std::arch::x86_64::*;
        let [(u0, v0), (u1, v1)] = points;
        // SAFETY: SSE2 is part of x86-64's baseline, so every x86-64 CPU has it.
        unsafe {
            Self {
                u: _mm_setr_pd(u0, u1),
                v: _mm_setr_pd(v0, v1),
                du: _mm_set1_pd(du),
                dv: _mm_set1_pd(dv),
                limit: _mm_set1_pd(limit),
            }
        }
    }

    /// The labels of `grid` at both points (unknown outside it).
    #[inline(always)]
    fn cells(&self, grid: &LocalGrid) -> [Cell; 2] {
        use std::arch::x86_64::*;
        // SAFETY: SSE2 is part of x86-64's baseline, so every x86-64 CPU has it.
        let (inside, rows, cols) = unsafe {
            let zero = _mm_setzero_pd();
            let inside = _mm_and_pd(
                _mm_and_pd(_mm_cmpge_pd(self.u, zero), _mm_cmpge_pd(self.v, zero)),
                _mm_and_pd(
                    _mm_cmplt_pd(self.u, self.limit),
                    _mm_cmplt_pd(self.v, self.limit),
                ),
            );
            let lanes = |values: __m128i| {
                [
                    _mm_cvtsi128_si32(values),
                    _mm_cvtsi128_si32(_mm_shuffle_epi32::<0b01>(values)),
                ]
            };
            (
                _mm_movemask_pd(inside),
                lanes(_mm_cvttpd_epi32(self.u)),
                lanes(_mm_cvttpd_epi32(self.v)),
            )
        };
        std::array::from_fn(|k| match inside & (1 << k) != 0 {
            true => grid.get(rows[k] as usize, cols[k] as usize),
            false => Cell::Unknown,
        })
    }

    /// Both points one column on.
    #[inline(always)]
    fn step(&mut self) {
        use std::arch::x86_64::*;
        // SAFETY: SSE2 is part of x86-64's baseline, so every x86-64 CPU has it.
        unsafe {
            self.u = _mm_add_pd(self.u, self.du);
            self.v = _mm_add_pd(self.v, self.dv);
        }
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
        /// Two rows' points stepped side by side find the labels that the scalar test and
        /// cast find for each point, inside the grid, on its edges and outside it.
        #[cfg(target_arch = "x86_64")]
        #[test]
        fn paired_rows_find_the_scalar_labels(
            points in proptest::array::uniform2((-5.0..70.0f64, -5.0..70.0f64)),
            step in (-1.0..1.0f64, -1.0..1.0f64),
        ) {
            let grid = sample_grid();
            let limit = grid.size() as f64;
            let scalar = |u: f64, v: f64| {
                if u >= 0.0 && v >= 0.0 && u < limit && v < limit {
                    grid.get(u as usize, v as usize)
                } else {
                    Cell::Unknown
                }
            };
            let mut pair = PulledBackPair::new(points, step, limit);
            let mut scalar_points = points;
            for _ in 0..80 {
                let expected = scalar_points.map(|(u, v)| scalar(u, v));
                prop_assert_eq!(pair.cells(&grid), expected);
                pair.step();
                scalar_points = scalar_points.map(|(u, v)| (u + step.0, v + step.1));
            }
        }

        #[test]
        fn warping_the_reachable_window_is_warping_every_cell(x in -8.0..8.0f64, y in -8.0..8.0f64, theta in -3.2..3.2f64) {
            let grid = sample_grid();
            let dst_from_src = Pose2::new(x, y, theta);
            let mut every_cell = LocalGrid::unknown(grid.geometry());
            let size = grid.size();
            let all = Window { rows: 0..size, cols: 0..size };
            grid.for_each_pulled_back_in(dst_from_src.inverse(), &all, |row, col, cell| every_cell.cells[row * size + col] = cell);
            prop_assert_eq!(grid.warped(dst_from_src), every_cell);
        }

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
