//! Running the mapper over a CARMEN log, a run folder or a ROS bag, with a progress bar and
//! per-frame timings.

use crate::metrics::FrameRecord;
use anyhow::{Context, Result};
use indicatif::{ProgressBar, ProgressStyle};
use prism_io::{BagOptions, BagRun, CarmenLog, LogKind};
use prism_topomap::clock::ClockConfig;
use prism_topomap::mapper::StageSeconds;
use prism_topomap::odometry_noise::{NoiseLevel, OdometryNoiser};
use prism_topomap::{Frame, Mapper, Pose2};
use std::borrow::{Borrow, Cow};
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

/// Where the frames of a run come from.
pub enum FrameSource {
    /// A log read into memory (2D scans are small).
    Log(Vec<Frame>),
    /// A run folder whose clouds are read one frame at a time.
    Folder(prism_io::KittiRun),
    /// A ROS bag streamed from its file, one scan at a time.
    Bag(BagRun, ClockConfig),
}

/// A log or run folder ready to be fed to the mapper.
pub struct LoadedLog {
    /// The frames.
    pub source: FrameSource,
}

impl LoadedLog {
    /// Number of frames (listed frames, for a folder).
    pub fn len(&self) -> usize {
        match &self.source {
            FrameSource::Log(frames) => frames.len(),
            FrameSource::Folder(run) => run.len(),
            FrameSource::Bag(bag, _) => bag.len(),
        }
    }

    /// Whether there is no frame.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The frames in order: borrowed from memory for a log, read one at a time for a folder.
    pub fn frames(&self) -> Box<dyn Iterator<Item = Cow<'_, Frame>> + '_> {
        match &self.source {
            FrameSource::Log(frames) => Box::new(frames.iter().map(Cow::Borrowed)),
            FrameSource::Folder(run) => Box::new(run.frames().map(Cow::Owned)),
            FrameSource::Bag(bag, clock) => Box::new(bag.frames(clock).map(Cow::Owned)),
        }
    }

    /// The frames held in memory (none for a folder or a bag): what [`crate::picture`] draws.
    pub fn in_memory(&self) -> &[Frame] {
        match &self.source {
            FrameSource::Log(frames) => frames,
            FrameSource::Folder(_) | FrameSource::Bag(..) => &[],
        }
    }

    /// Whether the frames carry reference poses (a corrected log, a run folder with
    /// `poses.txt`, a bag read with a reference topic), which `eval-log` needs.
    pub fn has_reference(&self) -> bool {
        match &self.source {
            FrameSource::Log(frames) => frames.iter().all(|f| f.truth.is_some()),
            FrameSource::Folder(run) => run.truth().is_some(),
            FrameSource::Bag(bag, _) => bag.has_reference(),
        }
    }
}

/// Reads a log, or opens a run folder written by `sim`, with the topics of a bag detected.
pub fn load(path: &Path, source: OdometrySource, clock: &ClockConfig) -> Result<LoadedLog> {
    load_input(path, source, &BagOptions::default(), clock)
}

/// Reads a CARMEN log, or opens a run folder written by `sim` or a ROS bag (`.bag`, `.mcap`,
/// a ROS 2 bag folder). Run folders and bags carry their own odometry, so `source` is not used
/// for them; `bag` chooses a bag's topics and frames. `clock` repairs unusable stamps.
pub fn load_input(
    path: &Path,
    source: OdometrySource,
    bag: &BagOptions,
    clock: &ClockConfig,
) -> Result<LoadedLog> {
    if !path.exists() {
        anyhow::bail!("{} does not exist", path.display());
    }
    if prism_io::bag::is_bag(path) {
        let run = BagRun::open(path, bag)?;
        return Ok(LoadedLog {
            source: FrameSource::Bag(run, clock.clone()),
        });
    }
    if prism_io::kitti::is_run_folder(path) {
        let run = prism_io::KittiRun::open(path)
            .with_context(|| format!("reading run folder {}", path.display()))?;
        return Ok(LoadedLog {
            source: FrameSource::Folder(run),
        });
    }
    let log = CarmenLog::read(path).with_context(|| format!("reading log {}", path.display()))?;
    let mut noiser = OdometryNoiser::new(source.noise, source.seed);
    let frames = log.frames(source.kind, &mut noiser, clock);
    Ok(LoadedLog {
        source: FrameSource::Log(frames),
    })
}

/// Per-frame results and timings of a run.
#[derive(Default)]
pub struct RunRecord {
    /// One record per frame.
    pub frames: Vec<FrameRecord>,
    /// Update times without localization, seconds.
    pub update_seconds: Vec<f64>,
    /// Whole `Mapper::update` calls, localization (or waiting for its thread) included,
    /// seconds: the time a frame takes.
    pub frame_seconds: Vec<f64>,
    /// Localization times, seconds.
    pub localization_seconds: Vec<f64>,
    /// Localization latencies, request to result, seconds.
    pub localization_latency_seconds: Vec<f64>,
    /// Where each update's time went, one entry per entry of `update_seconds`.
    pub stage_seconds: Vec<StageSeconds>,
    /// The reference pose of every frame, when the input has one.
    pub truth: Vec<Option<Pose2>>,
}

impl RunRecord {
    /// Reference poses index-aligned with `frames`, when every frame has one.
    pub fn reference(&self) -> Option<Vec<Pose2>> {
        self.truth.iter().copied().collect()
    }
}

/// Feeds every frame to the mapper; `on_frame` runs after each update (autosave, …).
/// `len` sizes the progress bar.
pub fn run<F: Borrow<Frame>>(
    mapper: &mut Mapper,
    frames: impl Iterator<Item = F>,
    len: usize,
    progress: bool,
    mut on_frame: impl FnMut(&Mapper, &Frame) -> Result<()>,
) -> Result<RunRecord> {
    let bar = frame_bar(len, progress);
    let mut record = RunRecord::default();
    for frame in frames {
        let frame = frame.borrow();
        record.truth.push(frame.truth);
        let started = std::time::Instant::now();
        let update = mapper.update(frame);
        record.frame_seconds.push(started.elapsed().as_secs_f64());
        match update {
            Ok(report) => {
                record.update_seconds.push(report.update_seconds);
                record.stage_seconds.push(report.stage_seconds);
                if let Some(seconds) = report.localization_seconds {
                    record.localization_seconds.push(seconds);
                }
                if let Some(seconds) = report.localization_latency_seconds {
                    record.localization_latency_seconds.push(seconds);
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

/// A progress bar over `len` frames (hidden when `show` is false).
pub fn frame_bar(len: usize, show: bool) -> ProgressBar {
    let bar = if show {
        ProgressBar::new(len as u64)
    } else {
        ProgressBar::hidden()
    };
    bar.set_style(
        ProgressStyle::with_template(
            "{spinner} [{elapsed_precise}] {bar:40} {pos}/{len} frames {msg}",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    bar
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
