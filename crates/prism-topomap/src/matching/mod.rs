//! Feature-based 2D scan matching (Sec. IV-C, Algorithm 1; what is kept of the authors' code:
//! `docs/reference-differences.md#scan-matching-what-is-kept`).
//!
//! Both grids become wall images ([`wall_image`]), features are detected and matched
//! ([`features`], [`correspondences`]), Algorithm 1 fits a rigid transform ([`rigid_fit`]) and
//! the [`fitness`] scores it. Without a guess, Algorithm 1 starts from several seeds (the
//! RANSAC seed of the ratio-tested matches and [`consensus`] sets of plain nearest
//! neighbours) and keeps the fit with the most wall support ([`hypotheses`]). The result is
//! always `candidate_from_reference`: the pose of the reference (current robot) grid's frame
//! in the candidate (location) grid's frame, i.e. the robot pose in the location.
//!
//! Two detectors: ORB, rotation invariant, for localization where no guess exists; and Harris
//! corners with spatially gated matching for moving along an edge, where the reference grid is
//! first warped by the odometry guess and only a small correction remains.

pub mod basin;
pub mod bit_rows;
pub mod brief;
pub mod consensus;
pub mod correspondences;
pub mod features;
pub mod fitness;
pub mod hamming;
pub mod harris;
pub mod hypotheses;
pub mod nearest_wall;
pub mod orb;
pub mod orb_octree;
pub mod orb_pyramid;
pub mod refine;
pub mod rigid_fit;
pub mod smoothing;
#[cfg(test)]
mod test_pixels;
pub mod wall_image;

use crate::config::{DetectorType, MatcherConfig};
use crate::grid::LocalGrid;
use crate::pose::Pose2;
use crate::uncertainty::{Covariance, UncertainPose};
use features::Features;
use fitness::Fitness;
use std::sync::{Arc, Mutex, OnceLock};

/// Pyramid levels between ORB keypoints that may match (the grids share one scale).
const MAX_OCTAVE_GAP: u8 = 2;

/// A verified alignment of two grids.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Alignment {
    /// The reference grid's frame (the robot) in the candidate grid's frame (the location).
    pub candidate_from_reference: Pose2,
    /// Fitness score in `[0, 1]` (wall agreement × IoU^0.25).
    pub score: f64,
    /// IoU of known cells under the alignment.
    pub iou: f64,
    /// Correspondences kept by Algorithm 1.
    pub inliers: usize,
    /// Share of reference walls within one cell of a candidate wall ([`Fitness`]).
    pub strict_agreement: f64,
    /// Wall support of the best rival hypothesis (a distinctly different pose) over the
    /// winner's, in `[0, 1]` ([`hypotheses`]): near 1 the grids fit two ways, as along a
    /// corridor. 0 for matches from a guess, which have no rival hypotheses.
    pub ambiguity: f64,
    /// How evenly the walls constrain the translation, in `[0, 1]`
    /// ([`refine::Refinement::constraint`]): near 0 along a corridor or a straight facade.
    pub constraint: f64,
    /// Covariance of `candidate_from_reference` in the candidate's frame: the dense
    /// refinement's Gauss–Newton covariance ([`refine`]), or [`UNREFINED_COVARIANCE`] when the
    /// refinement gave none (too few wall pairs, or a step beyond its reach).
    pub covariance: Covariance,
}

/// Added to every match's covariance (0.05 m, 0.02 rad): the Gauss–Newton covariance
/// describes the wall fit alone, not the errors of the grids themselves (scans fused with
/// drifting poses, a small heading bias per grid). Chosen on Intel and FR079 as the smallest
/// round values with which the edges' errors are consistent with their covariances under the
/// cycle test's bound (`eval-log`'s `edges_within_chi_square_99`; the figures are in
/// `docs/experiments.md`).
pub const MATCH_COVARIANCE_FLOOR: Covariance =
    Covariance([[0.0025, 0.0, 0.0], [0.0, 0.0025, 0.0], [0.0, 0.0, 0.0004]]);

impl Alignment {
    /// `candidate_from_reference` with its covariance and [`MATCH_COVARIANCE_FLOOR`].
    pub fn uncertain_pose(&self) -> UncertainPose {
        UncertainPose::new(
            self.candidate_from_reference,
            self.covariance.plus(&MATCH_COVARIANCE_FLOOR),
        )
    }
}

/// Covariance of a pose that dense refinement could not improve: Algorithm 1 on features of
/// a 0.1 m raster is accurate to a few cells and about two degrees.
pub const UNREFINED_COVARIANCE: Covariance =
    Covariance([[0.04, 0.0, 0.0], [0.0, 0.04, 0.0], [0.0, 0.0, 0.0012]]);

/// Where a pose may lie: within `radius` metres of `center`. For a loop closure it is the
/// odometry prediction and its drift tolerance (`mapper::drift::drift_tolerance`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PoseRegion {
    /// The predicted pose.
    pub center: Pose2,
    /// Largest distance from it, metres.
    pub radius: f64,
}

impl PoseRegion {
    /// True when `pose` lies in the region.
    pub fn contains(&self, pose: &Pose2) -> bool {
        self.center.distance_to(pose) <= self.radius
    }
}

/// How far a match with a guess may move it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Jump {
    /// Largest shift from the guess, metres.
    pub distance: f64,
    /// Largest turn from the guess, radians.
    pub angle: f64,
}

impl Jump {
    /// The configured thresholds (`jump_threshold`, `jump_angle_threshold`).
    pub fn of(config: &MatcherConfig) -> Self {
        Self {
            distance: config.jump_threshold,
            angle: config.jump_angle_threshold,
        }
    }

    /// True when `pose` lies within the thresholds of `guess`.
    pub fn admits(&self, guess: Pose2, pose: Pose2) -> bool {
        pose.distance_to(&guess) <= self.distance && pose.angle_to(&guess) <= self.angle
    }
}

/// Why a match failed.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum MatchFailure {
    /// One grid has fewer than two features.
    TooFewFeatures,
    /// Algorithm 1 kept fewer than `min_matches` pairs.
    TooFewMatches,
    /// The alignment scored below `score_threshold`.
    LowScore(f64),
}

/// Features of one grid, computed once and reusable across matches.
#[derive(Clone, Debug, Default)]
pub struct GridFeatures {
    /// ORB features (rotation invariant).
    pub features: Features,
}

/// A reference grid expressed in the candidate frame by a guess of
/// `candidate_from_reference`: the start of a match along the guess, and the grid whose
/// fitness is the guess's own ([`fitness::fitness_in_candidate_frame`]).
pub struct Prealigned {
    /// The guess.
    pub guess: Pose2,
    /// The reference warped by it.
    pub grid: LocalGrid,
}

impl Prealigned {
    /// `reference` warped by `guess`.
    pub fn new(reference: &LocalGrid, guess: Pose2) -> Self {
        Self {
            guess,
            grid: reference.warped(guess),
        }
    }

    /// The fitness of the guess itself against `candidate`.
    pub fn fitness(&self, candidate: &LocalGrid) -> Fitness {
        fitness::fitness_in_candidate_frame(&self.grid, candidate)
    }
}

/// The features of one grid by detector setting ([`ScanMatcher::shared_features`]).
#[derive(Default)]
struct SharedFeatures {
    slots: Mutex<Vec<(FeatureSetting, FeatureSlot)>>,
}

/// What a grid's features depend on besides the grid: the detector and the feature budget.
type FeatureSetting = (DetectorType, usize);
type FeatureSlot = Arc<OnceLock<Arc<Features>>>;

impl SharedFeatures {
    /// The slot of a setting, made empty on first use.
    fn slot(&self, setting: FeatureSetting) -> FeatureSlot {
        let mut slots = self
            .slots
            .lock()
            .unwrap_or_else(|poisoned| poisoned.into_inner());
        if let Some((_, slot)) = slots.iter().find(|(s, _)| *s == setting) {
            return slot.clone();
        }
        let slot = FeatureSlot::default();
        slots.push((setting, slot.clone()));
        slot
    }
}

/// A scan matcher with its parameters.
#[derive(Clone, Debug)]
pub struct ScanMatcher {
    config: MatcherConfig,
}

impl ScanMatcher {
    /// A matcher with the given parameters.
    pub fn new(config: MatcherConfig) -> Self {
        Self { config }
    }

    /// The matcher's parameters.
    pub fn config(&self) -> &MatcherConfig {
        &self.config
    }

    /// Features of a grid for this matcher's detector.
    pub fn features(&self, grid: &LocalGrid) -> Features {
        let image = wall_image::wall_image(grid);
        let geometry = grid.geometry();
        match self.config.detector_type {
            DetectorType::Orb => {
                features::orb_features(&image, &geometry, self.config.max_features)
            }
            DetectorType::HarrisWithDistance => {
                features::corner_features(&image, &geometry, self.config.max_features)
            }
        }
    }

    /// [`Self::features`], computed once per grid and detector setting and kept with the
    /// grid ([`LocalGrid::derived`]): a frame's grid is matched globally by several stages of
    /// one update and by the localization in its thread. A caller that asks while another
    /// thread computes them waits for that result instead of computing them again.
    pub fn shared_features(&self, grid: &LocalGrid) -> Arc<Features> {
        let setting = (self.config.detector_type, self.config.max_features);
        let slot = grid.derived(|_| SharedFeatures::default()).slot(setting);
        slot.get_or_init(|| Arc::new(self.features(grid))).clone()
    }

    /// How many ORB matches between two grids' features one rigid motion explains: the
    /// largest [`consensus`] set of plain nearest neighbours (pairwise consistent in
    /// distance and turn). A geometric check of a place-recognition candidate that needs no
    /// grid and is far cheaper than a match: the matches of a place that only looks alike
    /// rarely agree on one motion, which a retrieval by appearance alone cannot tell.
    pub fn consensus_support(&self, reference: &Features, candidate: &Features) -> usize {
        let nearest = correspondences::orb_matches(
            reference,
            candidate,
            self.config.ratio_test,
            Some(MAX_OCTAVE_GAP),
        )
        .nearest;
        consensus::consistent_sets(&nearest, 1)
            .first()
            .map_or(0, Vec::len)
    }

    /// Aligns `reference` to `candidate` without a guess (global localization).
    pub fn align(
        &self,
        reference: &LocalGrid,
        candidate: &LocalGrid,
    ) -> Result<Alignment, MatchFailure> {
        let reference_features = self.features(reference);
        let candidate_features = self.features(candidate);
        self.align_features(
            reference,
            &reference_features,
            candidate,
            &candidate_features,
        )
    }

    /// Aligns with precomputed features; the grids are needed for the fitness.
    pub fn align_features(
        &self,
        reference: &LocalGrid,
        reference_features: &Features,
        candidate: &LocalGrid,
        candidate_features: &Features,
    ) -> Result<Alignment, MatchFailure> {
        self.align_features_in(
            reference,
            reference_features,
            candidate,
            candidate_features,
            None,
        )
    }

    /// [`Self::align_features`] choosing among the ORB hypotheses inside `region` only (winner
    /// and rivals): a global match searched where odometry allows the robot to be. The
    /// refined pose may leave the region by the refinement's step; callers gate it again. The
    /// corner detector, which matches near a guess already, ignores the region.
    pub fn align_features_in(
        &self,
        reference: &LocalGrid,
        reference_features: &Features,
        candidate: &LocalGrid,
        candidate_features: &Features,
        region: Option<PoseRegion>,
    ) -> Result<Alignment, MatchFailure> {
        if reference_features.len() < 2 || candidate_features.len() < 2 {
            return Err(MatchFailure::TooFewFeatures);
        }
        let (fit, ambiguity) = match self.config.detector_type {
            DetectorType::Orb => self.orb_fit(
                reference,
                reference_features,
                candidate,
                candidate_features,
                region,
            ),
            DetectorType::HarrisWithDistance => rigid_fit::align(
                &correspondences::gated_matches(
                    reference_features,
                    candidate_features,
                    self.config.ratio_test,
                    self.config.search_radius,
                ),
                &self.config.outlier_thresholds,
                self.config.min_matches,
            )
            .map(|fit| (fit, 0.0)),
        }
        .ok_or(MatchFailure::TooFewMatches)?;
        let refine::Refinement {
            candidate_from_reference,
            constraint,
            covariance,
        } = refine::refine_with_constraint(reference, candidate, fit.candidate_from_reference);
        let Fitness {
            score,
            iou,
            strict_agreement,
            ..
        } = fitness::fitness(reference, candidate, candidate_from_reference);
        let alignment = Alignment {
            candidate_from_reference,
            score,
            iou,
            inliers: fit.inliers.len(),
            strict_agreement,
            ambiguity,
            constraint,
            covariance: covariance.unwrap_or(UNREFINED_COVARIANCE),
        };
        if score >= self.config.score_threshold {
            Ok(alignment)
        } else {
            Err(MatchFailure::LowScore(score))
        }
    }

    /// Algorithm 1 on ORB matches without a guess. The putative pairs are the ratio-tested
    /// matches and, since the ratio test drops most correct matches between repetitive wall
    /// images, up to `consensus_seeds` [`consensus`] sets of plain nearest neighbours;
    /// Algorithm 1 starts from the seed (those sets and the RANSAC seed of the ratio-tested
    /// matches) with the most wall support ([`hypotheses`]), among those inside `region` when
    /// one is given. Returns the fit and its ambiguity.
    fn orb_fit(
        &self,
        reference: &LocalGrid,
        reference_features: &Features,
        candidate: &LocalGrid,
        candidate_features: &Features,
        region: Option<PoseRegion>,
    ) -> Option<(rigid_fit::RigidFit, f64)> {
        let thresholds = &self.config.outlier_thresholds;
        let correspondences::OrbMatches {
            ratio_tested: putative,
            nearest,
        } = correspondences::orb_matches(
            reference_features,
            candidate_features,
            self.config.ratio_test,
            (self.config.consensus_seeds > 0).then_some(MAX_OCTAVE_GAP),
        );
        let mut seeds = consensus::consistent_sets(&nearest, self.config.consensus_seeds);
        seeds.push(rigid_fit::ransac_seed(&putative, *thresholds.first()?));
        hypotheses::best_fit(
            &seeds,
            &putative,
            thresholds,
            self.config.min_matches,
            reference,
            candidate,
            region,
        )
    }

    /// Aligns `reference` to `candidate` starting from a guess of `candidate_from_reference`
    /// (moving along an edge, pose correction): the reference is warped by the guess, matched
    /// with spatial gating, and the residual correction is composed with the guess. A result
    /// farther than `jump_threshold` or turned more than `jump_angle_threshold` from the guess is
    /// rejected.
    pub fn align_with_guess(
        &self,
        reference: &LocalGrid,
        candidate: &LocalGrid,
        candidate_features: &Features,
        guess: Pose2,
    ) -> Result<Alignment, MatchFailure> {
        let jump = Jump::of(&self.config);
        self.align_with_guess_within(reference, candidate, candidate_features, guess, jump)
    }

    /// [`Self::align_with_guess`] with the jump thresholds given instead of configured: a
    /// guess known less well (dead reckoning since the last match) may be corrected more.
    pub fn align_with_guess_within(
        &self,
        reference: &LocalGrid,
        candidate: &LocalGrid,
        candidate_features: &Features,
        guess: Pose2,
        jump: Jump,
    ) -> Result<Alignment, MatchFailure> {
        let prealigned = Prealigned::new(reference, guess);
        self.align_prealigned(reference, &prealigned, candidate, candidate_features, jump)
    }

    /// [`Self::align_with_guess_within`] with the reference already warped by the guess.
    pub fn align_prealigned(
        &self,
        reference: &LocalGrid,
        prealigned: &Prealigned,
        candidate: &LocalGrid,
        candidate_features: &Features,
        jump: Jump,
    ) -> Result<Alignment, MatchFailure> {
        let (guess, prealigned) = (prealigned.guess, &prealigned.grid);
        let prealigned_features = self.features(prealigned);
        let by_features = self
            .align_features(
                prealigned,
                &prealigned_features,
                candidate,
                candidate_features,
            )
            .map(|correction| Alignment {
                candidate_from_reference: correction.candidate_from_reference * guess,
                ..correction
            });
        let alignment = match by_features {
            Ok(alignment) => alignment,
            // Too few distinctive corners (a corridor, a turn of a 180° scanner): the guess is
            // good enough for dense refinement alone, which the fitness then judges.
            Err(_) => self.refine_guess(reference, candidate, guess)?,
        };
        if !jump.admits(guess, alignment.candidate_from_reference) {
            return Err(MatchFailure::LowScore(0.0));
        }
        Ok(alignment)
    }

    /// Dense refinement of a guess ([`refine`]), accepted on its fitness.
    fn refine_guess(
        &self,
        reference: &LocalGrid,
        candidate: &LocalGrid,
        guess: Pose2,
    ) -> Result<Alignment, MatchFailure> {
        let refine::Refinement {
            candidate_from_reference,
            constraint,
            covariance,
        } = refine::refine_with_constraint(reference, candidate, guess);
        let Fitness {
            score,
            iou,
            strict_agreement,
            ..
        } = fitness::fitness(reference, candidate, candidate_from_reference);
        if score >= self.config.score_threshold {
            Ok(Alignment {
                candidate_from_reference,
                score,
                iou,
                inliers: 0,
                strict_agreement,
                ambiguity: 0.0,
                constraint,
                covariance: covariance.unwrap_or(UNREFINED_COVARIANCE),
            })
        } else {
            Err(MatchFailure::LowScore(score))
        }
    }
}
