//! Choosing where Algorithm 1 starts: it runs from each of several seed sets of
//! correspondences (the RANSAC seed of the ratio-tested matches and the [`super::consensus`]
//! sets), and the fit that lays the most reference walls on candidate walls wins. The seeds'
//! own least-squares fits are not compared: a seed holding a few wrong pairs is off by several
//! degrees until Algorithm 1 has dropped them.
//!
//! The wall support of a pose `T = candidate_from_reference` is `hits − misses` over a sample
//! of the reference grid's wall cells `p`: `T·p` is a hit when a candidate wall lies within
//! one cell of it and a miss when it falls on free candidate space with no wall within one
//! cell; unknown space counts neither way. It reads a 3×3 neighbourhood for each of at most
//! `SAMPLED_WALLS` wall cells and builds no dilated masks, a small fraction of the cost of
//! the full [`super::fitness`], so every seed can be tried. The best rival fit (one far from
//! the winner) measures how ambiguous the match is.

use super::PoseRegion;
use super::correspondences::Correspondence;
use super::rigid_fit::{self, RigidFit};
use crate::grid::{Cell, LocalGrid};
use crate::pose::Pose2;

/// Wall cells sampled from the reference grid, at most.
const SAMPLED_WALLS: usize = 600;
/// A fit farther than this from the winner, metres, or turned more ([`RIVAL_ANGLE`],
/// radians), is a rival: a different explanation of the walls rather than the same one.
const RIVAL_DISTANCE: f64 = 1.0;
const RIVAL_ANGLE: f64 = 0.2;

/// Algorithm 1 from every seed (over `putative` and the seed's own pairs): the fit with the
/// largest wall support, if any seed keeps `min_matches` pairs, and its [`ambiguity`]. With a
/// `region`, only fits inside it count, as winner or as rival: a loop closure searched where
/// odometry allows the robot to be ([`PoseRegion`]).
pub fn best_fit(
    seeds: &[Vec<Correspondence>],
    putative: &[Correspondence],
    outlier_thresholds: &[f64],
    min_matches: usize,
    reference: &LocalGrid,
    candidate: &LocalGrid,
    region: Option<PoseRegion>,
) -> Option<(RigidFit, f64)> {
    let from_seed = |seed: &Vec<Correspondence>| {
        let mut pairs = putative.to_vec();
        pairs.extend(seed.iter().filter(|pair| !putative.contains(pair)));
        rigid_fit::align_from(seed, &pairs, outlier_thresholds, min_matches)
            .filter(|fit| region.is_none_or(|r| r.contains(&fit.candidate_from_reference)))
    };
    // A single seed has nothing to be chosen against, nor a rival.
    if let [seed] = seeds {
        return from_seed(seed).map(|fit| (fit, 0.0));
    }
    let walls = sampled_walls(reference);
    let fits: Vec<(i64, RigidFit)> = seeds
        .iter()
        .filter_map(|seed| {
            let fit = from_seed(seed)?;
            Some((
                wall_support(&walls, candidate, fit.candidate_from_reference),
                fit,
            ))
        })
        .collect();
    let (best_support, best) = fits.iter().max_by_key(|(support, _)| *support)?;
    let rival = fits
        .iter()
        .filter(|(_, fit)| {
            let (a, b) = (fit.candidate_from_reference, best.candidate_from_reference);
            a.distance_to(&b) > RIVAL_DISTANCE || a.angle_to(&b) > RIVAL_ANGLE
        })
        .map(|(support, _)| *support)
        .max();
    Some((best.clone(), ambiguity(*best_support, rival)))
}

/// How well a distinct rival explains the walls compared with the winner: the rival's support
/// over the winner's, in `[0, 1]`; 0 without a rival (or with one that explains nothing), 1
/// when the winner explains nothing. Near 1, the grids fit two ways (a corridor, two equal
/// rooms), and the winner may be the wrong one.
fn ambiguity(best_support: i64, rival_support: Option<i64>) -> f64 {
    if best_support <= 0 {
        return 1.0;
    }
    rival_support.map_or(0.0, |rival| {
        rival.clamp(0, best_support) as f64 / best_support as f64
    })
}

/// Every `k`-th wall point of `grid`, so that at most [`SAMPLED_WALLS`] remain.
fn sampled_walls(grid: &LocalGrid) -> Vec<[f64; 2]> {
    let walls = grid.wall_points();
    let stride = walls.len().div_ceil(SAMPLED_WALLS).max(1);
    walls.into_iter().step_by(stride).collect()
}

/// `hits − misses` of `walls` (reference frame) mapped into `candidate`.
pub fn wall_support(
    walls: &[[f64; 2]],
    candidate: &LocalGrid,
    candidate_from_reference: Pose2,
) -> i64 {
    let geometry = candidate.geometry();
    let size = geometry.size;
    let (sin, cos) = candidate_from_reference.theta.sin_cos();
    let Pose2 { x, y, .. } = candidate_from_reference;
    let mut support = 0i64;
    for [px, py] in walls {
        let mapped = [cos * px - sin * py + x, sin * px + cos * py + y];
        let Some((row, col)) = geometry.cell_of(mapped) else {
            continue;
        };
        let centre = candidate.get(row, col);
        if centre == Cell::Unknown {
            continue;
        }
        let near_wall = (row.saturating_sub(1)..=(row + 1).min(size - 1)).any(|r| {
            (col.saturating_sub(1)..=(col + 1).min(size - 1))
                .any(|c| candidate.get(r, c) == Cell::Occupied)
        });
        if near_wall {
            support += 1;
        } else if centre == Cell::Free {
            support -= 1;
        }
    }
    support
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grid::GridGeometry;

    /// An L-shaped wall with free space in front of it.
    fn corner() -> LocalGrid {
        let mut grid = LocalGrid::unknown(GridGeometry::new(0.1, 5.0));
        for row in 10..90 {
            for col in 10..90 {
                grid.set(row, col, Cell::Free);
            }
        }
        for k in 10..90 {
            grid.set(10, k, Cell::Occupied);
            grid.set(k, 10, Cell::Occupied);
        }
        grid
    }

    /// Two parallel walls along the rows (x), free space between them.
    fn corridor() -> LocalGrid {
        let mut grid = LocalGrid::unknown(GridGeometry::new(0.1, 5.0));
        for row in 0..100 {
            for col in 41..60 {
                grid.set(row, col, Cell::Free);
            }
            grid.set(row, 40, Cell::Occupied);
            grid.set(row, 60, Cell::Occupied);
        }
        grid
    }

    #[test]
    fn a_corridor_fits_two_ways_and_a_corner_one() {
        let shifted = Pose2::new(1.0, 0.0, 0.0);
        let ambiguity_of = |grid: &LocalGrid| {
            let walls = sampled_walls(grid);
            let rival = wall_support(&walls, grid, shifted);
            ambiguity(wall_support(&walls, grid, Pose2::IDENTITY), Some(rival))
        };
        assert!(ambiguity_of(&corridor()) > 0.85);
        assert!(ambiguity_of(&corner()) < 0.2);
        assert_eq!(ambiguity(0, None), 1.0);
        assert_eq!(ambiguity(50, None), 0.0);
    }

    #[test]
    fn a_region_confines_the_winner_and_its_rivals() {
        // Along a corridor the identity and a 1.5 m shift explain the walls about as well.
        let grid = corridor();
        let seed = |dx: f64| -> Vec<Correspondence> {
            [[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [1.0, 1.0]]
                .iter()
                .map(|&[x, y]| Correspondence {
                    in_reference: [x, y],
                    in_candidate: [x + dx, y],
                    distance: 0,
                    turn: 0.0,
                })
                .collect()
        };
        let seeds = [seed(0.0), seed(1.5)];
        let fit = |region| best_fit(&seeds, &[], &[0.5], 3, &grid, &grid, region);
        let (_, ambiguity) = fit(None).expect("a fit");
        assert!(ambiguity > 0.5, "two ways along the corridor: {ambiguity}");
        let region = |x| PoseRegion {
            center: Pose2::new(x, 0.0, 0.0),
            radius: 0.5,
        };
        for x in [0.0, 1.5] {
            let (inside, ambiguity) = fit(Some(region(x))).expect("a fit in the region");
            assert!(region(x).contains(&inside.candidate_from_reference));
            assert_eq!(ambiguity, 0.0, "the other fit is outside: no rival");
        }
        assert!(fit(Some(region(5.0))).is_none());
    }

    #[test]
    fn the_true_pose_has_the_most_support() {
        let grid = corner();
        let walls = sampled_walls(&grid);
        let at_truth = wall_support(&walls, &grid, Pose2::IDENTITY);
        assert_eq!(at_truth, walls.len() as i64);
        assert!(wall_support(&walls, &grid, Pose2::new(1.0, 1.0, 0.0)) < at_truth / 2);
        assert!(wall_support(&walls, &grid, Pose2::new(0.0, 0.0, 0.3)) < at_truth / 2);
    }
}
