//! Where a run's update time went, step by step ([`StageSeconds`]): for `eval-log`'s report.

use crate::run_log::median;
use prism_eval::run::percentile;
use prism_topomap::mapper::StageSeconds;

/// The percentile reported.
const SLOWEST: f64 = 0.99;
/// The slowest updates whose steps are averaged are one in this many (at least one): those
/// beyond [`SLOWEST`].
const SLOWEST_ONE_IN: usize = 100;

/// One step's figures over a run, milliseconds.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct StepFigures {
    /// Median over every update.
    pub median: f64,
    /// 99th percentile over every update.
    pub p99: f64,
    /// Mean over the slowest 1 % of the updates (by update time, at least one): what makes
    /// the update's p99.
    pub mean_in_slowest: f64,
}

/// Each step's [`StepFigures`], in the update's order; `update_seconds` and `stages` are
/// index-aligned (one entry per update).
pub fn stage_figures(
    update_seconds: &[f64],
    stages: &[StageSeconds],
) -> Vec<(&'static str, StepFigures)> {
    let mut by_time: Vec<usize> = (0..update_seconds.len().min(stages.len())).collect();
    by_time.sort_by(|a, b| update_seconds[*b].total_cmp(&update_seconds[*a]));
    let count = by_time.len().div_ceil(SLOWEST_ONE_IN);
    let slowest: Vec<&StageSeconds> = by_time.iter().take(count).map(|k| &stages[*k]).collect();
    let names = StageSeconds::default().steps().map(|(name, _)| name);
    names
        .iter()
        .enumerate()
        .map(|(k, name)| {
            let ms: Vec<f64> = stages.iter().map(|s| s.steps()[k].1 * 1e3).collect();
            let slow: Vec<f64> = slowest.iter().map(|s| s.steps()[k].1 * 1e3).collect();
            let figures = StepFigures {
                median: median(&ms),
                p99: percentile(&ms, SLOWEST),
                mean_in_slowest: mean(&slow),
            };
            (*name, figures)
        })
        .collect()
}

fn mean(values: &[f64]) -> f64 {
    if values.is_empty() {
        return 0.0;
    }
    values.iter().sum::<f64>() / values.len() as f64
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_slowest_updates_show_the_step_that_makes_them_slow() {
        // 99 quick updates in the stay test, one slow one that created a location.
        let mut update_seconds = vec![0.002; 99];
        let mut stages = vec![
            StageSeconds {
                stay: 0.002,
                ..Default::default()
            };
            99
        ];
        update_seconds.push(0.012);
        stages.push(StageSeconds {
            stay: 0.004,
            new_location: 0.008,
            ..Default::default()
        });
        let figures = stage_figures(&update_seconds, &stages);
        let of = |name: &str| figures.iter().find(|(n, _)| *n == name).unwrap().1;
        assert_eq!(of("stay").median, 2.0);
        assert_eq!(of("new_location").median, 0.0);
        assert_eq!(of("new_location").mean_in_slowest, 8.0);
        assert_eq!(of("stay").mean_in_slowest, 4.0);
        assert_eq!(of("grid").p99, 0.0);
        assert_eq!(figures.len(), 7);
    }
}
