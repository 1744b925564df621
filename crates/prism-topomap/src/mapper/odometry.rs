//! Dead reckoning between frames: odometry increments and scan odometry.

use super::drift::{self, Drift};
use super::*;
use crate::config::TopoMapConfig;

/// Standard deviation of a scan-to-scan match's heading, radians: a round value just above
/// the mean absolute error of such matches against a log's reference poses.
const SCAN_HEADING_STD: f64 = 0.01;
/// Standard deviation of a scan-to-scan match's position, metres: a round value of the
/// order of the mean error of such matches against a log's reference poses.
const SCAN_POSITION_STD: f64 = 0.03;

/// Largest correction of the tracked pose by one match, metres and radians.
const MAX_TRACKING_JUMP: f64 = 1.5;
const MAX_TRACKING_TURN: f64 = 0.35;

/// A scan odometry step put off until this frame's match against a location has failed.
pub(super) struct DeferredIncrement {
    previous_grid: Arc<LocalGrid>,
    /// The tracked pose before the increment.
    before: Pose2,
    /// The wheel odometry increment.
    increment: Pose2,
    /// Seconds of the increment.
    dt: f64,
}

/// How far a scan-to-scan match lies from the odometry increment it refines, as the squared
/// Mahalanobis distance under the sum of the step's dead-reckoning covariance
/// (`drift::covariance` over the step's travel and `dt`) and the match's own
/// ([`SCAN_POSITION_STD`], [`SCAN_HEADING_STD`]): the innovation of the fusion that
/// [`Mapper::refine_increment`] makes. A match beyond the 99 % bound is an outlier for the
/// model that weights it (a 180° scan turning in place can slide by several degrees), not a
/// better increment.
fn scan_odometry_innovation(
    increment: Pose2,
    alignment: &Alignment,
    dt: f64,
    topomap: &TopoMapConfig,
) -> f64 {
    let step = Drift {
        travelled: increment.translation_norm(),
        elapsed: dt,
    };
    let predicted = UncertainPose::new(increment, drift::covariance(step, topomap));
    let scan = UncertainPose::new(
        alignment.candidate_from_reference,
        Covariance::isotropic(SCAN_POSITION_STD, SCAN_HEADING_STD),
    );
    predicted.disagreement(&scan)
}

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

/// The odometry increment moved toward the scan match by the measurement weights:
/// `x + w_p (x_s − x)`, `y + w_p (y_s − y)`, `θ + w_θ wrap(θ_s − θ)` (the Kalman update of
/// a position and a heading treated as independent).
fn blend(increment: Pose2, scan: Pose2, position_weight: f64, heading_weight: f64) -> Pose2 {
    Pose2::new(
        increment.x + position_weight * (scan.x - increment.x),
        increment.y + position_weight * (scan.y - increment.y),
        increment.theta + heading_weight * crate::pose::wrap_angle(scan.theta - increment.theta),
    )
}

/// `base` widened by three standard deviations of the dead-reckoning error after `elapsed`
/// seconds and `travelled` metres (the end-point bound of [`drift::spread`]). Capped at
/// [`MAX_TRACKING_JUMP`] and [`MAX_TRACKING_TURN`]; negative or non-finite inputs give `base`
/// or the caps, never NaN.
fn drift_jump(base: Jump, topomap: &TopoMapConfig, elapsed: f64, travelled: f64) -> Jump {
    let spread = drift::spread(Drift { travelled, elapsed }, topomap);
    let (heading_std, position_std) = (spread.heading, spread.position);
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
    ///
    /// Within `pose_correction_period` of a match against a location it does not run: the
    /// pose is fresh. Right after a frame that a match fixed it is put off
    /// ([`DeferredIncrement`]): this frame's own match will most likely fix the pose, and only
    /// if none does ([`Self::run_deferred_scan_odometry`]) is the increment refined. On a
    /// keyframe log the increment after a matched frame carries seconds of heading drift: if
    /// that frame's match then fails and the increment is not refined, its heading error
    /// stays in the tracked pose and grows into the odometry link of the next location.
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
        if stamp - self.last_match.stamp <= self.config.topomap.pose_correction_period {
            return;
        }
        if self.last_match.frame.saturating_add(1) == self.frame_index {
            self.deferred_scan_odometry = Some(DeferredIncrement {
                previous_grid,
                before,
                increment,
                dt,
            });
            return;
        }
        self.apply_scan_odometry(grid, &previous_grid, before, increment, dt);
    }

    /// With the localization thread, starts computing this frame's scan corner features
    /// there, for the next frame's scan odometry ([`ScanMatcher::shared_features`]: whichever
    /// thread asks first computes them, the other waits), when that will run at the next
    /// frame's start: no match fixed the pose at this frame. A frame's features are a function
    /// of its grid alone, so the next frame's match is the same wherever they were computed.
    pub(super) fn prepare_scan_odometry(&self) {
        let (Some(pool), Some(scan)) = (&self.localization_pool, &self.previous_scan) else {
            return;
        };
        if self.last_match.frame == self.frame_index {
            return;
        }
        let (matcher, scan) = (self.edge_matcher.clone(), scan.clone());
        pool.spawn(move || {
            matcher.shared_features(&scan);
        });
    }

    /// Runs the scan odometry put off by [`Self::refine_increment`], unless a match has fixed
    /// the pose at this frame since.
    pub(super) fn run_deferred_scan_odometry(&mut self, grid: &LocalGrid) {
        let Some(deferred) = self.deferred_scan_odometry.take() else {
            return;
        };
        if self.last_match.frame == self.frame_index {
            return;
        }
        self.apply_scan_odometry(
            grid,
            &deferred.previous_grid,
            deferred.before,
            deferred.increment,
            deferred.dt,
        );
    }

    /// Matches `grid` against the previous scan along `increment` and fuses the two
    /// estimates of the increment (see [`Self::refine_increment`]); the tracked pose takes
    /// the fused increment if it is still `before · increment`. The match may move the
    /// increment by the jump thresholds widened by the drift of `dt` seconds
    /// ([`drift_jump`]): a fixed angle threshold would reject as jumps the genuine corrections
    /// of steps of several seconds, whose heading drift can exceed it.
    fn apply_scan_odometry(
        &mut self,
        grid: &LocalGrid,
        previous_grid: &LocalGrid,
        before: Pose2,
        increment: Pose2,
        dt: f64,
    ) {
        let prealigned = Prealigned::new(grid, increment);
        let Some(alignment) = self.scan_odometry_match(grid, previous_grid, &prealigned, dt) else {
            return;
        };
        let topomap = &self.config.topomap;
        let dt = dt.max(0.0);
        let innovation = scan_odometry_innovation(increment, &alignment, dt, topomap);
        if !within_chi_square_99(innovation) {
            tracing::trace!(
                "frame {}: scan odometry {:?} refused: the increment {increment:?} does not predict it (χ² {innovation:.1})",
                self.frame_index - 1,
                alignment.candidate_from_reference,
            );
            return;
        }
        let heading_weight = weight(topomap.odometry_heading_std.powi(2) * dt, SCAN_HEADING_STD);
        let position_weight = weight((topomap.odometry_speed_std * dt).powi(2), SCAN_POSITION_STD);
        // Where the odometry increment is the more precise estimate (a short step), a match
        // whose walls agree no better than the increment's is noise; the strict (one-cell)
        // agreement resolves the small corrections that the fitness does not. Where the
        // match is the more precise one (seconds of heading drift), that test says nothing:
        // the strict agreement saturates (it can be perfect at an increment several degrees
        // off), and on a keyframe log most of the matches it would refuse are closer to the
        // truth than the increment, while at a high scan rate few are.
        let at_guess = prealigned.fitness(previous_grid);
        if heading_weight <= 0.5 && at_guess.strict_agreement >= alignment.strict_agreement {
            tracing::trace!(
                "frame {}: scan odometry kept the odometry increment {increment:?} (strict agreement {:.3}, score {:.3}) over {:?} ({:.3}, {:.3})",
                self.frame_index - 1,
                at_guess.strict_agreement,
                at_guess.score,
                alignment.candidate_from_reference,
                alignment.strict_agreement,
                alignment.score
            );
            return;
        }
        let scan = alignment.candidate_from_reference;
        let fused = blend(increment, scan, position_weight, heading_weight);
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

    /// The match of `grid` against the previous scan for scan odometry: along the increment
    /// within the jump thresholds widened by the step's drift ([`drift_jump`]), or, when that
    /// fails, by global matching ([`Self::global_scan_odometry`]).
    fn scan_odometry_match(
        &self,
        grid: &LocalGrid,
        previous_grid: &LocalGrid,
        prealigned: &Prealigned,
        dt: f64,
    ) -> Option<Alignment> {
        let increment = prealigned.guess;
        let previous_features = self.edge_matcher.shared_features(previous_grid);
        let jump = drift_jump(
            Jump::of(&self.config.scan_matching_along_edge),
            &self.config.topomap,
            dt,
            increment.translation_norm(),
        );
        match self.edge_matcher.align_prealigned(
            grid,
            prealigned,
            previous_grid,
            &previous_features,
            jump,
        ) {
            Ok(alignment) => Some(alignment),
            Err(failure) => {
                let global = self.global_scan_odometry(grid, previous_grid, increment, dt);
                tracing::trace!(
                    "frame {}: scan odometry along the increment failed: {failure:?}; global match {}",
                    self.frame_index - 1,
                    if global.is_some() { "found" } else { "failed" }
                );
                global
            }
        }
    }

    /// Scan odometry by global (ORB, rotation-invariant) matching, for a step whose heading
    /// may have drifted beyond what matching along the increment recovers (its corner
    /// features are gated around the guess): after a pause of minutes a keyframe log's
    /// increment can be tens of degrees off. The match is searched within three standard
    /// deviations of the step's position drift and must turn the increment by at most three
    /// standard deviations of its heading drift, the same model as [`drift_jump`] but not
    /// capped: the region is what the model allows, however large. `None` when the step is
    /// short enough for the along-increment match to have been trusted alone.
    fn global_scan_odometry(
        &self,
        grid: &LocalGrid,
        previous_grid: &LocalGrid,
        increment: Pose2,
        dt: f64,
    ) -> Option<Alignment> {
        let base = Jump::of(&self.config.scan_matching_along_edge);
        let spread = drift::spread(
            Drift {
                travelled: increment.translation_norm(),
                elapsed: dt,
            },
            &self.config.topomap,
        );
        if 3.0 * spread.heading <= base.angle {
            return None;
        }
        let region = crate::matching::PoseRegion {
            center: increment,
            radius: base.distance + 3.0 * spread.position,
        };
        let grid_features = self.global_matcher.shared_features(grid);
        let previous_features = self.global_matcher.shared_features(previous_grid);
        let alignment = self
            .global_matcher
            .align_features_in(
                grid,
                &grid_features,
                previous_grid,
                &previous_features,
                Some(region),
            )
            .ok()?;
        let turn = alignment.candidate_from_reference.angle_to(&increment);
        (turn <= base.angle + 3.0 * spread.heading).then_some(alignment)
    }

    /// True when the tracked pose may have drifted beyond what a match along it can correct:
    /// the configured jump thresholds widened by three standard deviations of the tracked
    /// covariance exceed the caps of [`drift_jump`] ([`MAX_TRACKING_JUMP`],
    /// [`MAX_TRACKING_TURN`]). A non-finite covariance is beyond reach.
    pub(super) fn beyond_tracking_reach(&self) -> bool {
        let base = Jump::of(&self.config.scan_matching_along_edge);
        let covariance = self.tracked_covariance();
        let distance = base.distance + 3.0 * covariance.position_std_max();
        let angle = base.angle + 3.0 * covariance.heading_std();
        !(distance <= MAX_TRACKING_JUMP && angle <= MAX_TRACKING_TURN)
    }

    /// The spread of the dead-reckoning error since the tracked pose was last fixed by a
    /// match ([`drift::spread`]), uncapped.
    pub(super) fn tracking_spread(&self) -> drift::Spread {
        drift::spread(self.drift_since_match(), &self.config.topomap)
    }

    /// How far a match may move the tracked pose: the configured jump thresholds widened by
    /// the dead-reckoning error since the pose was last fixed ([`drift_jump`]).
    pub(super) fn tracking_jump(&self) -> Jump {
        let since = self.drift_since_match();
        drift_jump(
            Jump::of(&self.config.scan_matching_along_edge),
            &self.config.topomap,
            since.elapsed,
            since.travelled,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::uncertainty::CHI_SQUARE_3_99;

    #[test]
    fn scan_odometry_that_the_increment_cannot_explain_is_an_outlier() {
        let topomap = TopoMapConfig::default();
        let alignment = |theta: f64| Alignment {
            candidate_from_reference: Pose2::new(0.0, 0.0, theta),
            score: 0.8,
            iou: 0.5,
            inliers: 10,
            strict_agreement: 0.9,
            ambiguity: 0.0,
            constraint: 0.5,
            covariance: Covariance::isotropic(0.03, 0.01),
        };
        // A turn in place over 0.8 s between two scans of a real log: the odometry says
        // 0.339 rad, a match near the truth 0.36, a match that slid 0.19.
        let increment = Pose2::new(0.0, 0.0, 0.339);
        let near = scan_odometry_innovation(increment, &alignment(0.36), 0.8, &topomap);
        let slid = scan_odometry_innovation(increment, &alignment(0.19), 0.8, &topomap);
        assert!(near < CHI_SQUARE_3_99, "{near}");
        assert!(slid > CHI_SQUARE_3_99, "{slid}");
        // After a pause of two minutes the same match is well within what the odometry allows.
        let after_pause = scan_odometry_innovation(increment, &alignment(0.19), 120.0, &topomap);
        assert!(after_pause < CHI_SQUARE_3_99, "{after_pause}");
    }

    fn base() -> Jump {
        Jump {
            distance: 0.5,
            angle: 0.1,
        }
    }

    #[test]
    fn drift_jump_widens_with_the_heading_random_walk() {
        let topomap = TopoMapConfig::default();
        assert_eq!(drift_jump(base(), &topomap, 0.0, 0.0), base());
        // A 5 s keyframe step of 0.3 m: 3 σ_θ = 3 · 0.025 · √5 ≈ 0.168 rad on top of 0.1.
        let step = drift_jump(base(), &topomap, 5.0, 0.3);
        let heading_std = topomap.odometry_heading_std * 5.0_f64.sqrt();
        assert!((step.angle - (0.1 + 3.0 * heading_std)).abs() < 1e-12);
        let position_std = heading_std * 0.3 + topomap.odometry_speed_std * 5.0;
        assert!((step.distance - (0.5 + 3.0 * position_std)).abs() < 1e-12);
        // A quarter of the time, half the heading spread.
        let shorter = drift_jump(base(), &topomap, 1.25, 0.0);
        assert!((shorter.angle - 0.1 - 0.5 * 3.0 * heading_std).abs() < 1e-12);
    }

    #[test]
    fn drift_jump_is_capped_and_never_nan() {
        let topomap = TopoMapConfig::default();
        let far = drift_jump(base(), &topomap, 1e6, 1e6);
        assert_eq!(
            (far.distance, far.angle),
            (MAX_TRACKING_JUMP, MAX_TRACKING_TURN)
        );
        let odd = drift_jump(base(), &topomap, f64::NAN, -3.0);
        assert_eq!(odd, base());
        let infinite = drift_jump(base(), &topomap, f64::INFINITY, 0.0);
        assert_eq!(infinite.angle, MAX_TRACKING_TURN);
    }
}
