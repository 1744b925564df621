//! Dense refinement of a feature-based alignment: point-to-line ICP of the reference grid's
//! wall cells onto the candidate grid's walls, with a shrinking correspondence gate.
//!
//! Features are detected on a 0.1 m raster, so Algorithm 1 alone is accurate to a few cells;
//! fitting every wall cell (hundreds to thousands of them) averages the raster error away.
//! Each iteration pairs every reference wall point `p`, mapped by the current estimate to
//! `q = R(θ)·p + t`, with the nearest candidate wall cell `c` within the gate. Where the walls
//! around `c` form a line with normal `n` (principal axes of the occupied cells nearby), the
//! residual is the point-to-line distance `nᵀ(q − c)`; elsewhere (corners, clutter) both
//! coordinates of `q − c` are residuals. One Gauss–Newton step on `(t_x, t_y, θ)` solves
//! `(JᵀJ) δ = −Jᵀr` with `∂q/∂θ = (−(q_y − t_y), q_x − t_x)`. The estimate stays
//! `candidate_from_reference`.
//!
//! The result's covariance is the Gauss–Newton one, `Σ = κ · s² · (JᵀJ)⁻¹`, with `s²` the
//! residual variance of the last iteration (`rᵀr / (n − 3)`) and `κ` =
//! [`WALL_CORRELATION_CELLS`]: the residuals of neighbouring cells of one wall are not
//! independent (they share the raster and the scan's error), so `n` residuals carry about
//! `n / κ` independent ones. Along a corridor `JᵀJ` is nearly singular in the direction of
//! the walls, and `Σ` is long in that direction: the match says little about it.

use super::nearest_wall::WallCells;
use crate::grid::{Cell, LocalGrid};
use crate::pose::Pose2;
use crate::uncertainty::{Covariance, invert};
use std::sync::atomic::{AtomicU8, AtomicU64, Ordering};

/// Correspondence gates of the ICP iterations, metres.
const GATES: [f64; 12] = [
    0.5, 0.5, 0.4, 0.3, 0.3, 0.25, 0.2, 0.2, 0.2, 0.15, 0.15, 0.15,
];
/// Fewer wall pairs than this leave the estimate unchanged.
const MIN_PAIRS: usize = 20;
/// A refinement that moves the estimate farther than this is distrusted, metres.
const MAX_SHIFT: f64 = 0.6;
/// How far in front of a wall (towards the candidate's origin) its visibility is checked, m.
const SEEN_STEP: f64 = 0.25;
/// Half-size of the window whose occupied cells give a wall's direction, cells.
const NORMAL_WINDOW: usize = 2;
/// The smaller principal variance must be below this share of the larger one for a line.
const LINE_ANISOTROPY: f64 = 0.2;
/// Wall cells whose residuals count as one independent measurement (the `κ` of the module
/// doc): the cells of about a metre of wall at 0.1 m resolution.
pub const WALL_CORRELATION_CELLS: f64 = 10.0;

/// The outcome of a refinement.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Refinement {
    /// The refined `candidate_from_reference`, or the guess when refinement is not possible.
    pub candidate_from_reference: Pose2,
    /// How evenly the walls constrain the translation: the smaller eigenvalue of the
    /// translation information over the larger ([`TranslationInformation`]), at the last
    /// iteration, in `[0, 1]`. Near 0 the walls leave one direction free (a corridor, a
    /// straight facade): a pose along it rests on a few corners or clutter. 0 when there
    /// were too few wall pairs to tell.
    pub constraint: f64,
    /// Covariance of the refined pose (the module doc's `Σ`) at the last iteration; `None`
    /// when there were too few wall pairs or the refinement moved too far. When the normal
    /// equations could not be solved (a degenerate corridor) the estimate is the guess but the
    /// covariance is still the walls' fit around it, long along the free direction.
    pub covariance: Option<Covariance>,
}

/// The refined `candidate_from_reference`, or the guess when refinement is not possible.
pub fn refine(reference: &LocalGrid, candidate: &LocalGrid, guess: Pose2) -> Pose2 {
    refine_with_constraint(reference, candidate, guess).candidate_from_reference
}

/// [`refine`], with how well the walls constrain the result ([`Refinement::constraint`]).
pub fn refine_with_constraint(
    reference: &LocalGrid,
    candidate: &LocalGrid,
    guess: Pose2,
) -> Refinement {
    let unrefined = Refinement {
        candidate_from_reference: guess,
        constraint: 0.0,
        covariance: None,
    };
    let walls = reference.wall_points();
    if walls.len() < MIN_PAIRS {
        return unrefined;
    }
    let wall_cells = candidate.derived(WallCells::of);
    let normals = candidate.derived(WallNormals::of);
    let mut estimate = guess;
    let mut constraint = 0.0;
    let mut covariance = None;
    for gate in GATES {
        let mut normal_equations = NormalEquations::default();
        let (sin, cos) = estimate.theta.sin_cos();
        for point in &walls {
            let q = estimate.transform_point(*point);
            if !seen_from_origin(candidate, q) {
                continue;
            }
            let Some((row, col)) = wall_cells.nearest(q, gate) else {
                continue;
            };
            let c = candidate.geometry().centre_of(row, col);
            let d_theta = [
                -sin * point[0] - cos * point[1],
                cos * point[0] - sin * point[1],
            ];
            let residual = [q[0] - c[0], q[1] - c[1]];
            match normals.normal(candidate, &wall_cells, row, col) {
                Some(n) => normal_equations.add(
                    [n[0], n[1], n[0] * d_theta[0] + n[1] * d_theta[1]],
                    n[0] * residual[0] + n[1] * residual[1],
                ),
                None => {
                    normal_equations.add([1.0, 0.0, d_theta[0]], residual[0]);
                    normal_equations.add([0.0, 1.0, d_theta[1]], residual[1]);
                }
            }
        }
        if normal_equations.count < MIN_PAIRS {
            return unrefined;
        }
        constraint = normal_equations
            .translation_information()
            .map_or(0.0, |info| info.weak / info.strong);
        covariance = normal_equations.covariance();
        let Some(step) = normal_equations.solve() else {
            return Refinement {
                constraint,
                covariance,
                ..unrefined
            };
        };
        estimate = Pose2::new(
            estimate.x + step[0],
            estimate.y + step[1],
            estimate.theta + step[2],
        );
    }
    if !estimate.is_finite() || estimate.distance_to(&guess) > MAX_SHIFT {
        return Refinement {
            constraint,
            ..unrefined
        };
    }
    Refinement {
        candidate_from_reference: estimate,
        constraint,
        covariance,
    }
}

/// Accumulated `JᵀJ` and `Jᵀr` of a linear least-squares problem in `(t_x, t_y, θ)`.
#[derive(Default)]
struct NormalEquations {
    jtj: [[f64; 3]; 3],
    jtr: [f64; 3],
    rtr: f64,
    count: usize,
}

/// The translation information left once the heading is solved for: the eigenvalues of the
/// Schur complement `S = A − b bᵀ / c` of `JᵀJ = [[A, b], [bᵀ, c]]` (`A` the 2×2 translation
/// block, `c` the heading entry). `S⁻¹` is the translation covariance up to the residual
/// variance; its smaller eigenvalue belongs to the direction the walls constrain least.
#[derive(Clone, Copy, Debug)]
struct TranslationInformation {
    strong: f64,
    weak: f64,
}

impl NormalEquations {
    fn translation_information(&self) -> Option<TranslationInformation> {
        let m = &self.jtj;
        if m[2][2] <= 0.0 {
            return None;
        }
        let s = |a: usize, b: usize| m[a][b] - m[a][2] * m[b][2] / m[2][2];
        let (sxx, syy, sxy) = (s(0, 0), s(1, 1), s(0, 1));
        let half_trace = (sxx + syy) / 2.0;
        let spread = ((sxx - syy).powi(2) / 4.0 + sxy * sxy).sqrt();
        let strong = half_trace + spread;
        (strong.is_finite() && strong > 0.0).then_some(TranslationInformation {
            strong,
            weak: (half_trace - spread).max(0.0),
        })
    }

    fn add(&mut self, jacobian: [f64; 3], residual: f64) {
        for a in 0..3 {
            for b in 0..3 {
                self.jtj[a][b] += jacobian[a] * jacobian[b];
            }
            self.jtr[a] += jacobian[a] * residual;
        }
        self.rtr += residual * residual;
        self.count += 1;
    }

    /// `κ · s² · (JᵀJ)⁻¹` (the module doc). A direction that the walls leave free (a
    /// straight corridor makes `JᵀJ` singular) gets a large variance rather than a failure
    /// (`JᵀJ` is regularised by a millionth of its trace, which the heading entry's lever
    /// arms dominate), so the match still fixes the other directions. `None` when there is no
    /// information at all.
    fn covariance(&self) -> Option<Covariance> {
        let dof = self.count.saturating_sub(3).max(1) as f64;
        let trace: f64 = (0..3).map(|k| self.jtj[k][k]).sum();
        if trace.is_nan() || trace <= 0.0 {
            return None;
        }
        let mut regularised = self.jtj;
        for (k, row) in regularised.iter_mut().enumerate() {
            row[k] += 1e-6 * trace;
        }
        let information = invert(&regularised)?;
        let covariance = Covariance(information).scaled(WALL_CORRELATION_CELLS * self.rtr / dof);
        covariance.is_finite().then_some(covariance)
    }

    /// `δ = −(JᵀJ)⁻¹ Jᵀr` by Cramer's rule; `None` when the problem is degenerate (a single
    /// straight corridor leaves the motion along it unconstrained).
    fn solve(&self) -> Option<[f64; 3]> {
        let m = &self.jtj;
        let det = |m: &[[f64; 3]; 3]| {
            m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
                - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
                + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
        };
        let full = det(m);
        let scale = m[0][0] * m[1][1] * m[2][2];
        if !full.is_finite() || full.abs() <= 1e-9 * scale.abs().max(1e-12) {
            return None;
        }
        let mut step = [0.0; 3];
        for (k, value) in step.iter_mut().enumerate() {
            let mut replaced = *m;
            for (row, value) in replaced.iter_mut().zip(&self.jtr) {
                row[k] = -value;
            }
            *value = det(&replaced) / full;
        }
        step.iter().all(|v| v.is_finite()).then_some(step)
    }
}

/// Wall directions of a grid, computed on demand and kept with the grid
/// ([`LocalGrid::derived`]), one slot per wall cell in [`WallCells`] order: a location's grid
/// is refined against by every frame that tracks in it.
struct WallNormals {
    slots: Vec<NormalSlot>,
}

/// One wall cell's normal once computed: its state (not yet computed, no line, a normal)
/// and the normal's two coordinates as bits. A normal is a function of the grid alone, so
/// two threads that compute one at once store the same bits; the state is published after
/// them (release) and read before them (acquire), so a reader that sees a normal's state
/// sees its bits. Plain atomics rather than a `OnceLock`, whose first call per slot costs
/// more than the normal's own arithmetic.
#[derive(Default)]
struct NormalSlot {
    state: AtomicU8,
    normal: [AtomicU64; 2],
}

/// [`NormalSlot::state`]s.
const NOT_COMPUTED: u8 = 0;
const NO_LINE: u8 = 1;
const LINE: u8 = 2;

impl NormalSlot {
    fn get_or_compute(&self, compute: impl FnOnce() -> Option<[f64; 2]>) -> Option<[f64; 2]> {
        let read = |k: usize| f64::from_bits(self.normal[k].load(Ordering::Relaxed));
        match self.state.load(Ordering::Acquire) {
            LINE => return Some([read(0), read(1)]),
            NO_LINE => return None,
            state => debug_assert_eq!(state, NOT_COMPUTED),
        }
        let normal = compute();
        let state = match normal {
            Some(n) => {
                for (slot, value) in self.normal.iter().zip(n) {
                    slot.store(value.to_bits(), Ordering::Relaxed);
                }
                LINE
            }
            None => NO_LINE,
        };
        self.state.store(state, Ordering::Release);
        normal
    }
}

impl WallNormals {
    fn of(grid: &LocalGrid) -> Self {
        let walls = grid.derived(WallCells::of).len();
        Self {
            slots: (0..walls).map(|_| NormalSlot::default()).collect(),
        }
    }

    /// Unit normal of the wall through wall cell `(row, col)` of `grid` (whose wall cells
    /// are `walls`), if the occupied cells around it are line-like.
    fn normal(
        &self,
        grid: &LocalGrid,
        walls: &WallCells,
        row: usize,
        col: usize,
    ) -> Option<[f64; 2]> {
        match walls.index(row, col).and_then(|i| self.slots.get(i)) {
            Some(slot) => slot.get_or_compute(|| wall_normal(grid, row, col)),
            None => wall_normal(grid, row, col),
        }
    }
}

/// Cells of the window whose occupied cells give a wall's direction.
const NORMAL_WINDOW_CELLS: usize = (2 * NORMAL_WINDOW + 1) * (2 * NORMAL_WINDOW + 1);

fn wall_normal(grid: &LocalGrid, row: usize, col: usize) -> Option<[f64; 2]> {
    let size = grid.size();
    let mut cells = [[0.0f64; 2]; NORMAL_WINDOW_CELLS];
    let mut count = 0;
    for r in row.saturating_sub(NORMAL_WINDOW)..=(row + NORMAL_WINDOW).min(size - 1) {
        for c in col.saturating_sub(NORMAL_WINDOW)..=(col + NORMAL_WINDOW).min(size - 1) {
            if grid.get(r, c) == Cell::Occupied {
                cells[count] = [r as f64, c as f64];
                count += 1;
            }
        }
    }
    let cells = &cells[..count];
    if cells.len() < 3 {
        return None;
    }
    let n = cells.len() as f64;
    let mean = [
        cells.iter().map(|p| p[0]).sum::<f64>() / n,
        cells.iter().map(|p| p[1]).sum::<f64>() / n,
    ];
    let (mut sxx, mut syy, mut sxy) = (0.0, 0.0, 0.0);
    for p in cells {
        let (dx, dy) = (p[0] - mean[0], p[1] - mean[1]);
        sxx += dx * dx;
        syy += dy * dy;
        sxy += dx * dy;
    }
    // Eigen-decomposition of the 2×2 covariance [[sxx, sxy], [sxy, syy]].
    let half_trace = (sxx + syy) / 2.0;
    let spread = ((sxx - syy).powi(2) / 4.0 + sxy * sxy).sqrt();
    let (large, small) = (half_trace + spread, half_trace - spread);
    if large <= 0.0 || small > LINE_ANISOTROPY * large {
        return None;
    }
    // The normal is the eigenvector of the small eigenvalue.
    let normal = if sxy.abs() > 1e-12 {
        [sxy, small - sxx]
    } else if sxx < syy {
        [1.0, 0.0]
    } else {
        [0.0, 1.0]
    };
    let length = normal[0].hypot(normal[1]);
    Some([normal[0] / length, normal[1] / length])
}

/// True when the candidate grid observed the space just in front of `point`, seen from its
/// origin: otherwise a wall there lies outside the candidate's field of view and has no
/// counterpart. Pairing such walls (those that enter a 180° scan as the robot turns) with
/// other walls nearby biases the heading, every frame the same way.
fn seen_from_origin(grid: &LocalGrid, point: [f64; 2]) -> bool {
    if grid.at_point(point).is_known() {
        return true;
    }
    let range = (point[0] * point[0] + point[1] * point[1]).sqrt();
    if range <= SEEN_STEP {
        return false;
    }
    let shrink = (range - SEEN_STEP) / range;
    grid.at_point([point[0] * shrink, point[1] * shrink])
        .is_known()
}
