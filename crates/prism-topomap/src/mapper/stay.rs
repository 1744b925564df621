//! Stage 1 of Sec. IV-A: stay in the current location while the robot is inside it, and
//! the stay test that moves and switches share.

use super::*;

/// A match of the tracked pose against the current location that found no pose: the frame,
/// the location, the guess and the jump it was allowed. The match is a function of these
/// and of the frame's scan, so the same inputs at the same frame find no pose either.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct FailedStayMatch {
    pub frame: u64,
    pub location: LocationId,
    pub guess: Pose2,
    pub jump: Jump,
}

impl Mapper {
    /// Stage 1: true when the robot is still inside the current location (an observed cell
    /// lies within `inside_margin` of it, the location observed at least `iou_threshold` of
    /// the current grid's observed cells, or of what the robot saw over the last metres
    /// ([`Self::coverage`]), and it is within `max_edge_length`). Periodically corrects the
    /// pose by matching against it.
    pub(super) fn stay_in_current(&mut self, snapshot: &Snapshot, tracking: Tracking) -> bool {
        let Some(location_grid) = self.cache.grid(&self.map, tracking.current) else {
            return false;
        };
        if snapshot.stamp - self.last_correction_stamp >= self.config.topomap.pose_correction_period
        {
            self.last_correction_stamp = snapshot.stamp;
            self.correct_in_current(snapshot, tracking);
        }
        if self.last_match.frame != self.frame_index {
            // The matching above ran beside a threaded localization; the relocalization
            // reads it.
            self.collect_localization();
            self.relocalize_in_current(snapshot, tracking.current);
        }
        self.run_deferred_scan_odometry(&snapshot.grid);
        let location_from_base = self
            .tracking
            .map_or(tracking.location_from_base, |t| t.location_from_base);
        let unverified = snapshot.stamp - self.last_match.stamp;
        let verified = unverified <= self.config.topomap.max_unverified_time;
        if !verified {
            tracing::debug!(
                "frame {}: leaving {}: pose unverified for {unverified:.1} s",
                self.frame_index - 1,
                tracking.current
            );
        }
        self.seen_lately = self.seen_lately(snapshot);
        let stay =
            verified && self.fits_location(&location_grid, &snapshot.grid, location_from_base);
        if !stay {
            tracing::debug!(
                "frame {}: leaving {} at {location_from_base:?} (inside {}, distance {:.2}, coverage {:.2})",
                self.frame_index - 1,
                tracking.current,
                location_grid.observed_near(
                    [location_from_base.x, location_from_base.y],
                    self.config.topomap.inside_margin
                ),
                location_from_base.translation_norm(),
                self.coverage(
                    &location_grid,
                    &snapshot.grid,
                    location_from_base,
                    self.config.topomap.iou_threshold
                )
            );
        }
        stay
    }

    /// The stay test's match of the frame against the current location along the tracked
    /// pose ([`Self::match_tracked`]): a match corrects the tracked pose
    /// ([`Self::fuse_tracked`]); a failed one is remembered, so that a new location's odometry
    /// link does not repeat it.
    fn correct_in_current(&mut self, snapshot: &Snapshot, tracking: Tracking) {
        let alignment = self.match_tracked(
            &snapshot.grid,
            tracking.current,
            tracking.location_from_base,
        );
        if alignment.is_none() {
            self.failed_stay_match = Some(FailedStayMatch {
                frame: self.frame_index,
                location: tracking.current,
                guess: tracking.location_from_base,
                jump: self.tracking_jump(),
            });
        }
        if let Some(alignment) = alignment {
            self.stats.pose_corrections += 1;
            tracing::debug!(
                "frame {}: pose corrected in {} by {:?} (score {:.2}, {} inliers)",
                self.frame_index - 1,
                tracking.current,
                tracking
                    .location_from_base
                    .between(&alignment.candidate_from_reference),
                alignment.score,
                alignment.inliers
            );
            let corrected = self.fuse_tracked(&alignment);
            self.mark_matched(corrected.covariance, alignment.inliers > 0);
            self.last_correction_turn = corrected.pose.angle_to(&tracking.location_from_base);
            self.set_pose(corrected.pose);
        }
    }

    /// The tracked pose corrected by a match against the current location: the Kalman
    /// update of the tracked pose (the prior, [`Self::tracked_covariance`]) by the match's
    /// Gauss–Newton covariance, which is long where the walls leave the pose free. Along a
    /// corridor the pose keeps its dead reckoning instead of sliding to wherever a few
    /// corners put it; across it, the match wins. The floor of the match covariance, the
    /// location grid's own error, is shared by every match against the grid and is not
    /// evidence of a new pose, so it does not enter this update (edges add it, and arrivals
    /// by other matches carry it). A kept guess (`match_tracked` found no better pose than
    /// the prior's own) is fused as a measurement at the guess with the covariance of the
    /// correction it beat: the walls confirm the pose, and the covariance shrinks to the
    /// match's (`docs/experiments.md` measures the alternative).
    pub(super) fn fuse_tracked(&self, alignment: &Alignment) -> UncertainPose {
        let measured = UncertainPose::new(alignment.candidate_from_reference, alignment.covariance);
        self.tracked_pose()
            .and_then(|prior| prior.fused_with(&measured))
            .unwrap_or(measured)
    }

    /// Corrects the tracked pose by this frame's localization in the current location when
    /// no match against it has fixed the pose at this frame. After a pause or a turn in place
    /// the dead reckoning may have turned the pose beyond what matching along it recovers
    /// (its corners are gated around the guess), while place recognition and global matching
    /// have no such limit. The localized pose `z` (covariance `R`, carried forward) is taken
    /// only where the tracked pose `x` (covariance `P`) predicts it, `(x − z)ᵀ (P + R)⁻¹ (x − z)
    /// ≤ χ²₃(0.99)`, and where the other matcher, started from it, agrees
    /// ([`Self::second_opinion`]); the pose then becomes the Kalman update of `x` by the
    /// second opinion's pose with covariance `R`.
    fn relocalize_in_current(&mut self, snapshot: &Snapshot, current: LocationId) {
        let Some(localization) = self
            .last_localization
            .as_ref()
            .filter(|_| self.localization_arrived_at == Some(self.frame_index))
        else {
            return;
        };
        let Some(candidate) = localization.matched.iter().find(|c| c.location == current) else {
            return;
        };
        let candidate = *candidate;
        let localized = self.carried_forward(localization, &candidate, snapshot);
        let Some(tracked) = self.tracked_pose() else {
            return;
        };
        let disagreement = tracked.disagreement(&localized);
        if !within_chi_square_99(disagreement) {
            return;
        }
        let pose = self.second_opinion(
            snapshot,
            current,
            localized.pose,
            candidate.along_prediction,
        );
        let Some(pose) = pose else {
            return;
        };
        let measured = UncertainPose { pose, ..localized };
        let corrected = tracked.fused_with(&measured).unwrap_or(measured);
        tracing::debug!(
            "frame {}: pose relocalized in {current} by {:?} (χ² {disagreement:.2})",
            self.frame_index - 1,
            tracked.pose.between(&corrected.pose),
        );
        self.stats.pose_corrections += 1;
        self.mark_matched(corrected.covariance, candidate.inliers > 0);
        self.set_pose(corrected.pose);
    }

    /// The stay test of stage 1 for the robot at `location_from_base` in a location's grid:
    /// an observed cell lies within `inside_margin` of the robot, it is within
    /// `max_edge_length` of the origin, and the location covers at least `iou_threshold` of
    /// the current grid or of what the robot saw over the last metres ([`Self::coverage`]).
    /// Moves and switches use it too, so that the robot never enters a location it would
    /// leave at once.
    pub(super) fn fits_location(
        &self,
        location_grid: &LocalGrid,
        grid: &LocalGrid,
        location_from_base: Pose2,
    ) -> bool {
        self.overlaps(
            location_grid,
            grid,
            location_from_base,
            self.config.topomap.iou_threshold,
        )
    }

    /// The stay test with a coverage margin: entering a location asks for more overlap than
    /// staying in it, so that the robot does not flip between locations at the threshold.
    pub(super) fn can_enter(
        &self,
        location_grid: &LocalGrid,
        grid: &LocalGrid,
        location_from_base: Pose2,
    ) -> bool {
        let threshold = self.config.topomap.iou_threshold + ENTER_COVERAGE_MARGIN;
        self.overlaps(location_grid, grid, location_from_base, threshold)
    }

    pub(super) fn overlaps(
        &self,
        location_grid: &LocalGrid,
        grid: &LocalGrid,
        location_from_base: Pose2,
        iou_threshold: f64,
    ) -> bool {
        let margin = self.config.topomap.inside_margin;
        location_grid.observed_near([location_from_base.x, location_from_base.y], margin)
            && location_from_base.translation_norm() <= self.config.topomap.max_edge_length
            && self.coverage(location_grid, grid, location_from_base, iou_threshold)
                >= iou_threshold
    }

    /// How much of what the robot sees `location_grid` covers at `location_from_base`: of the
    /// frame's `grid`, or, where that is below `enough`, of what the robot saw over the last
    /// metres ([`SeenLately`](recent_scans::SeenLately)), whichever is more. Another grid
    /// than the frame's is taken alone.
    pub(super) fn coverage(
        &self,
        location_grid: &LocalGrid,
        grid: &LocalGrid,
        location_from_base: Pose2,
        enough: f64,
    ) -> f64 {
        let now = location_grid.coverage_of(grid, location_from_base);
        match &self.seen_lately {
            Some(seen) if now < enough && seen.completes(grid) => {
                now.max(location_grid.coverage_of(seen.grid(), location_from_base))
            }
            _ => now,
        }
    }
}
