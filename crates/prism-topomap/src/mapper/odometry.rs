//! Dead reckoning between frames: odometry increments, scan odometry, a monotonic clock.

use super::*;

impl Mapper {
    /// Advances `location_from_base` by the odometry increment `previous_from_current` and
    /// returns it; an increment longer than `max_odometry_jump` is not applied (scan matching
    /// recovers the pose).
    pub(super) fn dead_reckon(&mut self, odom_from_base: Pose2, frame_index: u64) -> Option<Pose2> {
        let previous = self.previous_odometry.replace(odom_from_base)?;
        let increment = previous.between(&odom_from_base);
        if increment.translation_norm() > self.config.topomap.max_odometry_jump {
            tracing::warn!(
                "frame {frame_index}: odometry jumped {:.1} m; increment ignored",
                increment.translation_norm()
            );
            self.previous_scan = None;
            return None;
        }
        self.odometer += increment.translation_norm();
        if let Some(tracking) = &mut self.tracking {
            tracking.location_from_base = tracking.location_from_base * increment;
        }
        Some(increment)
    }

    /// Scan odometry (`scan_odometry`): the odometry increment is refined by matching the
    /// frame against the previous one along it. Consecutive scans overlap far more than a
    /// scan and a location do, so the heading drift of wheel odometry is caught every frame.
    /// It runs only when no match against a location has fixed the pose at the previous frame
    /// or within `pose_correction_period`, so that it costs nothing while those succeed.
    pub(super) fn refine_increment(
        &mut self,
        grid: &LocalGrid,
        before: Pose2,
        increment: Pose2,
        stamp: f64,
    ) {
        let Some(previous_grid) = self.previous_scan.take() else {
            return;
        };
        let (matched_frame, matched_stamp) = self.last_match;
        if matched_frame.saturating_add(1) == self.frame_index
            || stamp - matched_stamp <= self.config.topomap.pose_correction_period
        {
            return;
        }
        let previous_features = self.edge_matcher.features(&previous_grid);
        let Ok(alignment) =
            self.edge_matcher
                .align_with_guess(grid, &previous_grid, &previous_features, increment)
        else {
            return;
        };
        if let Some(tracking) = &mut self.tracking
            && tracking.location_from_base == before * increment
        {
            tracking.location_from_base = before * alignment.candidate_from_reference;
        }
    }

    /// Stamps that go backwards are held at the latest stamp seen (with a warning), so that
    /// periods and ages stay meaningful on logs with coarse or non-monotonic time.
    pub(super) fn monotonic_stamp(&mut self, stamp: f64, frame_index: u64) -> f64 {
        let stamp = match self.previous_stamp {
            Some(previous) if stamp < previous => {
                tracing::warn!(
                    "frame {frame_index}: time went backwards by {:.3} s; holding the clock",
                    previous - stamp
                );
                previous
            }
            _ => stamp,
        };
        self.previous_stamp = Some(stamp);
        stamp
    }
}
