//! Gates for every edge that is not the odometry link to the previous location (the authors'
//! code links localized locations unchecked, `docs/reference-differences.md#localized-links`).
//! No ground truth enters any gate
//! (`docs/reference-differences.md#no-ground-truth-in-decisions`).
//!
//! A localized location `v` with matched pose `v_from_base` is judged against:
//! - the graph's own estimate: along the shortest path from the current location `c`,
//!   `v_from_base ≈ (c_from_v)⁻¹ · c_from_base`. Short paths (≤ `max_path_estimate_length`)
//!   must agree within `path_agreement + path_agreement_per_metre · length` and
//!   `path_agreement_angle` (plus `path_agreement_angle_per_metre · length`): the match is
//!   then a *consistent* link. Otherwise the match is a *loop* candidate if it passes the
//!   cycle test: the path's composition and the match must agree within the 99 % chi-square
//!   bound of their covariances (the edges' covariances composed along the path, the
//!   tracked pose's and the match's, [`crate::uncertainty`]), so that a long path bounds the
//!   match only as loosely as its accumulated uncertainty allows. A match that disagrees with
//!   a short path beyond the tolerances is judged by the cycle test too, not rejected: the
//!   path may be what holds the error (one edge with a few degrees of heading error), and a
//!   correct match would otherwise be refused every time the robot comes back;
//! - the odometry drift gate for loops: the odometry poses at which `v` was created and at
//!   which the robot is now predict `v_from_base` up to the drift accumulated since, allowed to
//!   grow as `drift_offset + σ_h · d · √t / √3` for `d` metres and `t` seconds of odometry
//!   ([`drift_tolerance`]). The localizer searches the global match of a location of this run
//!   in that region already ([`drift_region`]), so a wrong twin outside it does not compete.
//!
//! A loop candidate closes a loop only after `loop_confirmations` later frames, each an
//! independent scan, have agreed with it ([`PendingClosure`]): one lucky match in a repetitive
//! corridor, or of an aliased facade, is not enough. A candidate whose feature match misses
//! `loop_score_threshold` or `loop_strict_agreement` needs one agreeing frame more, each found
//! by global matching ([`LoopEvidence`], [`PendingClosure::accepts`]): the evidence is weighed
//! over the frames rather than asked of one.

pub use super::drift::{Drift, drift_tolerance};
use crate::config::TopoMapConfig;
use crate::graph::{GraphPath, Location, LocationId, TopoMap};
use crate::matching::PoseRegion;
use crate::pose::Pose2;
use crate::uncertainty::{Covariance, UncertainPose, within_chi_square_99};

/// Two localizations of one loop agree when within these, metres and radians.
const CONFIRMATION_DISTANCE: f64 = 1.0;
const CONFIRMATION_ANGLE: f64 = 0.15;
/// Longest path searched for an estimate, metres.
const PATH_SEARCH_LIMIT: f64 = 10_000.0;

/// What a localized match means for the graph.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Verdict {
    /// Agrees with a short graph path: a safe link.
    Consistent,
    /// Far along the graph (or in another component) and plausible: a loop-closure candidate.
    Loop,
    /// Contradicts the graph or odometry.
    Rejected(Rejection),
}

/// Which gate refused a localized match, with its figures.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Rejection {
    /// The graph's path estimate and the match fail the cycle test ([`judge`]).
    PathDisagrees {
        /// Path length, metres.
        path_length: f64,
        /// Distance between the estimate and the match, metres.
        off: f64,
        /// Squared Mahalanobis distance of the match from the estimate, under both
        /// covariances (the cycle test's statistic).
        chi_square: f64,
    },
    /// The match lies outside the odometry drift region.
    OutsideDriftRegion {
        /// Distance between the odometry prediction and the match, metres.
        off: f64,
        /// The region's radius, metres.
        radius: f64,
    },
    /// The location is not in the map.
    UnknownLocation,
}

/// Where the robot is, as the gates need it.
#[derive(Clone, Copy, Debug)]
pub struct RobotState {
    /// Current location.
    pub current: LocationId,
    /// Robot pose in it.
    pub location_from_base: Pose2,
    /// Covariance of `location_from_base`.
    pub tracked_covariance: Covariance,
    /// Odometry pose now.
    pub odom_from_base: Pose2,
    /// Odometer now, metres.
    pub odometer: f64,
    /// Stamp of the frame, seconds.
    pub stamp: f64,
}

/// Judges the match `candidate_from_base` of location `candidate`.
pub fn judge(
    map: &TopoMap,
    robot: &RobotState,
    candidate: LocationId,
    candidate_from_base: UncertainPose,
    config: &TopoMapConfig,
) -> Verdict {
    if let Some(path) = map.shortest_path(robot.current, candidate, PATH_SEARCH_LIMIT) {
        match judge_path(&path, robot, candidate_from_base, config) {
            Some(Verdict::Loop) | None => {}
            Some(verdict) => return verdict,
        }
    }
    let Some(location) = map.location(candidate) else {
        return Verdict::Rejected(Rejection::UnknownLocation);
    };
    let candidate_from_base = candidate_from_base.pose;
    let region = drift_region(
        location,
        robot.odom_from_base,
        robot.odometer,
        robot.stamp,
        config,
    );
    tracing::trace!(
        "GATE drift: off by {:.2} m (tolerance {:.2})",
        region.center.distance_to(&candidate_from_base),
        region.radius
    );
    if region.contains(&candidate_from_base) {
        Verdict::Loop
    } else {
        Verdict::Rejected(Rejection::OutsideDriftRegion {
            off: region.center.distance_to(&candidate_from_base),
            radius: region.radius,
        })
    }
}

/// True when the shortest path from the robot's location to `candidate` refutes the match
/// by the cycle test ([`judge_path`]); false without a path.
pub fn refuted_by_path(
    map: &TopoMap,
    robot: &RobotState,
    candidate: LocationId,
    candidate_from_base: UncertainPose,
    config: &TopoMapConfig,
) -> bool {
    map.shortest_path(robot.current, candidate, PATH_SEARCH_LIMIT)
        .and_then(|path| judge_path(&path, robot, candidate_from_base, config))
        .is_some_and(|verdict| matches!(verdict, Verdict::Rejected(_)))
}

/// The robot's pose in the path's goal as the graph predicts it:
/// `goal_from_base = (current_from_goal)⁻¹ · current_from_base`, with the covariance of the
/// edges composed along the path and of the tracked pose (first-order propagation).
fn path_prediction(path: &GraphPath, robot: &RobotState) -> UncertainPose {
    let current_from_base = UncertainPose::new(robot.location_from_base, robot.tracked_covariance);
    let path_pose = UncertainPose::new(path.start_from_goal, path.covariance);
    path_pose.inverse().compose(&current_from_base)
}

/// A consistent match fused with the prediction of the short path that it agrees with
/// ([`judge_path`]): the Kalman update of the prediction by the match,
/// `x = x_p + K (x_m − x_p)`, `K = P_p (P_p + P_m)⁻¹`, `P = (I − K) P_p`. The two are
/// independent estimates of the same pose (the path's edges were measured before this
/// scan), each weighed by its covariance: a match that slides along a corridor, where
/// its own Hessian is weak, keeps the graph's position along it. The match unchanged
/// without such a path (or when the fusion is not finite).
pub fn fused_with_short_path(
    map: &TopoMap,
    robot: &RobotState,
    candidate: LocationId,
    candidate_from_base: UncertainPose,
    config: &TopoMapConfig,
) -> UncertainPose {
    map.shortest_path(robot.current, candidate, config.max_path_estimate_length)
        .and_then(|path| path_prediction(&path, robot).fused_with(&candidate_from_base))
        .unwrap_or(candidate_from_base)
}

/// How far a pose predicted along a graph path of `path_length` metres may lie from a match
/// that agrees with it, metres: `path_agreement + path_agreement_per_metre · path_length`
/// (the edges' errors add up along the path).
pub(super) fn path_tolerance(config: &TopoMapConfig, path_length: f64) -> f64 {
    config.path_agreement + config.path_agreement_per_metre * path_length
}

/// The graph's verdict on a match from the shortest path between the current location and
/// the candidate: `Consistent` when a short path agrees within the configured tolerances,
/// `Rejected` when the match fails the cycle test, `Loop` otherwise (the drift gate decides).
///
/// The cycle test (pairwise consistency, Mangelson et al., ICRA 2018): the path predicts
/// `candidate_from_base ≈ (current_from_candidate)⁻¹ · current_from_base`, with the
/// covariance of the edges composed along the path and of the tracked pose; the match must
/// lie within the 99 % chi-square bound of that prediction and its own covariance.
fn judge_path(
    path: &GraphPath,
    robot: &RobotState,
    candidate_from_base: UncertainPose,
    config: &TopoMapConfig,
) -> Option<Verdict> {
    let predicted = path_prediction(path, robot);
    let off = predicted.pose.distance_to(&candidate_from_base.pose);
    let turn = predicted.pose.angle_to(&candidate_from_base.pose);
    if path.length <= config.max_path_estimate_length {
        let tolerance = path_tolerance(config, path.length);
        let angle =
            config.path_agreement_angle + config.path_agreement_angle_per_metre * path.length;
        tracing::trace!(
            "GATE short path {:.1} m: off by {off:.2} m, {turn:.3} rad",
            path.length
        );
        if off <= tolerance && turn <= angle {
            return Some(Verdict::Consistent);
        }
    }
    let chi_square = predicted.disagreement(&candidate_from_base);
    tracing::trace!(
        "GATE loop path {:.1} m: off by {off:.2} m, {turn:.3} rad, chi-square {chi_square:.1}",
        path.length
    );
    (!within_chi_square_99(chi_square)).then_some(Verdict::Rejected(Rejection::PathDisagrees {
        path_length: path.length,
        off,
        chi_square,
    }))
}

/// Where odometry allows the robot to be in `location`'s frame, with odometry now at
/// `odom_from_base`, the odometer at `odometer` and the clock at `stamp`: around the odometry
/// prediction `location.odom_from_location⁻¹ · odom_from_base`, within [`drift_tolerance`] of
/// what odometry has run since the location was made.
pub fn drift_region(
    location: &Location,
    odom_from_base: Pose2,
    odometer: f64,
    stamp: f64,
    config: &TopoMapConfig,
) -> PoseRegion {
    let since = Drift {
        travelled: odometer - location.odometer_at_creation,
        elapsed: stamp - location.created_at_stamp,
    };
    region_around(
        location.odom_from_location.between(&odom_from_base),
        since,
        config,
    )
}

/// The poses within [`drift_tolerance`] of the odometry prediction `predicted`, odometry
/// having run `since` the location was made. Table IV builds the same region around its
/// pairs' odometry guesses.
pub fn region_around(predicted: Pose2, since: Drift, config: &TopoMapConfig) -> PoseRegion {
    PoseRegion {
        center: predicted,
        radius: drift_tolerance(since, config),
    }
}

/// What one match tells of a loop closure (Sec. IV-B's acceptance of a loop candidate).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LoopEvidence {
    /// No feature pairs (a pose from dense refinement alone stays where its guess put it), or
    /// an ambiguous match: no evidence.
    None,
    /// A feature match that `loop_score_threshold` or `loop_strict_agreement` refuses: the
    /// features place the scan, but the walls fit less well than a single frame needs to
    /// propose a loop on its own (a place seen before from another side overlaps less).
    Weak,
    /// Passes every threshold ([`passes_loop_thresholds`]).
    Strict,
}

impl LoopEvidence {
    /// Independent later frames that must agree with a loop proposed on this evidence before
    /// it closes: `loop_confirmations`, and one more for a weak proposal. The strict test is
    /// a single frame's evidence; a later frame that the features place where the proposal
    /// predicts is evidence of the same kind, from another scan.
    pub fn confirmations_needed(self, config: &TopoMapConfig) -> u32 {
        match self {
            Self::Weak => config.loop_confirmations + 1,
            _ => config.loop_confirmations,
        }
    }
}

/// The loop-closure evidence of a match: feature inliers (a pose from dense refinement
/// alone stays where its guess put it) and `loop_max_ambiguity` make it
/// [`LoopEvidence::Weak`], `loop_score_threshold` and `loop_strict_agreement` as well
/// [`LoopEvidence::Strict`].
pub fn loop_evidence(
    inliers: usize,
    score: f64,
    strict_agreement: f64,
    ambiguity: f64,
    config: &TopoMapConfig,
) -> LoopEvidence {
    if inliers == 0 || ambiguity > config.loop_max_ambiguity {
        LoopEvidence::None
    } else if score >= config.loop_score_threshold
        && strict_agreement >= config.loop_strict_agreement
    {
        LoopEvidence::Strict
    } else {
        LoopEvidence::Weak
    }
}

/// The loop-closure thresholds of a match: feature inliers, `loop_score_threshold`,
/// `loop_strict_agreement` and `loop_max_ambiguity` ([`loop_evidence`]).
pub fn passes_loop_thresholds(
    inliers: usize,
    score: f64,
    strict_agreement: f64,
    ambiguity: f64,
    config: &TopoMapConfig,
) -> bool {
    loop_evidence(inliers, score, strict_agreement, ambiguity, config) == LoopEvidence::Strict
}

/// A loop candidate waiting for an independent match to confirm it.
#[derive(Clone, Copy, Debug)]
pub struct PendingClosure {
    /// The candidate location.
    pub location: LocationId,
    /// Its matched pose of the robot.
    pub location_from_base: Pose2,
    /// Odometry when it was matched.
    pub odom_from_base: Pose2,
    /// Stamp of the localization that matched it.
    pub stamp: f64,
    /// Frame at which it was proposed.
    pub frame: u64,
    /// Confirmation attempts so far.
    pub attempts: u32,
    /// Independent later frames that agreed with it so far.
    pub confirmations: u32,
    /// What the proposing match told of the loop.
    pub evidence: LoopEvidence,
    /// Independent later frames that must agree before it closes the loop
    /// ([`LoopEvidence::confirmations_needed`]).
    pub needed: u32,
}

/// A localization match of one frame that proposes or confirms a loop closure.
#[derive(Clone, Copy, Debug)]
pub struct LoopMatch {
    /// The matched location.
    pub location: LocationId,
    /// The robot's matched pose in it.
    pub location_from_base: Pose2,
    /// Stamp of the localization that found it.
    pub stamp: f64,
    /// What it tells of a loop closure.
    pub evidence: LoopEvidence,
    /// Found along the graph's prediction of the location's pose rather than by global
    /// matching.
    pub along_prediction: bool,
}

impl PendingClosure {
    /// Records a confirming match at a later frame: the candidate now holds that match (so
    /// that the next confirmation is checked against the latest evidence) and the attempts
    /// start again.
    pub fn confirm(
        &mut self,
        location_from_base: Pose2,
        odom_from_base: Pose2,
        stamp: f64,
        frame: u64,
    ) {
        self.location_from_base = location_from_base;
        self.odom_from_base = odom_from_base;
        self.stamp = stamp;
        self.frame = frame;
        self.attempts = 0;
        self.confirmations += 1;
    }

    /// Whether an agreeing match of another frame counts as a confirmation. A strict proposal
    /// is confirmed by strict matches. A weak one is confirmed by global matches, weak or
    /// strict, and not by matches started from a prediction (its own carried forward, or the
    /// graph's): in a periodic place (a facade, a row of equal doors) a match started on an
    /// alias settles on the alias again, frame after frame, so only matches that searched the
    /// drift region on their own weigh against a proposal that one frame did not make strict.
    pub fn accepts(&self, found: &LoopMatch) -> bool {
        match self.evidence {
            LoopEvidence::Strict => found.evidence == LoopEvidence::Strict,
            LoopEvidence::Weak => found.evidence != LoopEvidence::None && !found.along_prediction,
            LoopEvidence::None => false,
        }
    }

    /// True when a match along its own prediction may confirm it
    /// ([`PendingClosure::accepts`]).
    pub fn confirmed_along_prediction(&self) -> bool {
        self.evidence == LoopEvidence::Strict
    }

    /// True once enough independent frames have agreed with it to close the loop.
    pub fn closes(&self) -> bool {
        self.confirmations >= self.needed
    }

    /// The pending match carried forward to the odometry pose `odom_from_base`.
    pub fn location_from_base_at(&self, odom_from_base: Pose2) -> Pose2 {
        self.location_from_base * self.odom_from_base.between(&odom_from_base)
    }

    /// True when `candidate_from_base`, matched now for `candidate` (the pending location or
    /// one within `max_path` metres of it along the graph), agrees with the pending match
    /// carried forward by odometry.
    pub fn confirmed_by(
        &self,
        map: &TopoMap,
        candidate: LocationId,
        candidate_from_base: Pose2,
        odom_from_base: Pose2,
        max_path: f64,
    ) -> bool {
        let pending_now = self.location_from_base_at(odom_from_base);
        let predicted = if candidate == self.location {
            pending_now
        } else if let Some(path) = map.shortest_path(self.location, candidate, max_path) {
            path.start_from_goal.inverse() * pending_now
        } else {
            return false;
        };
        predicted.distance_to(&candidate_from_base) <= CONFIRMATION_DISTANCE
            && predicted.angle_to(&candidate_from_base) <= CONFIRMATION_ANGLE
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn drift_gate_grows_with_distance_and_time() {
        let config = TopoMapConfig {
            drift_offset: 2.0,
            odometry_heading_std: 0.01 * 3f64.sqrt(),
            ..TopoMapConfig::default()
        };
        let since = |travelled, elapsed| Drift { travelled, elapsed };
        assert_eq!(drift_tolerance(since(0.0, 100.0), &config), 2.0);
        assert!((drift_tolerance(since(100.0, 400.0), &config) - 22.0).abs() < 1e-9);
        for bad in [-5.0, f64::NAN, f64::INFINITY] {
            assert_eq!(drift_tolerance(since(bad, bad), &config), 2.0);
        }
        let predicted = Pose2::new(10.0, 0.0, 0.0);
        // An equal room 8 m from where odometry puts the robot, 30 m and 25 s later: not it.
        let alias = Pose2::new(2.0, 0.0, 0.0);
        assert!(!region_around(predicted, since(30.0, 25.0), &config).contains(&alias));
        // The same match for a slow robot, 60 m and 400 s later: odometry may be 14 m off.
        assert!(region_around(predicted, since(60.0, 400.0), &config).contains(&alias));
        let close = Pose2::new(11.5, 1.0, 0.3);
        assert!(region_around(predicted, since(0.0, 0.0), &config).contains(&close));
    }

    /// A corridor of `n` 5 m edges along x, each edge known to `edge_std` metres and
    /// `edge_heading_std` radians; the robot at the far end, exactly.
    fn corridor(n: usize, edge_std: f64, edge_heading_std: f64) -> (TopoMap, RobotState) {
        use crate::grid::{GridGeometry, LocalGrid, PackedGrid};
        let mut map = TopoMap::new();
        for k in 0..=n {
            map.add_location(Location {
                grid: PackedGrid::pack(&LocalGrid::unknown(GridGeometry::new(0.1, 1.0))),
                descriptor: vec![0.0; 4],
                odom_from_location: Pose2::new(5.0 * k as f64, 0.0, 0.0),
                odometer_at_creation: 5.0 * k as f64,
                created_at_frame: k as u64,
                created_at_stamp: 10.0 * k as f64,
                truth: None,
            });
        }
        let edge = UncertainPose::new(
            Pose2::new(5.0, 0.0, 0.0),
            Covariance::isotropic(edge_std, edge_heading_std),
        );
        for k in 0..n {
            assert!(map.add_uncertain_edge(k, k + 1, edge));
        }
        let robot = RobotState {
            current: n,
            location_from_base: Pose2::IDENTITY,
            tracked_covariance: Covariance::isotropic(0.05, 0.01),
            odom_from_base: Pose2::new(5.0 * n as f64, 0.0, 0.0),
            odometer: 5.0 * n as f64,
            stamp: 10.0 * n as f64,
        };
        (map, robot)
    }

    #[test]
    fn cycle_test_allows_what_the_path_uncertainty_allows() {
        let config = TopoMapConfig::default();
        let matched = |x: f64, y: f64| {
            UncertainPose::new(Pose2::new(x, y, 0.0), Covariance::isotropic(0.05, 0.01))
        };
        // 20 edges, 100 m: each edge 0.1 m and 1° uncertain. The path predicts the robot
        // 100 m along x of location 0; the heading errors spread the prediction sideways by
        // about σ = 1° · √20 · 100 m / √3 ≈ 4.5 m, and along the path by only 0.1 · √20 m.
        let (map, robot) = corridor(20, 0.1, 1f64.to_radians());
        let verdict = |x, y| judge(&map, &robot, 0, matched(x, y), &config);
        assert_eq!(verdict(100.0, 0.0), Verdict::Loop);
        assert_eq!(verdict(100.0, 6.0), Verdict::Loop);
        assert!(matches!(
            verdict(100.0, 20.0),
            Verdict::Rejected(Rejection::PathDisagrees { .. })
        ));
        // 3 m along the path is many of its along-path sigmas: an aliased corridor twin.
        assert!(matches!(
            verdict(103.0, 0.0),
            Verdict::Rejected(Rejection::PathDisagrees { .. })
        ));
        // The same offsets after a path of ten times less certain edges pass.
        let (loose, robot) = corridor(20, 1.0, 5f64.to_radians());
        assert_eq!(
            judge(&loose, &robot, 0, matched(103.0, 20.0), &config),
            Verdict::Loop
        );
        // A short path that agrees is a consistent link.
        let (map, robot) = corridor(2, 0.1, 1f64.to_radians());
        assert_eq!(
            judge(&map, &robot, 0, matched(10.2, 0.1), &config),
            Verdict::Consistent
        );
    }

    #[test]
    fn a_consistent_match_that_slides_along_a_corridor_keeps_the_paths_position_along_it() {
        let config = TopoMapConfig::default();
        // Two 5 m edges known to 0.1 m: the path puts the robot 10 m along x of location 0.
        let (map, robot) = corridor(2, 0.1, 1f64.to_radians());
        // A match 0.4 m further along, weak along the corridor (σx 1 m) and firm across it.
        let slid = UncertainPose::new(
            Pose2::new(10.4, 0.05, 0.0),
            Covariance([[1.0, 0.0, 0.0], [0.0, 0.0025, 0.0], [0.0, 0.0, 1e-4]]),
        );
        assert_eq!(judge(&map, &robot, 0, slid, &config), Verdict::Consistent);
        let fused = fused_with_short_path(&map, &robot, 0, slid, &config);
        assert!((fused.pose.x - 10.0).abs() < 0.05, "{:?}", fused.pose);
        // Across the corridor the match is the firmer estimate and moves the pose.
        assert!(fused.pose.y > 0.02, "{:?}", fused.pose);
        assert!(fused.covariance.0[0][0] < 0.1 * 0.1 * 2.0 + 0.05 * 0.05);
        // A path longer than `max_path_estimate_length` predicts nothing: the match.
        let (long, far) = corridor(20, 0.1, 1f64.to_radians());
        assert_eq!(
            fused_with_short_path(&long, &far, 0, slid, &config).pose,
            slid.pose
        );
    }

    #[test]
    fn a_lost_robot_is_not_placed_where_the_graph_says_it_cannot_be() {
        let config = TopoMapConfig::default();
        let matched =
            |x: f64| UncertainPose::new(Pose2::new(x, 0.0, 0.0), Covariance::isotropic(0.05, 0.01));
        let (map, robot) = corridor(20, 0.1, 1f64.to_radians());
        assert!(!refuted_by_path(&map, &robot, 0, matched(100.0), &config));
        assert!(refuted_by_path(&map, &robot, 0, matched(106.0), &config));
        // Lost for long: the tracked pose is known to a few metres, and the twin is possible.
        let long_lost = RobotState {
            tracked_covariance: Covariance::isotropic(5.0, 0.3),
            ..robot
        };
        assert!(!refuted_by_path(
            &map,
            &long_lost,
            0,
            matched(106.0),
            &config
        ));
    }

    #[test]
    fn a_weak_loop_proposal_waits_for_one_more_frame_found_by_global_matching() {
        let config = TopoMapConfig::default();
        let evidence = |inliers, score, strict, ambiguity| {
            loop_evidence(inliers, score, strict, ambiguity, &config)
        };
        let strict = config.loop_strict_agreement;
        let score = config.loop_score_threshold;
        assert_eq!(evidence(10, score, strict, 0.0), LoopEvidence::Strict);
        assert_eq!(evidence(10, score, strict - 0.05, 0.0), LoopEvidence::Weak);
        assert_eq!(evidence(10, score - 0.03, 1.0, 0.0), LoopEvidence::Weak);
        // Dense refinement alone, or a pose that a rival explains as well: nothing.
        assert_eq!(evidence(0, 1.0, 1.0, 0.0), LoopEvidence::None);
        let ambiguous = config.loop_max_ambiguity + 0.05;
        assert_eq!(evidence(10, 1.0, 1.0, ambiguous), LoopEvidence::None);
        assert!(passes_loop_thresholds(10, score, strict, 0.0, &config));
        assert!(!passes_loop_thresholds(
            10,
            score,
            strict - 0.05,
            0.0,
            &config
        ));

        let proposal = |evidence: LoopEvidence| PendingClosure {
            location: 3,
            location_from_base: Pose2::IDENTITY,
            odom_from_base: Pose2::IDENTITY,
            stamp: 0.0,
            frame: 10,
            attempts: 0,
            confirmations: 0,
            evidence,
            needed: evidence.confirmations_needed(&config),
        };
        let found = |evidence, along_prediction| LoopMatch {
            location: 3,
            location_from_base: Pose2::IDENTITY,
            stamp: 1.0,
            evidence,
            along_prediction,
        };
        let strong = proposal(LoopEvidence::Strict);
        assert_eq!(strong.needed, config.loop_confirmations);
        assert!(strong.confirmed_along_prediction());
        assert!(strong.accepts(&found(LoopEvidence::Strict, true)));
        assert!(!strong.accepts(&found(LoopEvidence::Weak, false)));

        let mut weak = proposal(LoopEvidence::Weak);
        assert_eq!(weak.needed, config.loop_confirmations + 1);
        // A match started from a prediction may settle on the same alias as the proposal.
        assert!(!weak.confirmed_along_prediction());
        assert!(!weak.accepts(&found(LoopEvidence::Strict, true)));
        assert!(weak.accepts(&found(LoopEvidence::Weak, false)));
        assert!(weak.accepts(&found(LoopEvidence::Strict, false)));
        assert!(!weak.accepts(&found(LoopEvidence::None, false)));
        for frame in 11..11 + u64::from(weak.needed) {
            assert!(!weak.closes());
            weak.confirm(Pose2::IDENTITY, Pose2::IDENTITY, frame as f64, frame);
        }
        assert!(weak.closes());
    }
}
