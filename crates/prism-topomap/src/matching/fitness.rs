//! Fitness of an alignment, computed by inverse mapping (no holes) and never NaN (the authors'
//! code forward-maps and can score NaN, `docs/reference-differences.md#fitness-score`):
//!
//! `score = good / (good + bad) · IoU^0.25`, where, with the reference grid expressed in the
//! candidate frame, `good` counts reference wall cells within ±3 cells of a candidate wall and
//! `bad` counts wall cells of either grid that fall on clearly free space of the other (free
//! and farther than 3 cells from any of its walls). IoU is over known cells. A pair with no
//! wall evidence at all scores 0.

use super::bit_rows::{BitRows, LabelMasks};
use crate::grid::{LocalGrid, Window};
use crate::pose::Pose2;

/// Half-size of the wall dilation window, cells (a 7×7 window).
const WALL_TOLERANCE_CELLS: usize = 3;
/// Half-size of the strict wall window, cells (a 3×3 window).
const STRICT_TOLERANCE_CELLS: usize = 1;
/// Exponent of the IoU term.
const IOU_EXPONENT: f64 = 0.25;
/// Margin of the counted window around the candidate's known cells: the wall tolerance and
/// one cell, so that every dilation that reaches a candidate cell is whole (below).
const WINDOW_MARGIN: usize = WALL_TOLERANCE_CELLS + 1;

/// The fitness of `candidate_from_reference` and the IoU it gives, in `[0, 1]`. The
/// reference is pulled into the candidate frame ([`LocalGrid::warped`]) straight into the
/// masks of the counted window, without a warped grid.
pub fn fitness(
    reference: &LocalGrid,
    candidate: &LocalGrid,
    candidate_from_reference: Pose2,
) -> Fitness {
    let target = candidate.derived(FitnessTarget::of);
    let Some(target) = target.as_ref() else {
        return Fitness::NONE;
    };
    let (masks, known) = warped_masks(reference, candidate_from_reference, &target.window);
    target.fitness(&masks, known)
}

/// [`fitness`] of a reference already expressed in the candidate frame (`warped`).
pub fn fitness_in_candidate_frame(warped: &LocalGrid, candidate: &LocalGrid) -> Fitness {
    let target = candidate.derived(FitnessTarget::of);
    let Some(target) = target.as_ref() else {
        return Fitness::NONE;
    };
    let masks = LabelMasks::of(warped, &target.window);
    target.fitness(&masks, warped.known_cells())
}

/// The candidate's side of the fitness, shared by every alignment scored against it (a
/// location's grid is scored against every frame that tracks in it): its masks over its
/// known window grown by [`WINDOW_MARGIN`], and its walls dilated.
///
/// Every count but the union needs a candidate cell that is known, a candidate wall, or a
/// cell within the wall tolerance of one, so it lies in that window, and a reference wall
/// within the tolerance of such a cell lies inside the margin: counted over the window, each
/// is the count over the whole grid. The union is `|known_ref| + |known_cand| −
/// intersection`, with `|known_ref|` counted over the whole warped reference.
struct FitnessTarget {
    window: Window,
    masks: LabelMasks,
    /// Walls dilated by the wall tolerance.
    near: BitRows,
    /// Walls dilated by the strict tolerance.
    adjacent: BitRows,
    /// Known cells, all of them inside `window`.
    known: usize,
}

impl FitnessTarget {
    /// `None` for a grid without a known cell, against which every fitness is 0.
    fn of(candidate: &LocalGrid) -> Option<Self> {
        let window = candidate.known_window(WINDOW_MARGIN)?;
        let masks = LabelMasks::of(candidate, &window);
        Some(Self {
            near: masks.walls.dilated(WALL_TOLERANCE_CELLS),
            adjacent: masks.walls.dilated(STRICT_TOLERANCE_CELLS),
            known: candidate.known_cells(),
            window,
            masks,
        })
    }

    /// The fitness of a reference with these masks over `window` and `known` known cells in
    /// all.
    fn fitness(&self, reference: &LabelMasks, known: usize) -> Fitness {
        let candidate = &self.masks;
        let near_reference = reference.walls.dilated(WALL_TOLERANCE_CELLS);
        let overlapping_walls = BitRows::count(&[&reference.walls, &candidate.known], &[]);
        let adjacent_walls =
            BitRows::count(&[&reference.walls, &candidate.known, &self.adjacent], &[]);
        // A reference wall is good near a candidate wall, bad on clearly free candidate space;
        // and a candidate wall on clearly free reference space is bad.
        let good = BitRows::count(&[&reference.walls, &self.near], &[]);
        let bad = BitRows::count(&[&reference.walls, &candidate.free], &[&self.near])
            + BitRows::count(&[&candidate.walls, &reference.free], &[&near_reference]);
        let intersection = BitRows::count(&[&reference.known, &candidate.known], &[]);
        Counts {
            good,
            bad,
            intersection,
            union: known + self.known - intersection,
            overlapping_walls,
            adjacent_walls,
        }
        .fitness()
    }
}

/// The masks over `window` of `reference` warped by `candidate_from_reference`, and the
/// warped grid's known cells in all, from one pass over the cells the warp can reach.
fn warped_masks(
    reference: &LocalGrid,
    candidate_from_reference: Pose2,
    window: &Window,
) -> (LabelMasks, usize) {
    let (width, height) = (window.cols.len(), window.rows.len());
    let (mut walls, mut free) = (BitRows::zeros(width, height), BitRows::zeros(width, height));
    let mut known = 0;
    if let Some(reach) = reference.reachable_window(candidate_from_reference) {
        let words = walls.words_per_row();
        let (walls_bits, free_bits) = (walls.words_mut(), free.words_mut());
        let inverse = candidate_from_reference.inverse();
        reference.for_each_pulled_back_in(inverse, &reach, |row, col, cell| {
            let code = cell as u64;
            known += usize::from(code != 0);
            if code != 0 && window.rows.contains(&row) && window.cols.contains(&col) {
                let c = col - window.cols.start;
                let word = (row - window.rows.start) * words + c / 64;
                walls_bits[word] |= (code >> 1) << (c % 64);
                free_bits[word] |= (code & 1) << (c % 64);
            }
        });
    }
    (LabelMasks::of_walls_and_free(walls, free), known)
}

/// The cell counts a fitness is made of (module doc).
struct Counts {
    good: usize,
    bad: usize,
    /// Known in both grids.
    intersection: usize,
    /// Known in either grid.
    union: usize,
    /// Reference walls where the candidate is known.
    overlapping_walls: usize,
    /// Those within one cell of a candidate wall.
    adjacent_walls: usize,
}

impl Counts {
    fn fitness(&self) -> Fitness {
        let ratio = |part: usize, whole: usize| {
            if whole == 0 {
                0.0
            } else {
                part as f64 / whole as f64
            }
        };
        let iou = ratio(self.intersection, self.union);
        let agreement = ratio(self.good, self.good + self.bad);
        Fitness {
            score: agreement * iou.powf(IOU_EXPONENT),
            wall_agreement: agreement,
            iou,
            strict_agreement: ratio(self.adjacent_walls, self.overlapping_walls),
        }
    }
}

/// The parts of the fitness.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Fitness {
    /// `wall_agreement · iou^0.25`.
    pub score: f64,
    /// `good / (good + bad)`.
    pub wall_agreement: f64,
    /// Intersection over union of known cells.
    pub iou: f64,
    /// Share of the reference walls over the candidate's observed area that lie within one
    /// cell of a candidate wall: a sharper test than `wall_agreement`, for loop closures.
    pub strict_agreement: f64,
}

impl Fitness {
    /// The fitness of a pair without wall evidence.
    const NONE: Fitness = Fitness {
        score: 0.0,
        wall_agreement: 0.0,
        iou: 0.0,
        strict_agreement: 0.0,
    };
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grid::{Cell, GridGeometry};
    use proptest::prelude::*;

    /// The plain computation: the cell-by-cell loop over the window.
    fn fitness_plain(
        reference: &LocalGrid,
        candidate: &LocalGrid,
        candidate_from_reference: Pose2,
    ) -> Fitness {
        let warped = reference.warped(candidate_from_reference);
        let margin = WALL_TOLERANCE_CELLS + 1;
        let known = |grid: &LocalGrid| grid.bounding_window(margin, Cell::is_known);
        let window = match (known(&warped), known(candidate)) {
            (Some(a), Some(b)) => a.union(&b),
            (Some(a), None) | (None, Some(a)) => a,
            (None, None) => return Fitness::NONE,
        };
        let (height, width) = (window.rows.len(), window.cols.len());
        let cut = |grid: &LocalGrid| -> Vec<Cell> {
            window
                .rows
                .clone()
                .flat_map(|row| window.cols.clone().map(move |col| grid.get(row, col)))
                .collect()
        };
        let (cells_reference, cells_candidate) = (cut(&warped), cut(candidate));
        let walls =
            |cells: &[Cell]| -> Vec<bool> { cells.iter().map(|c| *c == Cell::Occupied).collect() };
        let (walls_reference, walls_candidate) = (walls(&cells_reference), walls(&cells_candidate));
        let near_reference = dilate(&walls_reference, width, height, WALL_TOLERANCE_CELLS);
        let near_candidate = dilate(&walls_candidate, width, height, WALL_TOLERANCE_CELLS);
        let adjacent_candidate = dilate(&walls_candidate, width, height, STRICT_TOLERANCE_CELLS);
        let (mut overlapping_walls, mut adjacent_walls) = (0usize, 0usize);
        let (mut good, mut bad) = (0usize, 0usize);
        let (mut intersection, mut union) = (0usize, 0usize);
        for index in 0..width * height {
            let (cell_reference, cell_candidate) = (cells_reference[index], cells_candidate[index]);
            if walls_reference[index] && cell_candidate.is_known() {
                overlapping_walls += 1;
                adjacent_walls += usize::from(adjacent_candidate[index]);
            }
            if walls_reference[index] {
                if near_candidate[index] {
                    good += 1;
                } else if cell_candidate == Cell::Free {
                    bad += 1;
                }
            }
            if walls_candidate[index] && cell_reference == Cell::Free && !near_reference[index] {
                bad += 1;
            }
            intersection += usize::from(cell_reference.is_known() && cell_candidate.is_known());
            union += usize::from(cell_reference.is_known() || cell_candidate.is_known());
        }
        Counts {
            good,
            bad,
            intersection,
            union,
            overlapping_walls,
            adjacent_walls,
        }
        .fitness()
    }

    /// Binary dilation with a `(2·radius + 1)²` square window over a `width × height` mask, as
    /// two separable passes, each a running count of the set cells in the sliding window (so the
    /// cost does not grow with the radius).
    fn dilate(mask: &[bool], width: usize, height: usize, radius: usize) -> Vec<bool> {
        let mut rows = vec![false; mask.len()];
        for (line, out) in mask.chunks_exact(width).zip(rows.chunks_exact_mut(width)) {
            // Set cells among columns [col − radius, col + radius].
            let mut count = line[..radius.min(width)].iter().filter(|b| **b).count();
            for col in 0..width {
                count += usize::from(col + radius < width && line[col + radius]);
                count -= usize::from(col > radius && line[col - radius - 1]);
                out[col] = count > 0;
            }
        }
        let mut out = vec![false; mask.len()];
        // Set cells among rows [row − radius, row + radius], per column.
        let mut counts = vec![0usize; width];
        for line in rows.chunks_exact(width).take(radius) {
            for (count, set) in counts.iter_mut().zip(line) {
                *count += usize::from(*set);
            }
        }
        for row in 0..height {
            if row + radius < height {
                let entering = &rows[(row + radius) * width..(row + radius + 1) * width];
                for (count, set) in counts.iter_mut().zip(entering) {
                    *count += usize::from(*set);
                }
            }
            if row > radius {
                let leaving = &rows[(row - radius - 1) * width..(row - radius) * width];
                for (count, set) in counts.iter_mut().zip(leaving) {
                    *count -= usize::from(*set);
                }
            }
            for (cell, count) in out[row * width..(row + 1) * width].iter_mut().zip(&counts) {
                *cell = *count > 0;
            }
        }
        out
    }

    /// A grid of random walls and free cells within a few boxes.
    fn random_grid(boxes: &[(usize, usize, usize, u8)]) -> LocalGrid {
        let mut grid = LocalGrid::unknown(GridGeometry::new(0.1, 7.0));
        for (k, (row, col, side, seed)) in boxes.iter().enumerate() {
            for r in *row..(*row + *side).min(grid.size()) {
                for c in *col..(*col + *side).min(grid.size()) {
                    let hash = (r * 31 + c * 17 + k * 7 + usize::from(*seed)) % 11;
                    grid.set(r, c, if hash < 2 { Cell::Occupied } else { Cell::Free });
                }
            }
        }
        grid
    }

    proptest! {
        /// Grids across word boundaries and poses that move them: the counts by words are the
        /// counts cell by cell.
        #[test]
        fn word_counts_are_the_cell_counts(
            reference in proptest::collection::vec((0usize..140, 0usize..140, 1usize..90, any::<u8>()), 0..4),
            candidate in proptest::collection::vec((0usize..140, 0usize..140, 1usize..90, any::<u8>()), 0..4),
            x in -2.0f64..2.0,
            y in -2.0f64..2.0,
            theta in -0.5f64..0.5,
        ) {
            let (reference, candidate) = (random_grid(&reference), random_grid(&candidate));
            let pose = Pose2::new(x, y, theta);
            prop_assert_eq!(fitness(&reference, &candidate, pose), fitness_plain(&reference, &candidate, pose));
        }
    }

    fn room() -> LocalGrid {
        let mut grid = LocalGrid::unknown(GridGeometry::new(0.1, 5.0));
        for row in 10..90 {
            for col in 10..90 {
                let wall =
                    row == 10 || row == 89 || col == 10 || col == 89 || (row == 50 && col < 40);
                grid.set(row, col, if wall { Cell::Occupied } else { Cell::Free });
            }
        }
        grid
    }

    #[test]
    fn correct_alignment_scores_high_and_wrong_low() {
        let grid = room();
        let right = fitness(&grid, &grid, Pose2::IDENTITY);
        assert!(right.score > 0.99, "{right:?}");
        let wrong = fitness(&grid, &grid, Pose2::new(1.5, 2.0, 0.5));
        assert!(wrong.score < 0.6, "{wrong:?}");
        let empty = LocalGrid::unknown(grid.geometry());
        assert_eq!(fitness(&empty, &empty, Pose2::IDENTITY).score, 0.0);
    }
}
