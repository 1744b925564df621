//! How well a fit's basin is known: the match likelihood over a window of poses around the
//! fit, after correlative scan matching (Olson, "Real-time correlative scan matching", ICRA
//! 2009, Sec. III-C). A dense fit is a local optimizer and its Gauss–Newton covariance
//! ([`super::refine`]) describes the curvature of the one basin it settled in; where a
//! distinctly different pose (another heading after a turn in place, the next door frame along
//! a corridor) explains the walls about as well, that covariance is overconfident. The profile
//! sees the other basins.
//!
//! Each reference wall point `p` is scored at the pose `T = (x, y, θ)` by its distance `d(q)`,
//! in cells, from `q = R(θ) p + t` to the nearest candidate wall, capped at [`MAX_DISTANCE`]:
//! `c(q) = min(d, D)² / 2` (a Gaussian of one cell's standard deviation with a floor for
//! points that fall on no wall). The log-likelihood of the pose is
//! `ℓ(T) = −(s / κ) Σ c(q)`, over every `s`-th wall point, with `κ` =
//! [`WALL_CORRELATION_CELLS`]: the cells of about a metre of wall share their error, as the
//! Gauss–Newton covariance has it. Over the window `W` of poses `T_i = T* + δ_i` around the fit
//! `T*`, `w_i ∝ exp(ℓ(T_i))`, and the fit's covariance is the second moment about the fit,
//! `Σ = Σ_i w_i δ_i δ_iᵀ / Σ_i w_i` (about the fit rather than about the mean, so that a better
//! basin elsewhere in the window widens it). In one clear basin `Σ` is about the window's own
//! discretisation; with a rival basin of weight `w` at `δ`, it holds `w δ δᵀ`.

use super::refine::WALL_CORRELATION_CELLS;
use crate::grid::{Cell, LocalGrid};
use crate::pose::Pose2;
use crate::uncertainty::Covariance;

/// Distances beyond this many cells cost as much as this one.
const MAX_DISTANCE: usize = 4;
/// Translation offsets of the window: `±TRANSLATION_STEPS` cells along each axis.
const TRANSLATION_STEPS: i64 = 6;
/// Heading offsets of the window: `±HEADING_STEPS` steps of [`HEADING_STEP`].
const HEADING_STEPS: i64 = 14;
/// Radians between two headings of the window.
const HEADING_STEP: f64 = 0.025;
/// At most this many wall points are scored (every `s`-th, `s` the smallest that keeps to it).
const MAX_POINTS: usize = 256;

/// `min(d, D)²` of a point in each cell (twice the cost `c`), `d` the distance in cells from
/// the cell's centre to the nearest wall cell's centre, over the walls' bounding window grown
/// by `D` and twice the window's translation reach `S`: a point's block of translation offsets
/// (`±S` cells) is read whole from the field without a test per cell, and a block that reaches
/// past the field's edge has its centre within `S` of it, so every cell of the block lies at
/// least `D` from every wall.
pub struct WallCost {
    /// Grid row and column of the field's first cell.
    origin: (i64, i64),
    /// Cells per row of the field.
    width: usize,
    height: usize,
    squared: Vec<u8>,
}

/// `min(d, D)²` beyond reach of every wall.
const FAR: u8 = (MAX_DISTANCE * MAX_DISTANCE) as u8;

impl WallCost {
    /// The field of `grid`: every wall cell stamps a disc of radius [`MAX_DISTANCE`].
    pub fn of(grid: &LocalGrid) -> Self {
        let margin = MAX_DISTANCE as i64 + 2 * TRANSLATION_STEPS;
        let Some(window) = grid.wall_window(0) else {
            return Self {
                origin: (0, 0),
                width: 0,
                height: 0,
                squared: Vec::new(),
            };
        };
        let origin = (
            window.rows.start as i64 - margin,
            window.cols.start as i64 - margin,
        );
        let width = window.cols.len() + 2 * margin as usize;
        let height = window.rows.len() + 2 * margin as usize;
        let mut squared = vec![FAR; width * height];
        let reach = MAX_DISTANCE as i64;
        let size = grid.size();
        for row in window.rows.clone() {
            for col in window.cols.clone() {
                if grid.cells()[row * size + col] != Cell::Occupied {
                    continue;
                }
                let (r0, c0) = (row as i64 - origin.0, col as i64 - origin.1);
                for dr in -reach..=reach {
                    let line = &mut squared[(r0 + dr) as usize * width..][..width];
                    for dc in -reach..=reach {
                        let here = (dr * dr + dc * dc).min(i64::from(FAR)) as u8;
                        let slot = &mut line[(c0 + dc) as usize];
                        *slot = (*slot).min(here);
                    }
                }
            }
        }
        Self {
            origin,
            width,
            height,
            squared,
        }
    }

    /// Adds `min(d, D)²` of the block of translation offsets around grid cell `(row, col)` to
    /// `sums` (row-major, `±TRANSLATION_STEPS` along rows and columns).
    fn add_block(&self, row: i64, col: i64, sums: &mut [u16]) {
        let steps = TRANSLATION_STEPS;
        let side = (2 * steps + 1) as usize;
        // Saturating: a pose far outside the grid (or not finite, whose cells saturate) is far.
        let r = row.saturating_sub(self.origin.0 + steps);
        let c = col.saturating_sub(self.origin.1 + steps);
        let inside = r >= 0
            && c >= 0
            && (r as usize + side) <= self.height
            && (c as usize + side) <= self.width;
        if !inside {
            // Every offset is at least `D` from every wall (the field's doc).
            sums.iter_mut().for_each(|sum| *sum += u16::from(FAR));
            return;
        }
        for (i, line) in sums.chunks_exact_mut(side).enumerate() {
            let start = (r as usize + i) * self.width + c as usize;
            for (sum, value) in line.iter_mut().zip(&self.squared[start..start + side]) {
                *sum += u16::from(*value);
            }
        }
    }
}

/// The likelihood profile of a fit over the window (module doc).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BasinProfile {
    /// The second moment of the window's poses about the fit (module doc's `Σ`).
    pub covariance: Covariance,
    /// The window's most likely offset from the fit, `(δx, δy, δθ)`.
    pub best_offset: [f64; 3],
    /// `ℓ` of that offset minus `ℓ` of the fit (≥ 0).
    pub best_gain: f64,
    /// The most likely offset lies on the window's edge: the likelihood may still rise
    /// beyond it, so it is no basin of its own (a corridor's length, a turn beyond reach).
    pub best_on_edge: bool,
}

/// The profile of `candidate_from_reference` (module doc); `None` when the reference has no
/// wall.
pub fn basin_profile(
    reference: &LocalGrid,
    candidate: &LocalGrid,
    candidate_from_reference: Pose2,
) -> Option<BasinProfile> {
    let walls = reference.wall_points();
    if walls.is_empty() {
        return None;
    }
    let stride = walls.len().div_ceil(MAX_POINTS);
    let points: Vec<[f64; 2]> = walls.into_iter().step_by(stride).collect();
    let field = candidate.derived(WallCost::of);
    let geometry = candidate.geometry();
    let weight = stride as f64 / WALL_CORRELATION_CELLS;
    let side = (2 * TRANSLATION_STEPS + 1) as usize;
    let mut log_likelihood = Vec::with_capacity((2 * HEADING_STEPS + 1) as usize * side * side);
    let mut sums = vec![0u16; side * side];
    for k in -HEADING_STEPS..=HEADING_STEPS {
        let turned = Pose2 {
            theta: candidate_from_reference.theta + k as f64 * HEADING_STEP,
            ..candidate_from_reference
        };
        sums.fill(0);
        for point in &points {
            let [row, col] = geometry.cell_coordinates(turned.transform_point(*point));
            field.add_block(row.floor() as i64, col.floor() as i64, &mut sums);
        }
        log_likelihood.extend(sums.iter().map(|sum| -weight * 0.5 * f64::from(*sum)));
    }
    Some(moments(&log_likelihood, side, geometry.resolution))
}

/// The heading, x and y steps `(k, i, j)` of window entry `index` (heading-major, then x,
/// then y), each counted from the window's first.
fn steps(index: usize, side: usize) -> [usize; 3] {
    let (k, rest) = (index / (side * side), index % (side * side));
    [k, rest / side, rest % side]
}

/// The offset `(δx, δy, δθ)` of window entry `index`.
fn offset(index: usize, side: usize, resolution: f64) -> [f64; 3] {
    let [k, i, j] = steps(index, side);
    let centre = TRANSLATION_STEPS as f64;
    [
        (i as f64 - centre) * resolution,
        (j as f64 - centre) * resolution,
        (k as f64 - HEADING_STEPS as f64) * HEADING_STEP,
    ]
}

/// The second moment about the centre of the window under `w_i ∝ exp(ℓ_i)`.
fn moments(log_likelihood: &[f64], side: usize, resolution: f64) -> BasinProfile {
    let centre_index = log_likelihood.len() / 2;
    let (best_index, best) = log_likelihood.iter().copied().enumerate().fold(
        // Ties keep the fit itself.
        (centre_index, log_likelihood[centre_index]),
        |(bi, b), (i, l)| {
            if l > b { (i, l) } else { (bi, b) }
        },
    );
    let mut second = [[0.0; 3]; 3];
    let mut total = 0.0;
    for (index, l) in log_likelihood.iter().enumerate() {
        let w = (l - best).exp();
        let d = offset(index, side, resolution);
        for r in 0..3 {
            for c in 0..3 {
                second[r][c] += w * d[r] * d[c];
            }
        }
        total += w;
    }
    for row in &mut second {
        for value in row.iter_mut() {
            *value /= total;
        }
    }
    let [k, i, j] = steps(best_index, side);
    let headings = (2 * HEADING_STEPS) as usize;
    BasinProfile {
        covariance: Covariance(second),
        best_offset: offset(best_index, side, resolution),
        best_gain: best - log_likelihood[centre_index],
        best_on_edge: k == 0 || k == headings || [i, j].iter().any(|&s| s == 0 || s == side - 1),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grid::GridGeometry;

    /// A room of `walls` (segments, metres) in a 0.1 m grid of 6 m half-size.
    fn room(walls: &[([f64; 2], [f64; 2])]) -> LocalGrid {
        let mut grid = LocalGrid::unknown(GridGeometry::new(0.1, 6.0));
        for (a, b) in walls {
            let steps = 200;
            for s in 0..=steps {
                let t = s as f64 / steps as f64;
                let p = [a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])];
                if let Some((row, col)) = grid.geometry().cell_of(p) {
                    grid.set(row, col, Cell::Occupied);
                }
            }
        }
        grid
    }

    /// A 6 m × 4 m room with a wall stub that breaks its symmetry.
    fn box_room() -> LocalGrid {
        room(&[
            ([-3.0, -2.0], [3.0, -2.0]),
            ([3.0, -2.0], [3.0, 2.0]),
            ([3.0, 2.0], [-3.0, 2.0]),
            ([-3.0, 2.0], [-3.0, -2.0]),
            ([1.0, -2.0], [1.0, -1.0]),
        ])
    }

    #[test]
    fn a_closed_room_has_one_narrow_basin() {
        let box_room = box_room();
        let profile = basin_profile(&box_room, &box_room, Pose2::IDENTITY).unwrap();
        assert!(profile.best_gain.abs() < 1e-9, "{profile:?}");
        assert!(profile.covariance.position_std_max() < 0.05, "{profile:?}");
        assert!(profile.covariance.heading_std() < 0.02, "{profile:?}");
    }

    #[test]
    fn a_corridor_leaves_its_length_free() {
        let corridor = room(&[([-5.0, -1.0], [5.0, -1.0]), ([-5.0, 1.0], [5.0, 1.0])]);
        let profile = basin_profile(&corridor, &corridor, Pose2::IDENTITY).unwrap();
        let c = profile.covariance.0;
        // Along the corridor (x) only the walls' ends tell the poses of the window apart;
        // across it (y) and in heading the fit is tight.
        assert!(c[0][0].sqrt() > 0.1, "{profile:?}");
        assert!(c[1][1].sqrt() < 0.05, "{profile:?}");
        assert!(c[2][2].sqrt() < 0.02, "{profile:?}");
    }

    #[test]
    fn a_fit_in_the_wrong_basin_is_widened_towards_the_right_one() {
        let box_room = box_room();
        // The fit is turned 0.2 rad from the truth.
        let fit = Pose2::new(0.0, 0.0, 0.2);
        let profile = basin_profile(&box_room, &box_room, fit).unwrap();
        assert!(profile.best_gain > 10.0, "{profile:?}");
        assert!((profile.best_offset[2] + 0.2).abs() < 0.03, "{profile:?}");
        assert!(profile.covariance.heading_std() > 0.15, "{profile:?}");
        assert!(!profile.best_on_edge, "{profile:?}");
        // Turned beyond the window, the likelihood still rises at its edge.
        let beyond = basin_profile(&box_room, &box_room, Pose2::new(0.0, 0.0, 0.5)).unwrap();
        assert!(beyond.best_on_edge, "{beyond:?}");
        assert!(beyond.best_offset[2] < 0.0, "{beyond:?}");
    }

    #[test]
    fn a_grid_without_walls_has_no_profile_and_a_far_field() {
        let empty = LocalGrid::unknown(GridGeometry::new(0.1, 2.0));
        assert!(basin_profile(&empty, &empty, Pose2::IDENTITY).is_none());
        let walls = room(&[([-1.0, 0.0], [1.0, 0.0])]);
        // Points of a walled reference scored against an empty grid: every offset far.
        let profile = basin_profile(&walls, &empty, Pose2::IDENTITY).unwrap();
        assert_eq!(profile.best_gain, 0.0);
        // A pose that is not finite, or far outside the grid, scores far: no panic.
        for pose in [
            Pose2::new(f64::NAN, 0.0, 0.0),
            Pose2::new(1e300, -1e300, 0.0),
        ] {
            let profile = basin_profile(&walls, &walls, pose).unwrap();
            assert_eq!(profile.best_gain, 0.0, "{profile:?}");
            assert_eq!(profile.best_offset, [0.0; 3], "{profile:?}");
        }
    }
}
