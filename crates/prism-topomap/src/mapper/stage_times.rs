//! Where an update's time goes: the wall time of each step of [`Mapper::update`], the four
//! stages of Sec. IV-A and what comes before them, without the localization (a job run in
//! the update, or the wait for the worker thread's result).
//!
//! A step's time is `t_step − Δl`, with `t_step` its wall time and `Δl` the localization
//! time that the update's report subtracts and that accrued during the step (the worker's
//! result collected there, or a relocalization run there). So the steps add up to the
//! update's time less what lies between them (keeping the frame, building the report).

use super::*;

/// Seconds each step of one update took, localization excluded (module doc). A step that did
/// not run took 0.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct StageSeconds {
    /// The frame's grid (ray casting, Sec. IV-C) and its place descriptor.
    pub grid: f64,
    /// Scan odometry at the start of the update (a put-off one runs in the stay test).
    pub scan_odometry: f64,
    /// Preparing the localization job (retrieval, the candidates' inputs).
    pub localization_request: f64,
    /// Stage 1, the stay test: the match against the current location, a put-off scan
    /// odometry, the relocalization in the current location.
    pub stay: f64,
    /// Stage 2, moving along an edge: the matches against the current location's neighbours.
    pub along_edge: f64,
    /// Stage 3, switching to a localized location: gates, second opinions, loop closures.
    pub switch: f64,
    /// Stage 4, a new location (fusion, the odometry link's matches, the localized links),
    /// dead reckoning outside every location in localization mode, or placing the robot.
    pub new_location: f64,
}

impl StageSeconds {
    /// Each step's name (the field's) and time, in the update's order.
    pub fn steps(&self) -> [(&'static str, f64); 7] {
        [
            ("grid", self.grid),
            ("scan_odometry", self.scan_odometry),
            ("localization_request", self.localization_request),
            ("stay", self.stay),
            ("along_edge", self.along_edge),
            ("switch", self.switch),
            ("new_location", self.new_location),
        ]
    }

    /// The steps' times added up.
    pub fn total(&self) -> f64 {
        self.steps().iter().map(|(_, seconds)| seconds).sum()
    }
}

/// The field of one step in a [`StageSeconds`].
pub(super) type Step = fn(&mut StageSeconds) -> &mut f64;

impl Mapper {
    /// Runs `run` and adds its time, less the localization time that accrued meanwhile, to
    /// the field `step` of this update's [`StageSeconds`].
    pub(super) fn timed<R>(&mut self, step: Step, run: impl FnOnce(&mut Self) -> R) -> R {
        let started = Instant::now();
        let localization_before = self.localization_time_in_update();
        let result = run(self);
        let localization = self.localization_time_in_update() - localization_before;
        let seconds = (started.elapsed().as_secs_f64() - localization).max(0.0);
        *step(&mut self.stage_seconds) += seconds;
        result
    }

    /// Localization time that this update's report subtracts, so far ([`Self::report`]):
    /// the worker's result waited for, and a job run in the update or else a relocalization
    /// run in it.
    fn localization_time_in_update(&self) -> f64 {
        let in_update = self.localized_in_update.or(self.relocalized_here);
        self.collected.as_ref().map_or(0.0, |c| c.waited) + in_update.unwrap_or(0.0)
    }
}
