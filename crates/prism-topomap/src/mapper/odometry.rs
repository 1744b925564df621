//! Dead reckoning between frames: odometry increments, scan odometry, a monotonic clock.

use super::*;

/// Standard deviation of a scan-to-scan match's heading, radians (measured on FR079 against
/// the reference poses: mean absolute error 0.008 rad).
const SCAN_HEADING_STD: f64 = 0.01;
/// Standard deviation of a scan-to-scan match's position, metres (mean error 0.02–0.04 m).
const SCAN_POSITION_STD: f64 = 0.03;

/// Largest correction of the tracked pose by one match, metres and radians.
const MAX_TRACKING_JUMP: f64 = 1.5;
const MAX_TRACKING_TURN: f64 = 0.35;

/// The weight of a measurement of standard deviation `measurement_std` against a prior of
/// variance `prior_variance`: `σ_p² / (σ_p² + σ_m²)`.
fn weight(prior_variance: f64, measurement_std: f64) -> f64 {
    let total = prior_variance + measurement_std * measurement_std;
    if total > 0.0 && total.is_finite() {
        prior_variance / total
    } else {
        0.0
    }
}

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
            self.recent_scans.clear();
            return None;
        }
        self.odometer += increment.translation_norm();
        if let Some(tracking) = &mut self.tracking {
            tracking.location_from_base = tracking.location_from_base * increment;
        }
        Some(increment)
    }

    /// Scan odometry (`scan_odometry`): the odometry increment is refined by matching the
    /// frame against the previous one along it. The two estimates of the increment are fused
    /// by inverse-variance weighting, per component: wheel odometry of a step of `dt` seconds
    /// has heading variance `odometry_heading_std² · dt` (a random walk) and position variance
    /// `(odometry_speed_std · dt)²`; the scan match has the fixed variances of
    /// [`SCAN_HEADING_STD`] and [`SCAN_POSITION_STD`]. So on a keyframe log (seconds between
    /// scans) the scan match fixes the heading, while at 10 Hz it barely moves an already good
    /// increment, which its own errors would otherwise make worse.
    /// It runs only when no match against a location has fixed the pose at the previous frame
    /// or within `pose_correction_period`, so that it costs nothing while those succeed.
    pub(super) fn refine_increment(
        &mut self,
        grid: &LocalGrid,
        before: Pose2,
        increment: Pose2,
        stamp: f64,
        dt: f64,
    ) {
        let Some(previous_grid) = self.previous_scan.take() else {
            return;
        };
        if self.last_match.frame.saturating_add(1) == self.frame_index
            || stamp - self.last_match.stamp <= self.config.topomap.pose_correction_period
        {
            return;
        }
        let previous_features = self.edge_matcher.features(&previous_grid);
        let alignment = match self.edge_matcher.align_with_guess(
            grid,
            &previous_grid,
            &previous_features,
            increment,
        ) {
            Ok(alignment) => alignment,
            Err(failure) => {
                tracing::trace!(
                    "frame {}: scan odometry failed: {failure:?}",
                    self.frame_index - 1
                );
                return;
            }
        };
        // A match whose walls agree no better than the odometry guess's is noise; the strict
        // (one-cell) agreement resolves the small corrections that the fitness does not.
        let at_guess = crate::matching::fitness::fitness(grid, &previous_grid, increment);
        if at_guess.strict_agreement >= alignment.strict_agreement {
            return;
        }
        let topomap = &self.config.topomap;
        let dt = dt.max(0.0);
        let heading_weight = weight(topomap.odometry_heading_std.powi(2) * dt, SCAN_HEADING_STD);
        let position_weight = weight((topomap.odometry_speed_std * dt).powi(2), SCAN_POSITION_STD);
        let scan = alignment.candidate_from_reference;
        let fused = Pose2::new(
            increment.x + position_weight * (scan.x - increment.x),
            increment.y + position_weight * (scan.y - increment.y),
            increment.theta
                + heading_weight * crate::pose::wrap_angle(scan.theta - increment.theta),
        );
        tracing::trace!(
            "frame {}: scan odometry {scan:?} fused with {increment:?} (weights {position_weight:.2}, {heading_weight:.2})",
            self.frame_index - 1,
        );
        if let Some(tracking) = &mut self.tracking
            && tracking.location_from_base == before * increment
        {
            tracking.location_from_base = before * fused;
        }
    }

    /// How far a match may move the tracked pose: the configured jump thresholds plus three
    /// standard deviations of the dead-reckoning error since the pose was last fixed, a
    /// heading random walk `σ_θ = odometry_heading_std · √t` and, from it and the speed noise,
    /// `σ_p = σ_θ · d + odometry_speed_std · t` after `t` seconds and `d` metres. Capped at
    /// [`MAX_TRACKING_JUMP`] and [`MAX_TRACKING_TURN`].
    pub(super) fn tracking_jump(&self) -> Jump {
        let base = Jump::of(&self.config.scan_matching_along_edge);
        let topomap = &self.config.topomap;
        let now = self.previous_stamp.unwrap_or(f64::NEG_INFINITY);
        let elapsed = (now - self.last_match.stamp).clamp(0.0, f64::MAX);
        let travelled = (self.odometer - self.last_match.odometer).clamp(0.0, f64::MAX);
        let heading_std = topomap.odometry_heading_std * elapsed.sqrt();
        let position_std = heading_std * travelled + topomap.odometry_speed_std * elapsed;
        let finite_or = |value: f64, cap: f64| {
            if value.is_finite() {
                value.min(cap)
            } else {
                cap
            }
        };
        Jump {
            distance: finite_or(base.distance + 3.0 * position_std, MAX_TRACKING_JUMP),
            angle: finite_or(base.angle + 3.0 * heading_std, MAX_TRACKING_TURN),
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
