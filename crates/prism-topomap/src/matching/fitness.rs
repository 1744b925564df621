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

/// The fitness of `candidate_from_reference` and the IoU it gives, in `[0, 1]`.
pub fn fitness(
    reference: &LocalGrid,
    candidate: &LocalGrid,
    candidate_from_reference: Pose2,
) -> Fitness {
    fitness_in_candidate_frame(&reference.warped(candidate_from_reference), candidate)
}

/// [`fitness`] of a reference already expressed in the candidate frame (`warped`).
pub fn fitness_in_candidate_frame(warped: &LocalGrid, candidate: &LocalGrid) -> Fitness {
    let Some(window) = known_window(warped, candidate) else {
        return Fitness {
            score: 0.0,
            wall_agreement: 0.0,
            iou: 0.0,
            strict_agreement: 0.0,
        };
    };
    let LabelMasks {
        walls: walls_reference,
        free: free_reference,
        known: known_reference,
    } = LabelMasks::of(warped, &window);
    let LabelMasks {
        walls: walls_candidate,
        free: free_candidate,
        known: known_candidate,
    } = LabelMasks::of(candidate, &window);
    let near_reference = walls_reference.dilated(WALL_TOLERANCE_CELLS);
    let near_candidate = walls_candidate.dilated(WALL_TOLERANCE_CELLS);
    let adjacent_candidate = walls_candidate.dilated(STRICT_TOLERANCE_CELLS);
    let overlapping_walls = BitRows::count(&[&walls_reference, &known_candidate], &[]);
    let adjacent_walls = BitRows::count(
        &[&walls_reference, &known_candidate, &adjacent_candidate],
        &[],
    );
    // A reference wall is good near a candidate wall, bad on clearly free candidate space;
    // and a candidate wall on clearly free reference space is bad.
    let good = BitRows::count(&[&walls_reference, &near_candidate], &[]);
    let bad = BitRows::count(&[&walls_reference, &free_candidate], &[&near_candidate])
        + BitRows::count(&[&walls_candidate, &free_reference], &[&near_reference]);
    Counts {
        good,
        bad,
        intersection: BitRows::count(&[&known_reference, &known_candidate], &[]),
        union: BitRows::count_either(&known_reference, &known_candidate),
        overlapping_walls,
        adjacent_walls,
    }
    .fitness()
}

/// The window of either grid's known cells, grown by the wall tolerance and one cell: cells
/// outside it are unknown in both grids and add nothing, and the margin keeps the dilations
/// exact. `None` when neither grid has a known cell.
fn known_window(warped: &LocalGrid, candidate: &LocalGrid) -> Option<Window> {
    let margin = WALL_TOLERANCE_CELLS + 1;
    match (
        warped.known_window(margin),
        candidate.known_window(margin),
    ) {
        (Some(a), Some(b)) => Some(a.union(&b)),
        (Some(a), None) | (None, Some(a)) => Some(a),
        (None, None) => None,
    }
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
        let Some(window) = known_window(&warped, candidate) else {
            return fitness(reference, candidate, candidate_from_reference);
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
