//! The dead-reckoning error model: one model for every gate that allows for odometry drift.
//!
//! The odometry heading error random-walks by `σ_h = odometry_heading_std` per √s and the
//! speed is off by up to `σ_v = odometry_speed_std` m/s (the paper's noise model, Sec. V-C;
//! raise both for worse odometry). After `t` seconds and `d` metres of odometry:
//!
//! - heading: `σ_θ = σ_h · √t`;
//! - a straight run ends `σ_lat = σ_θ · d / √3` off sideways (one sigma: the heading error
//!   grows along the run, and its integral over a run at constant speed gives the `1/√3`);
//! - a bound on the end point of any run: `σ_p = σ_θ · d + σ_v · t` (the whole run turned by
//!   the final heading error, plus the speed error).
//!
//! A loop closure may lie `drift_offset + σ_lat` from the odometry prediction
//! ([`drift_tolerance`]): a slow robot drifts more per metre than a fast one. A match of the
//! tracked pose may move it by three standard deviations of the bound (`odometry.rs`).

use crate::config::TopoMapConfig;
use crate::uncertainty::Covariance;

/// What odometry has run since a reference moment (a location's creation, the last match).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Drift {
    /// Distance travelled by odometry, metres.
    pub travelled: f64,
    /// Time elapsed, seconds.
    pub elapsed: f64,
}

/// One standard deviation of the dead-reckoning error after a [`Drift`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Spread {
    /// Heading, radians: `σ_h · √t`.
    pub heading: f64,
    /// End-point bound, metres: `σ_θ · d + σ_v · t`.
    pub position: f64,
    /// Sideways end error of a straight run, metres: `σ_θ · d / √3`.
    pub lateral: f64,
}

/// The spread of the dead-reckoning error after `since`. Negative or NaN distances and
/// times count as none; infinite ones give infinite (or NaN) spreads, which callers cap.
pub fn spread(since: Drift, config: &TopoMapConfig) -> Spread {
    let positive = |value: f64| if value > 0.0 { value } else { 0.0 };
    let (elapsed, travelled) = (positive(since.elapsed), positive(since.travelled));
    let heading = config.odometry_heading_std * elapsed.sqrt();
    Spread {
        heading,
        position: heading * travelled + config.odometry_speed_std * elapsed,
        lateral: heading * travelled / 3f64.sqrt(),
    }
}

/// The covariance of the dead-reckoning error after `since`: the end-point bound `σ_p` in
/// every direction and the heading spread `σ_θ` ([`spread`]), independent (a bound: the
/// correlation of heading and sideways error is left out). Non-finite spreads count as none.
pub fn covariance(since: Drift, config: &TopoMapConfig) -> Covariance {
    let spread = spread(since, config);
    let finite = |x: f64| if x.is_finite() { x } else { 0.0 };
    Covariance::isotropic(finite(spread.position), finite(spread.heading))
}

/// How far a loop closure may lie from the odometry prediction, metres:
/// `drift_offset + σ_lat` ([`spread`]). A non-finite distance or time counts as none.
pub fn drift_tolerance(since: Drift, config: &TopoMapConfig) -> f64 {
    let finite = |x: f64| if x.is_finite() { x } else { 0.0 };
    let since = Drift {
        travelled: finite(since.travelled),
        elapsed: finite(since.elapsed),
    };
    config.drift_offset + spread(since, config).lateral
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spread_follows_the_heading_random_walk() {
        let config = TopoMapConfig::default();
        let one = spread(
            Drift {
                travelled: 10.0,
                elapsed: 4.0,
            },
            &config,
        );
        let heading = config.odometry_heading_std * 2.0;
        assert!((one.heading - heading).abs() < 1e-12);
        assert!((one.lateral - heading * 10.0 / 3f64.sqrt()).abs() < 1e-12);
        assert!((one.position - (heading * 10.0 + config.odometry_speed_std * 4.0)).abs() < 1e-12);
        // Four times the time, twice the heading spread.
        let later = spread(
            Drift {
                travelled: 10.0,
                elapsed: 16.0,
            },
            &config,
        );
        assert!((later.heading - 2.0 * one.heading).abs() < 1e-12);
        let none = spread(
            Drift {
                travelled: -1.0,
                elapsed: f64::NAN,
            },
            &config,
        );
        assert_eq!((none.heading, none.position, none.lateral), (0.0, 0.0, 0.0));
    }
}
