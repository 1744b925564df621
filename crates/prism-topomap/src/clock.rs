//! The mapper's clock: the frames' stamps where they are usable, the robot's motion where not.
//!
//! Every period, age and drift model of the mapper is in seconds (localization every
//! `localization_period`, the heading random walk `σ·√t` of the drift gate, the paper's
//! per-second odometry noise, Sec. V-C), so a log whose stamps are all zero, go backwards or
//! jump by hours would switch them off or blow them up. [`Clock::tick`] advances the time by
//! the stamp step when it is usable and otherwise by the time the motion of the step takes at
//! a nominal pace:
//!
//! `Δt = Δstamp`  if `0 < Δstamp ≤ max_stamp_gap`,
//! `Δt = max(‖Δp‖ / nominal_speed, |Δθ| / nominal_turn_rate)`  otherwise,
//!
//! where `Δp`, `Δθ` are the step's odometry increment. A step with no motion and no stamp
//! advance (a robot standing still, logged twice) is not a defect: no time is needed. The
//! first defect is reported once (`warn`), with the rule that replaces it; [`Clock::defects`]
//! counts them all. The log reader runs the same clock before synthesizing odometry noise,
//! so the noise model and the mapper's gates see one time base.

use crate::pose::Pose2;
use serde::{Deserialize, Serialize};

/// How time is recovered where stamps are unusable.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ClockConfig {
    /// Speed at which a step's travelled distance stands in for its time, metres per second:
    /// a typical indoor robot's mean speed over a log, stops included.
    pub nominal_speed: f64,
    /// Turn rate at which a step's rotation stands in for its time, radians per second.
    pub nominal_turn_rate: f64,
    /// A stamp step longer than this is taken as a broken clock rather than a pause, seconds.
    pub max_stamp_gap: f64,
}

impl Default for ClockConfig {
    fn default() -> Self {
        Self {
            nominal_speed: 0.3,
            nominal_turn_rate: 0.5,
            max_stamp_gap: 600.0,
        }
    }
}

/// Stamp steps that [`Clock::tick`] replaced, by kind.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct StampDefects {
    /// Steps whose stamp did not advance while the robot moved.
    pub not_advancing: u64,
    /// Steps whose stamp went backwards.
    pub backwards: u64,
    /// Steps whose stamp jumped by more than `max_stamp_gap`.
    pub gaps: u64,
    /// Steps with a NaN or infinite stamp.
    pub non_finite: u64,
}

impl StampDefects {
    /// All replaced steps.
    pub fn total(&self) -> u64 {
        self.not_advancing + self.backwards + self.gaps + self.non_finite
    }
}

impl std::fmt::Display for StampDefects {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} not advancing, {} backwards, {} jumps, {} not finite",
            self.not_advancing, self.backwards, self.gaps, self.non_finite
        )
    }
}

/// A monotonic clock over frame stamps (see the module doc).
#[derive(Clone, Debug)]
pub struct Clock {
    config: ClockConfig,
    /// The last stamp read, finite.
    previous_stamp: Option<f64>,
    time: Option<f64>,
    defects: StampDefects,
    /// Where the log is, for the one report: "log", "mapper".
    reporter: &'static str,
}

impl Clock {
    /// A clock that reports its first defect as coming from `reporter`.
    pub fn new(config: ClockConfig, reporter: &'static str) -> Self {
        Self {
            config,
            previous_stamp: None,
            time: None,
            defects: StampDefects::default(),
            reporter,
        }
    }

    /// The time of the frame with `stamp`, odometry having moved by `increment` since the
    /// previous frame (ignored for the first).
    pub fn tick(&mut self, stamp: f64, increment: Pose2) -> f64 {
        let Some(time) = self.time else {
            let start = if stamp.is_finite() { stamp } else { 0.0 };
            self.previous_stamp = Some(start);
            self.time = Some(start);
            return start;
        };
        let motion = self.motion_seconds(increment);
        let step = match self.previous_stamp {
            Some(previous) if stamp.is_finite() => stamp - previous,
            _ => f64::NAN,
        };
        let defect = if !step.is_finite() {
            Some(&mut self.defects.non_finite)
        } else if step < 0.0 {
            Some(&mut self.defects.backwards)
        } else if step == 0.0 && motion > 0.0 {
            Some(&mut self.defects.not_advancing)
        } else if step > self.config.max_stamp_gap {
            Some(&mut self.defects.gaps)
        } else {
            None
        };
        let step = match defect {
            Some(count) => {
                *count += 1;
                if self.defects.total() == 1 {
                    tracing::warn!(
                        "{}: unusable stamp step ({step:.3} s); where stamps do not advance, go \
                         backwards or jump by more than {} s, time is taken from the motion at \
                         {} m/s and {} rad/s (reported once)",
                        self.reporter,
                        self.config.max_stamp_gap,
                        self.config.nominal_speed,
                        self.config.nominal_turn_rate
                    );
                }
                motion
            }
            None => step,
        };
        if stamp.is_finite() {
            self.previous_stamp = Some(stamp);
        }
        // A corrupt pose ~10³⁰⁸ m away would take the time past what an f64 holds: the time
        // then stays where it is.
        let now = Some(time + step).filter(|t| t.is_finite()).unwrap_or(time);
        self.time = Some(now);
        now
    }

    /// The steps replaced so far.
    pub fn defects(&self) -> StampDefects {
        self.defects
    }

    /// The current time, if a frame was read.
    pub fn now(&self) -> Option<f64> {
        self.time
    }

    /// Seconds that `increment` takes at the nominal speed and turn rate.
    fn motion_seconds(&self, increment: Pose2) -> f64 {
        let per = |amount: f64, rate: f64| {
            if rate > 0.0 && amount.is_finite() {
                amount / rate
            } else {
                0.0
            }
        };
        per(increment.translation_norm(), self.config.nominal_speed)
            .max(per(increment.theta.abs(), self.config.nominal_turn_rate))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn forward(metres: f64) -> Pose2 {
        Pose2::new(metres, 0.0, 0.0)
    }

    #[test]
    fn usable_stamps_are_kept() {
        let mut clock = Clock::new(ClockConfig::default(), "test");
        let times: Vec<f64> = [(10.0, 0.0), (10.5, 0.2), (11.5, 0.0), (311.5, 0.1)]
            .iter()
            .map(|&(stamp, metres)| clock.tick(stamp, forward(metres)))
            .collect();
        assert_eq!(times, vec![10.0, 10.5, 11.5, 311.5]);
        assert_eq!(clock.defects().total(), 0);
    }

    #[test]
    fn a_step_beyond_what_a_float_holds_keeps_the_time_finite() {
        let mut clock = Clock::new(ClockConfig::default(), "test");
        clock.tick(0.0, Pose2::IDENTITY);
        // 10³⁰⁸ m at 0.3 m/s is more seconds than an f64 holds.
        assert_eq!(clock.tick(0.0, forward(1e308)), 0.0);
        assert_eq!(clock.tick(0.0, forward(0.3)), 1.0);
    }

    #[test]
    fn constant_stamps_advance_with_the_motion() {
        let config = ClockConfig::default();
        let mut clock = Clock::new(config.clone(), "test");
        clock.tick(0.0, Pose2::IDENTITY);
        let after_walk = clock.tick(0.0, forward(0.6));
        assert!((after_walk - 0.6 / config.nominal_speed).abs() < 1e-12);
        // A turn on the spot takes the turn's time.
        let after_turn = clock.tick(0.0, Pose2::new(0.0, 0.0, 1.0));
        assert!((after_turn - after_walk - 1.0 / config.nominal_turn_rate).abs() < 1e-12);
        // Standing still with a repeated stamp needs no time and is no defect.
        assert_eq!(clock.tick(0.0, Pose2::IDENTITY), after_turn);
        assert_eq!(clock.defects().not_advancing, 2);
        assert_eq!(clock.defects().total(), 2);
    }

    #[test]
    fn backwards_jumps_and_nan_are_replaced_and_time_never_decreases() {
        let config = ClockConfig::default();
        let mut clock = Clock::new(config.clone(), "test");
        let steps = [
            (100.0, 0.0),
            (101.0, 0.3),
            (99.0, 0.3),
            (f64::NAN, 0.3),
            (100.0, 0.3),
            (1.0e9, 0.3),
            (1.0e9 + 1.0, 0.3),
        ];
        let mut previous = f64::NEG_INFINITY;
        for (stamp, metres) in steps {
            let now = clock.tick(stamp, forward(metres));
            assert!(now.is_finite() && now >= previous, "{now} after {previous}");
            previous = now;
        }
        let defects = clock.defects();
        assert_eq!(
            (defects.backwards, defects.non_finite, defects.gaps),
            (1, 1, 1)
        );
        // 100 → 101 usable; 99, NaN, 1e9: one motion step each; 100 (after 99) and the last
        // step are usable again.
        let motion = 0.3 / config.nominal_speed;
        assert!((previous - (101.0 + 3.0 * motion + 1.0 + 1.0)).abs() < 1e-9);
    }
}
