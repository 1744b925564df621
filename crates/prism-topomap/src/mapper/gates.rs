//! Gates for every edge that is not the odometry link to the previous location (a fix of the
//! reference, which links localized locations unchecked, `REFERENCE_IMPL.md` §5.8). No ground
//! truth enters any gate.
//!
//! A localized location `v` with matched pose `v_from_base` is judged against:
//! - the graph's own estimate: along the shortest path from the current location `c`,
//!   `v_from_base ≈ (c_from_v)⁻¹ · c_from_base`. Short paths (≤ `max_path_estimate_length`)
//!   must agree within `path_agreement + path_agreement_per_metre · length` and
//!   `path_agreement_angle` (plus `path_agreement_angle_per_metre · length`): the match is
//!   then a *consistent* link. Longer paths accumulate edge errors, so they only bound the
//!   match loosely: the match is a *loop* candidate. A match that disagrees with a short path
//!   is judged as a loop candidate too, not rejected: the path may be what holds the error
//!   (one edge with a few degrees of heading error), and a correct match would otherwise be
//!   refused every time the robot comes back;
//! - the odometry drift gate for loops: the odometry poses at which `v` was created and at
//!   which the robot is now predict `v_from_base` up to the drift accumulated since, allowed to
//!   grow as `drift_offset + σ_h · d · √t / √3` for `d` metres and `t` seconds of odometry
//!   ([`drift_tolerance`]). The localizer searches the global match of a location of this run
//!   in that region already ([`drift_region`]), so a wrong twin outside it does not compete.
//!
//! A loop candidate closes a loop only after `loop_confirmations` later frames, each an
//! independent scan, have agreed with it ([`PendingClosure`]): one lucky match in a repetitive
//! corridor, or of an aliased facade, is not enough.

pub use super::drift::{Drift, drift_tolerance};
use crate::config::TopoMapConfig;
use crate::graph::{Location, LocationId, TopoMap};
use crate::matching::PoseRegion;
use crate::pose::{Pose2, wrap_angle};

/// Loop candidates must agree with a long path within this share of its length, metres/metre.
const LOOP_PATH_AGREEMENT_PER_METRE: f64 = 0.15;
/// Angular slack of the loop path gate, radians, plus this per metre of path.
const LOOP_PATH_ANGLE: f64 = 0.35;
const LOOP_PATH_ANGLE_PER_METRE: f64 = 0.01;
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
    /// The graph's path estimate disagrees beyond the loop path tolerance.
    PathDisagrees {
        /// Path length, metres.
        path_length: f64,
        /// Distance between the estimate and the match, metres.
        off: f64,
        /// Allowed distance, metres.
        tolerance: f64,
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
    candidate_from_base: Pose2,
    config: &TopoMapConfig,
) -> Verdict {
    let agrees = |predicted: Pose2, distance: f64, angle: f64| {
        predicted.distance_to(&candidate_from_base) <= distance
            && predicted.angle_to(&candidate_from_base) <= angle
    };
    if let Some(path) = map.shortest_path(robot.current, candidate, PATH_SEARCH_LIMIT) {
        let predicted = path.start_from_goal.inverse() * robot.location_from_base;
        if path.length <= config.max_path_estimate_length {
            let tolerance = config.path_agreement + config.path_agreement_per_metre * path.length;
            tracing::trace!(
                "GATE short path {:.1} m: off by {:.2} m, {:.3} rad",
                path.length,
                predicted.distance_to(&candidate_from_base),
                wrap_angle(predicted.theta - candidate_from_base.theta)
            );
            let angle =
                config.path_agreement_angle + config.path_agreement_angle_per_metre * path.length;
            if agrees(predicted, tolerance, angle) {
                return Verdict::Consistent;
            }
        }
        let tolerance = config.path_agreement + LOOP_PATH_AGREEMENT_PER_METRE * path.length;
        tracing::trace!(
            "GATE loop path {:.1} m: off by {:.2} m (tolerance {tolerance:.2}), {:.3} rad",
            path.length,
            predicted.distance_to(&candidate_from_base),
            wrap_angle(predicted.theta - candidate_from_base.theta)
        );
        if !agrees(
            predicted,
            tolerance,
            LOOP_PATH_ANGLE + LOOP_PATH_ANGLE_PER_METRE * path.length,
        ) {
            return Verdict::Rejected(Rejection::PathDisagrees {
                path_length: path.length,
                off: predicted.distance_to(&candidate_from_base),
                tolerance,
            });
        }
    }
    let Some(location) = map.location(candidate) else {
        return Verdict::Rejected(Rejection::UnknownLocation);
    };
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

/// The loop-closure thresholds of a match: feature inliers (a pose from dense refinement
/// alone stays where its guess put it), `loop_score_threshold`, `loop_strict_agreement` and
/// `loop_max_ambiguity`.
pub fn passes_loop_thresholds(
    inliers: usize,
    score: f64,
    strict_agreement: f64,
    ambiguity: f64,
    config: &TopoMapConfig,
) -> bool {
    inliers > 0
        && score >= config.loop_score_threshold
        && strict_agreement >= config.loop_strict_agreement
        && ambiguity <= config.loop_max_ambiguity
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
}
