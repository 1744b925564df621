//! CARMEN log reader: raw `.clf` logs and (gzipped) corrected logs.
//!
//! One message per line, whitespace-separated:
//! `FLASER n r_1 … r_n x y theta odom_x odom_y odom_theta ipc_timestamp hostname logger_timestamp`,
//! `ODOM x y theta tv rv accel ipc_timestamp hostname logger_timestamp`, `PARAM name value …`.
//! The scan spans 180° from −90°: 1° or 0.5° steps for n = 180 or 360, 180°/(n − 1) for
//! n = 181 or 361. Readings at or above the laser's maximum mean "no return".
//!
//! In a *corrected* log the FLASER pose is the SLAM-corrected pose (a reference for
//! evaluation, not odometry); in a *raw* log it is the robot's odometry. The reader keeps the
//! pose as is and the caller decides what it means ([`LogKind`]).
//!
//! Bad lines (garbage, a wrong count, non-finite poses) are skipped and counted; a log cut
//! mid-line or mid-gzip-stream keeps the messages before the cut and says so. Ranges that
//! read NaN or inf are kept: the grid treats them as "no return".

use flate2::read::MultiGzDecoder;
use prism_topomap::clock::{Clock, ClockConfig};
use prism_topomap::odometry_noise::OdometryNoiser;
use prism_topomap::{Frame, LaserScan, Pose2, RangeData};
use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufRead, BufReader, Read};
use std::path::{Path, PathBuf};
use thiserror::Error;

/// Laser maximum when the log has no `robot_front_laser_max` parameter, metres.
const DEFAULT_LASER_MAX: f32 = 80.0;
/// The two bytes that open every gzip stream.
const GZIP_MAGIC: [u8; 2] = [0x1f, 0x8b];
/// At most this many skipped lines are logged one by one.
const LOGGED_SKIPS: usize = 5;

/// Errors reading a CARMEN log.
#[derive(Debug, Error)]
pub enum CarmenError {
    /// The file could not be opened or read from the start.
    #[error("cannot read {path}: {error}")]
    Io {
        /// The log path.
        path: PathBuf,
        /// The underlying error (in the message, not chained, so that it shows once).
        error: std::io::Error,
    },
    /// The file holds no usable FLASER message.
    #[error(
        "{path} holds no usable FLASER message ({lines} lines read, {skipped} skipped): not a CARMEN laser log?"
    )]
    NoScans {
        /// The log path.
        path: PathBuf,
        /// Lines read.
        lines: usize,
        /// Lines skipped as malformed.
        skipped: usize,
    },
}

/// What the FLASER pose of a log means.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LogKind {
    /// The pose is a corrected reference trajectory (e.g. `*-corrected.log.gz`).
    Corrected,
    /// The pose is raw odometry (`.clf`).
    Raw,
}

impl LogKind {
    /// Guesses from the file name: names containing "corrected" are corrected logs.
    pub fn from_path(path: &Path) -> LogKind {
        let name = path
            .file_name()
            .map(|n| n.to_string_lossy().to_lowercase())
            .unwrap_or_default();
        if name.contains("corrected") {
            LogKind::Corrected
        } else {
            LogKind::Raw
        }
    }
}

/// One FLASER message.
#[derive(Clone, Debug)]
pub struct CarmenScan {
    /// `ipc_timestamp`, seconds.
    pub stamp: f64,
    /// Ranges, metres, beam order from −90° to +90°.
    pub ranges: Vec<f32>,
    /// Angle of the first beam, radians.
    pub angle_min: f64,
    /// Angle between beams, radians.
    pub angle_increment: f64,
    /// The FLASER pose (`x y theta`): corrected reference or raw odometry, see [`LogKind`].
    pub pose: Pose2,
}

/// A parsed log.
#[derive(Clone, Debug)]
pub struct CarmenLog {
    /// FLASER messages in file order.
    pub scans: Vec<CarmenScan>,
    /// `PARAM` name → value.
    pub params: BTreeMap<String, String>,
    /// Readings at or above this are "no return", metres.
    pub laser_max: f32,
    /// Malformed lines skipped.
    pub skipped_lines: usize,
    /// Set when the file ended abruptly (cut gzip stream or I/O error); what was read before
    /// the cut is kept.
    pub truncated: Option<String>,
}

impl CarmenLog {
    /// Reads a log, gzipped or not (detected from the content, not the name).
    pub fn read(path: &Path) -> Result<Self, CarmenError> {
        let file = File::open(path).map_err(|error| CarmenError::Io {
            path: path.to_path_buf(),
            error,
        })?;
        Self::read_from(file, path)
    }

    /// Reads a log held in memory, gzipped or not; `name` names it in errors and warnings.
    pub fn from_bytes(bytes: &[u8], name: &Path) -> Result<Self, CarmenError> {
        Self::read_from(bytes, name)
    }

    fn read_from(source: impl Read, path: &Path) -> Result<Self, CarmenError> {
        let mut source = BufReader::new(source);
        let head = source.fill_buf().map_err(|error| CarmenError::Io {
            path: path.to_path_buf(),
            error,
        })?;
        let reader: Box<dyn BufRead> = if head.starts_with(&GZIP_MAGIC) {
            Box::new(BufReader::new(MultiGzDecoder::new(source)))
        } else {
            Box::new(source)
        };
        let log = Self::parse(reader);
        if log.scans.is_empty() {
            return Err(CarmenError::NoScans {
                path: path.to_path_buf(),
                lines: log.lines_read,
                skipped: log.log.skipped_lines,
            });
        }
        if let Some(reason) = &log.log.truncated {
            tracing::warn!(
                "{}: log ends abruptly ({reason}); using the {} scans before the cut",
                path.display(),
                log.log.scans.len()
            );
        }
        if log.log.skipped_lines > 0 {
            tracing::warn!(
                "{}: skipped {} malformed lines",
                path.display(),
                log.log.skipped_lines
            );
        }
        Ok(log.log)
    }

    /// Parses log text from any reader.
    pub fn parse_reader(reader: impl BufRead) -> Self {
        Self::parse(reader).log
    }

    fn parse(reader: impl BufRead) -> Parsed {
        let mut log = CarmenLog {
            scans: Vec::new(),
            params: BTreeMap::new(),
            laser_max: DEFAULT_LASER_MAX,
            skipped_lines: 0,
            truncated: None,
        };
        let mut lines_read = 0;
        let mut bytes = Vec::new();
        let mut reader = reader;
        loop {
            bytes.clear();
            match reader.read_until(b'\n', &mut bytes) {
                Ok(0) => break,
                Ok(_) => {}
                Err(error) => {
                    log.truncated = Some(error.to_string());
                    break;
                }
            }
            lines_read += 1;
            let line = String::from_utf8_lossy(&bytes);
            let complete = line.ends_with('\n');
            let mut tokens = line.split_whitespace();
            let Some(kind) = tokens.next() else {
                continue;
            };
            let parsed = match kind {
                "FLASER" => parse_flaser(tokens).map(|scan| log.scans.push(scan)),
                "PARAM" => {
                    if let (Some(name), Some(value)) = (tokens.next(), tokens.next()) {
                        log.params.insert(name.to_string(), value.to_string());
                    }
                    Some(())
                }
                // Comments and message types the mapper does not use (ODOM, NEFF, RLASER, …).
                _ => Some(()),
            };
            if parsed.is_none() {
                if !complete {
                    log.truncated = Some(format!("last line {lines_read} is cut short"));
                    break;
                }
                log.skipped_lines += 1;
                if log.skipped_lines <= LOGGED_SKIPS {
                    tracing::warn!("line {lines_read}: malformed {kind} message skipped");
                }
            }
        }
        if let Some(max) = log
            .params
            .get("robot_front_laser_max")
            .and_then(|v| v.parse::<f32>().ok())
            && max.is_finite()
            && max > 0.0
        {
            log.laser_max = max;
        }
        Parsed { log, lines_read }
    }
}

impl CarmenLog {
    /// The log as mapper frames. For a corrected log the FLASER pose becomes `truth` and the
    /// odometry is synthesized from its increments by `noiser`; for a raw log the FLASER pose
    /// is the odometry and there is no truth (the noiser is not used). Stamps go through a
    /// [`Clock`] first (all-zero, backward or absurd stamps are replaced by the motion's time),
    /// so that the noise model and the mapper share one time base.
    pub fn frames(
        &self,
        kind: LogKind,
        noiser: &mut OdometryNoiser,
        clock: &ClockConfig,
    ) -> Vec<Frame> {
        let mut clock = Clock::new(clock.clone(), "log");
        let mut previous_pose: Option<Pose2> = None;
        let frames: Vec<Frame> = self
            .scans
            .iter()
            .map(|scan| {
                let step = previous_pose.map_or(Pose2::IDENTITY, |p| p.between(&scan.pose));
                previous_pose = Some(scan.pose);
                let stamp = clock.tick(scan.stamp, step);
                let (odom_from_base, truth) = match kind {
                    LogKind::Corrected => (noiser.next(stamp, scan.pose), Some(scan.pose)),
                    LogKind::Raw => (scan.pose, None),
                };
                Frame {
                    stamp,
                    odom_from_base,
                    range: RangeData::Scan(LaserScan {
                        angle_min: scan.angle_min,
                        angle_increment: scan.angle_increment,
                        ranges: scan.ranges.clone(),
                        range_max: self.laser_max,
                        base_from_laser: Pose2::IDENTITY,
                    }),
                    images: Vec::new(),
                    truth,
                }
            })
            .collect();
        let defects = clock.defects();
        if defects.total() > 0 {
            tracing::info!(
                "log stamps: {} of {} steps replaced by the motion's time ({defects})",
                defects.total(),
                frames.len().saturating_sub(1)
            );
        }
        frames
    }
}

struct Parsed {
    log: CarmenLog,
    lines_read: usize,
}

impl std::ops::Deref for Parsed {
    type Target = CarmenLog;
    fn deref(&self) -> &CarmenLog {
        &self.log
    }
}

fn parse_flaser<'a>(mut tokens: impl Iterator<Item = &'a str>) -> Option<CarmenScan> {
    let count: usize = tokens.next()?.parse().ok()?;
    if count == 0 || count > 10_000 {
        return None;
    }
    let mut ranges = Vec::with_capacity(count);
    for _ in 0..count {
        ranges.push(tokens.next()?.parse::<f32>().ok()?);
    }
    let mut number = || tokens.next().and_then(|t| t.parse::<f64>().ok());
    let (x, y, theta) = (number()?, number()?, number()?);
    let _odometry = (number()?, number()?, number()?);
    let stamp = number()?;
    let pose = Pose2::new(x, y, theta);
    if !pose.is_finite() || !stamp.is_finite() {
        return None;
    }
    let field_of_view = std::f64::consts::PI;
    let angle_increment = if count % 2 == 1 {
        field_of_view / (count - 1) as f64
    } else {
        field_of_view / count as f64
    };
    Some(CarmenScan {
        stamp,
        ranges,
        angle_min: -field_of_view / 2.0,
        angle_increment,
        pose,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn flaser(n: usize, stamp: f64) -> String {
        let ranges = vec!["2.5"; n].join(" ");
        format!("FLASER {n} {ranges} 1.0 2.0 0.5 1.0 2.0 0.5 {stamp} host {stamp}\n")
    }

    #[test]
    fn parses_scans_and_params() {
        let text = format!(
            "# comment\nPARAM robot_front_laser_max 50.0 0 host 0\n{}ODOM 0 0 0 0 0 0 1 h 1\n{}",
            flaser(180, 1.0),
            flaser(181, 2.0)
        );
        let log = CarmenLog::parse_reader(text.as_bytes());
        assert_eq!(log.scans.len(), 2);
        assert_eq!(log.laser_max, 50.0);
        assert!((log.scans[0].angle_increment - 1f64.to_radians()).abs() < 1e-12);
        assert!((log.scans[1].angle_increment - 1f64.to_radians()).abs() < 1e-12);
        assert_eq!(log.scans[1].pose, Pose2::new(1.0, 2.0, 0.5));
        assert_eq!(log.skipped_lines, 0);
    }

    #[test]
    fn garbage_and_nan_are_handled() {
        let text = format!(
            "FLASER 3 1.0 banana 2.0 0 0 0 0 0 0 1 h 1\nFLASER 99999999999 1\n%%%%\nFLASER 2 nan inf 0 0 0 0 0 0 3 h 3\n{}",
            flaser(180, 4.0)
        );
        let log = CarmenLog::parse_reader(text.as_bytes());
        assert_eq!(log.skipped_lines, 2);
        assert_eq!(log.scans.len(), 2);
        assert!(log.scans[0].ranges[0].is_nan());
    }

    #[test]
    fn truncated_last_line_is_reported() {
        let full = flaser(180, 1.0) + &flaser(180, 2.0);
        let cut = &full[..full.len() - 40];
        let log = CarmenLog::parse_reader(cut.as_bytes());
        assert_eq!(log.scans.len(), 1);
        assert!(log.truncated.is_some());
    }

    #[test]
    fn non_log_is_a_clear_error() {
        let dir = std::env::temp_dir().join(format!("prism-io-test-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("not-a-log.txt");
        std::fs::write(&path, "hello world\n").unwrap();
        let error = CarmenLog::read(&path).unwrap_err().to_string();
        assert!(error.contains("no usable FLASER"), "{error}");
        assert!(CarmenLog::read(&dir.join("missing.log")).is_err());
    }
}
