//! The tracked pose's state: where the robot is (`tracking`) and what last fixed its pose
//! (`last_match`, `last_correction_stamp`, `last_correction_turn`). Every change of the
//! current location goes through [`Mapper::place_robot`] and every loss of it through
//! [`Mapper::lose_track`], so that the bookkeeping of a move is written once.
//!
//! The tracked pose's covariance is that of the last match plus the dead reckoning since
//! (`drift::covariance`): a match resets it, odometry widens it.

use super::*;

/// How the robot came to be in a location, which decides what the move resets.
#[derive(Clone, Copy, Debug)]
pub(super) enum Arrival {
    /// Moved to a neighbour along an edge, its pose matched; `turn` is how far the match
    /// turned the edge's prediction (a shortcut edge waits until the pose settles).
    AlongEdge {
        /// Radians.
        turn: f64,
        /// Covariance of the matched pose.
        covariance: Covariance,
        /// The match had feature inliers ([`LastMatch::by_features`]).
        by_features: bool,
    },
    /// Switched to a localized location (loop closure, shortcut, relocalization): the pose
    /// is a verified match (of this covariance), and the loop candidates and the
    /// localization are used up.
    Localized {
        /// Covariance of the matched pose.
        covariance: Covariance,
        /// The match had feature inliers ([`LastMatch::by_features`]).
        by_features: bool,
    },
    /// A new location at the robot pose, which is its origin.
    NewLocation,
    /// A new location at the last verified frame: the pose in it since is dead reckoning, so
    /// the frame does not count as matched (it is no verified frame and the next step runs
    /// scan odometry), but the unverified clock restarts with the location.
    NewAtVerifiedFrame {
        /// Odometer at the verified frame, metres.
        odometer: f64,
        /// Stamp of the verified frame, seconds.
        stamp: f64,
    },
}

impl Mapper {
    /// Puts the robot in `location` at `location_from_base` at the frame of `stamp`.
    pub(super) fn place_robot(
        &mut self,
        location: LocationId,
        location_from_base: Pose2,
        stamp: f64,
        arrival: Arrival,
    ) {
        self.tracking = Some(Tracking {
            current: location,
            location_from_base,
        });
        self.lost_at = None;
        match arrival {
            Arrival::AlongEdge {
                turn,
                covariance,
                by_features,
            } => {
                self.last_correction_stamp = stamp;
                self.last_correction_turn = turn;
                self.mark_matched(covariance, by_features);
            }
            Arrival::Localized {
                covariance,
                by_features,
            } => {
                self.last_correction_turn = 0.0;
                self.pending_closures.clear();
                self.consumed_localization = self.last_localization.take();
                self.mark_matched(covariance, by_features);
            }
            Arrival::NewLocation => {
                self.last_correction_stamp = stamp;
                self.last_correction_turn = 0.0;
                self.consumed_localization = self.last_localization.take();
                self.mark_matched(Covariance::ZERO, true);
            }
            Arrival::NewAtVerifiedFrame {
                odometer,
                stamp: verified_stamp,
            } => self.arrive_at_verified_frame(stamp, odometer, verified_stamp),
        }
    }

    /// [`Arrival::NewAtVerifiedFrame`]: the location's origin is the last verified frame,
    /// at `odometer` and `verified_stamp`, and the pose in it is the dead reckoning since
    /// then, which may be seconds on a keyframe log: its covariance is the drift model's
    /// for that travel and time.
    fn arrive_at_verified_frame(&mut self, stamp: f64, odometer: f64, verified_stamp: f64) {
        self.last_verified = None;
        self.last_correction_stamp = stamp;
        self.last_correction_turn = 0.0;
        self.consumed_localization = self.last_localization.take();
        let since = drift::Drift {
            travelled: self.odometer - odometer,
            elapsed: stamp - verified_stamp,
        };
        self.last_match = LastMatch {
            frame: self.frame_index.saturating_sub(1),
            stamp,
            odometer,
            covariance: drift::covariance(since, &self.config.topomap),
            by_features: true,
        };
    }

    /// The robot is no longer known to be anywhere: it is placed again by global
    /// relocalization, which also verifies the locations near `tracking.current`.
    pub(super) fn lose_track(&mut self) {
        self.lost_at = self.tracking.map(|tracking| RobotState {
            current: tracking.current,
            location_from_base: tracking.location_from_base,
            tracked_covariance: self.tracked_covariance(),
            odom_from_base: self.previous_odometry.unwrap_or(Pose2::IDENTITY),
            odometer: self.odometer,
            stamp: self.clock.now().unwrap_or(f64::NEG_INFINITY),
        });
        self.tracking = None;
        self.failed_relocalizations = 0;
        self.pending_closures.clear();
        // Their poses were the drifting ones that lost the robot.
        self.recent_scans.clear();
    }

    /// Whether a relocalization of a lost robot in `location` at `location_from_base` is
    /// possible given where it got lost: the pose it had then, carried forward by the
    /// odometry since with the dead reckoning's covariance, predicts through the graph where
    /// it is in `location`; the cycle test ([`gates::refuted_by_path`]) refuses a match
    /// beyond the 99 % bound of that prediction. The bound widens with the time and travel
    /// since, so a robot lost for long is searched everywhere again. A robot never tracked
    /// (the first placement in a loaded map) has no prior, and one not placed after
    /// `RELOCALIZATION_ATTEMPTS` tries loses it: its pose at the loss may itself have been
    /// wrong, or it was carried away.
    pub(super) fn lost_robot_allows(
        &self,
        snapshot: &Snapshot,
        location: LocationId,
        location_from_base: UncertainPose,
    ) -> bool {
        let Some(lost) = self
            .lost_at
            .filter(|_| self.failed_relocalizations < RELOCALIZATION_ATTEMPTS)
        else {
            return true;
        };
        let since = drift::Drift {
            travelled: snapshot.odometer - lost.odometer,
            elapsed: snapshot.stamp - lost.stamp,
        };
        let moved = UncertainPose::new(
            lost.odom_from_base.between(&snapshot.odom_from_base),
            drift::covariance(since, &self.config.topomap),
        );
        let now =
            UncertainPose::new(lost.location_from_base, lost.tracked_covariance).compose(&moved);
        let robot = RobotState {
            location_from_base: now.pose,
            tracked_covariance: now.covariance,
            odom_from_base: snapshot.odom_from_base,
            odometer: snapshot.odometer,
            stamp: snapshot.stamp,
            ..lost
        };
        let refuted = gates::refuted_by_path(
            &self.map,
            &robot,
            location,
            location_from_base,
            &self.config.topomap,
        );
        if refuted {
            tracing::debug!(
                "frame {}: relocalization in {location} refused: where the robot got lost in {} does not predict it",
                self.frame_index.saturating_sub(1),
                lost.current
            );
        }
        !refuted
    }

    /// Records that the robot pose was just fixed by a match of `covariance` (or by a new
    /// location, exactly), from matched features or not ([`LastMatch::by_features`]).
    pub(super) fn mark_matched(&mut self, covariance: Covariance, by_features: bool) {
        self.last_match = LastMatch {
            frame: self.frame_index,
            stamp: self.clock.now().unwrap_or(f64::NEG_INFINITY),
            odometer: self.odometer,
            covariance,
            by_features,
        };
    }

    /// What odometry has run since the tracked pose was last fixed by a match (a time of
    /// `-∞` before the clock has a stamp, which every drift model counts as none).
    pub(super) fn drift_since_match(&self) -> drift::Drift {
        let now = self.clock.now().unwrap_or(f64::NEG_INFINITY);
        drift::Drift {
            travelled: self.odometer - self.last_match.odometer,
            elapsed: now - self.last_match.stamp,
        }
    }

    /// Covariance of the tracked pose: the last match's plus the dead reckoning since.
    pub(super) fn tracked_covariance(&self) -> Covariance {
        self.last_match.covariance.plus(&drift::covariance(
            self.drift_since_match(),
            &self.config.topomap,
        ))
    }

    /// False for a dense-only fit (no feature pairs) in the current location that the
    /// tracked pose `x` (covariance `P`) does not predict: the fit `z`, with its covariance `R`
    /// (Gauss–Newton plus the grid's own error, [`Alignment::uncertain_pose`]), must pass
    /// `(z − x)ᵀ (P + R)⁻¹ (z − x) ≤ χ²₃(0.99)`. A dense fit is a local optimizer: along a
    /// corridor it can settle on the next door frame and still report a tight covariance, and
    /// only the prediction shows the slide. After a pause `P` has grown with the dead
    /// reckoning and the test admits what the time allows. Matches with feature pairs, and
    /// matches in other locations (whose prior goes through an edge), are not tested here.
    pub(super) fn tracking_predicts(&self, location: LocationId, alignment: &Alignment) -> bool {
        let Some(prior) = self.tracked_pose().filter(|_| {
            alignment.inliers == 0 && self.tracking.is_some_and(|t| t.current == location)
        }) else {
            return true;
        };
        within_chi_square_99(prior.disagreement(&alignment.uncertain_pose()))
    }

    /// The tracked pose with its covariance.
    pub(super) fn tracked_pose(&self) -> Option<UncertainPose> {
        self.tracking
            .map(|t| UncertainPose::new(t.location_from_base, self.tracked_covariance()))
    }

    pub(super) fn set_pose(&mut self, location_from_base: Pose2) {
        if let Some(tracking) = &mut self.tracking {
            tracking.location_from_base = location_from_base;
        }
    }
}
