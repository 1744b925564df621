//! Running the mapper over a CARMEN log, with a progress bar and per-frame timings.

use crate::metrics::FrameRecord;
use anyhow::{Context, Result};
use indicatif::{ProgressBar, ProgressStyle};
use prism_io::{CarmenLog, LogKind};
use prism_topomap::odometry_noise::{NoiseLevel, OdometryNoiser};
use prism_topomap::{Frame, Mapper, Pose2};
use std::path::Path;

/// Which odometry to feed the mapper.
#[derive(Clone, Copy, Debug)]
pub struct OdometrySource {
    /// How to read the log's poses.
    pub kind: LogKind,
    /// Noise level for synthesized odometry (corrected logs).
    pub noise: NoiseLevel,
    /// Seed of the noise.
    pub seed: u64,
}

/// A log turned into frames.
pub struct LoadedLog {
    /// Frames in log order.
    pub frames: Vec<Frame>,
    /// Reference poses (corrected logs only), index-aligned with `frames`.
    pub reference: Option<Vec<Pose2>>,
}

/// Reads a log and builds its frames.
pub fn load(path: &Path, source: OdometrySource) -> Result<LoadedLog> {
    let log = CarmenLog::read(path).with_context(|| format!("reading log {}", path.display()))?;
    let mut noiser = OdometryNoiser::new(source.noise, source.seed);
    let frames = log.frames(source.kind, &mut noiser);
    let reference =
        (source.kind == LogKind::Corrected).then(|| log.scans.iter().map(|s| s.pose).collect());
    Ok(LoadedLog { frames, reference })
}

/// Per-frame results and timings of a run.
#[derive(Default)]
pub struct RunRecord {
    /// One record per frame.
    pub frames: Vec<FrameRecord>,
    /// Update times without localization, seconds.
    pub update_seconds: Vec<f64>,
    /// Localization times, seconds.
    pub localization_seconds: Vec<f64>,
}

/// Feeds every frame to the mapper; `on_frame` runs after each update (autosave, …).
pub fn run(
    mapper: &mut Mapper,
    frames: &[Frame],
    progress: bool,
    mut on_frame: impl FnMut(&Mapper, &Frame) -> Result<()>,
) -> Result<RunRecord> {
    let bar = if progress {
        ProgressBar::new(frames.len() as u64)
    } else {
        ProgressBar::hidden()
    };
    bar.set_style(
        ProgressStyle::with_template(
            "{spinner} [{elapsed_precise}] {bar:40} {pos}/{len} frames {msg}",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let mut record = RunRecord::default();
    for frame in frames {
        match mapper.update(frame) {
            Ok(report) => {
                record.update_seconds.push(report.update_seconds);
                if let Some(seconds) = report.localization_seconds {
                    record.localization_seconds.push(seconds);
                }
                record.frames.push(FrameRecord {
                    stamp: frame.stamp,
                    location: report.location,
                    location_from_base: report.location_from_base,
                });
            }
            Err(error) => {
                tracing::warn!("{error}; frame skipped");
                let (location, location_from_base) = mapper
                    .current()
                    .map_or((None, Pose2::IDENTITY), |(l, p)| (Some(l), p));
                record.frames.push(FrameRecord {
                    stamp: frame.stamp,
                    location,
                    location_from_base,
                });
            }
        }
        on_frame(mapper, frame)?;
        bar.inc(1);
        if record.frames.len().is_multiple_of(50) {
            bar.set_message(format!(
                "{} locations, {} loops",
                mapper.map().len(),
                mapper.stats().loop_closures
            ));
        }
    }
    bar.finish_and_clear();
    Ok(record)
}

/// Median of a sample (0 when empty).
pub fn median(values: &[f64]) -> f64 {
    if values.is_empty() {
        return 0.0;
    }
    let mut sorted = values.to_vec();
    sorted.sort_by(f64::total_cmp);
    let middle = sorted.len() / 2;
    if sorted.len().is_multiple_of(2) {
        (sorted[middle - 1] + sorted[middle]) / 2.0
    } else {
        sorted[middle]
    }
}

/// Peak resident set size of this process, MB (Linux `VmHWM`; 0 elsewhere).
pub fn peak_rss_mb() -> f64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|status| {
            status
                .lines()
                .find(|line| line.starts_with("VmHWM:"))
                .and_then(|line| {
                    line.split_whitespace()
                        .nth(1)
                        .and_then(|kb| kb.parse::<f64>().ok())
                })
        })
        .map_or(0.0, |kb| kb / 1024.0)
}
