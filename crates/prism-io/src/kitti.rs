//! KITTI-style run folders, written by `prism-topomap sim` and read back by `map` and
//! `localize`:
//!
//! ```text
//! run/
//!   times.txt          one stamp per frame, seconds
//!   odometry.txt       odom_from_base per frame, KITTI pose format (12 numbers: a 3×4 [R|t])
//!   poses.txt          world_from_base per frame (ground truth), same format; optional
//!   velodyne/NNNNNN.bin  the frame's points, float32 x y z intensity, robot frame
//! ```
//!
//! Planar poses are written as a rotation about z. A 2D laser scan is stored as its points at
//! z = 0. A `.bin` whose length is not a multiple of 16 bytes, or a missing one, is skipped
//! with a warning; malformed pose or stamp lines are errors that name the file and line.

use prism_topomap::{Frame, PointCloud, Pose2, RangeData};
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use thiserror::Error;

/// Why a run folder could not be read or written.
#[derive(Debug, Error)]
pub enum KittiError {
    /// A file could not be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// A line is malformed.
    #[error("{path}:{line}: {reason}")]
    Malformed {
        /// The file.
        path: PathBuf,
        /// 1-based line number.
        line: usize,
        /// What is wrong.
        reason: String,
    },
    /// The files disagree on the number of frames.
    #[error("{0}")]
    Inconsistent(String),
}

fn io_error(path: impl Into<PathBuf>) -> impl FnOnce(std::io::Error) -> KittiError {
    let path = path.into();
    move |source| KittiError::Io { path, source }
}

/// Whether `path` looks like a run folder (a directory with `times.txt`).
pub fn is_run_folder(path: &Path) -> bool {
    path.is_dir() && path.join("times.txt").is_file()
}

/// Writes frames into a run folder, one at a time.
pub struct KittiWriter {
    root: PathBuf,
    times: BufWriter<std::fs::File>,
    odometry: BufWriter<std::fs::File>,
    poses: BufWriter<std::fs::File>,
    count: usize,
}

impl KittiWriter {
    /// Creates the folder (and `velodyne/`) and the text files.
    pub fn create(root: &Path) -> Result<Self, KittiError> {
        let clouds = root.join("velodyne");
        std::fs::create_dir_all(&clouds).map_err(io_error(&clouds))?;
        let open = |name: &str| -> Result<BufWriter<std::fs::File>, KittiError> {
            let path = root.join(name);
            std::fs::File::create(&path)
                .map(BufWriter::new)
                .map_err(io_error(&path))
        };
        Ok(Self {
            root: root.to_path_buf(),
            times: open("times.txt")?,
            odometry: open("odometry.txt")?,
            poses: open("poses.txt")?,
            count: 0,
        })
    }

    /// Appends one frame (its truth goes to `poses.txt`, identity when absent).
    pub fn write(&mut self, frame: &Frame) -> Result<(), KittiError> {
        let points = frame_points(&frame.range);
        let mut bytes = Vec::with_capacity(points.len() * 16);
        for p in &points {
            for value in [p[0], p[1], p[2], 0.0f32] {
                bytes.extend_from_slice(&value.to_le_bytes());
            }
        }
        let path = self
            .root
            .join("velodyne")
            .join(format!("{:06}.bin", self.count));
        std::fs::write(&path, bytes).map_err(io_error(&path))?;
        let text_error = |name: &str| io_error(self.root.join(name));
        writeln!(self.times, "{:.6}", frame.stamp).map_err(text_error("times.txt"))?;
        writeln!(self.odometry, "{}", pose_line(frame.odom_from_base))
            .map_err(text_error("odometry.txt"))?;
        writeln!(
            self.poses,
            "{}",
            pose_line(frame.truth.unwrap_or(Pose2::IDENTITY))
        )
        .map_err(text_error("poses.txt"))?;
        self.count += 1;
        Ok(())
    }

    /// Flushes the text files; returns the number of frames written.
    pub fn finish(mut self) -> Result<usize, KittiError> {
        for (writer, name) in [
            (&mut self.times, "times.txt"),
            (&mut self.odometry, "odometry.txt"),
            (&mut self.poses, "poses.txt"),
        ] {
            writer.flush().map_err(io_error(self.root.join(name)))?;
        }
        Ok(self.count)
    }
}

/// The points of a frame: a cloud as is, a scan as its returns at z = 0.
fn frame_points(range: &RangeData) -> Vec<[f32; 3]> {
    match range {
        RangeData::Cloud(cloud) => cloud.points.clone(),
        RangeData::Scan(scan) => (0..scan.ranges.len())
            .filter(|&k| {
                let r = scan.ranges[k];
                r.is_finite() && r > 0.0 && r < scan.range_max
            })
            .map(|k| {
                let range = f64::from(scan.ranges[k]);
                let point = scan.base_from_laser.transform_point([
                    range * scan.beam_angle(k).cos(),
                    range * scan.beam_angle(k).sin(),
                ]);
                [point[0] as f32, point[1] as f32, 0.0]
            })
            .collect(),
    }
}

/// A planar pose as a KITTI line: `r00 r01 r02 tx r10 r11 r12 ty r20 r21 r22 tz`.
fn pose_line(pose: Pose2) -> String {
    let (sin, cos) = pose.theta.sin_cos();
    format!(
        "{cos:.9} {:.9} 0 {:.6} {sin:.9} {cos:.9} 0 {:.6} 0 0 1 0",
        -sin, pose.x, pose.y
    )
}

fn parse_pose(text: &str) -> Result<Pose2, String> {
    let values: Vec<f64> = text
        .split_whitespace()
        .map(|v| {
            v.parse::<f64>()
                .map_err(|_| format!("{v:?} is not a number"))
        })
        .collect::<Result<_, _>>()?;
    if values.len() != 12 {
        return Err(format!("expected 12 numbers, found {}", values.len()));
    }
    let pose = Pose2::new(values[3], values[7], values[4].atan2(values[0]));
    if !pose.is_finite() {
        return Err("non-finite pose".into());
    }
    Ok(pose)
}

fn read_lines<T>(
    path: &Path,
    parse: impl Fn(&str) -> Result<T, String>,
) -> Result<Vec<T>, KittiError> {
    let text = std::fs::read_to_string(path).map_err(io_error(path))?;
    text.lines()
        .enumerate()
        .filter(|(_, line)| !line.trim().is_empty())
        .map(|(k, line)| {
            parse(line).map_err(|reason| KittiError::Malformed {
                path: path.to_path_buf(),
                line: k + 1,
                reason,
            })
        })
        .collect()
}

/// A run folder opened for reading: stamps and poses are read at once, clouds one frame at
/// a time as [`KittiRun::frames`] is iterated (a run of thousands of depth-camera clouds does
/// not fit in memory at once).
pub struct KittiRun {
    root: PathBuf,
    stamps: Vec<f64>,
    odometry: Vec<Pose2>,
    truth: Option<Vec<Pose2>>,
}

impl KittiRun {
    /// Opens a run folder. Odometry comes from `odometry.txt` (or `poses.txt` when there is
    /// no odometry file), truth from `poses.txt` when present.
    pub fn open(root: &Path) -> Result<Self, KittiError> {
        let stamps = read_lines(&root.join("times.txt"), |line| {
            let stamp: f64 = line
                .trim()
                .parse()
                .map_err(|_| format!("{line:?} is not a stamp"))?;
            if stamp.is_finite() {
                Ok(stamp)
            } else {
                Err("non-finite stamp".into())
            }
        })?;
        let poses_path = root.join("poses.txt");
        let truth = poses_path
            .is_file()
            .then(|| read_lines(&poses_path, parse_pose))
            .transpose()?;
        let odometry_path = root.join("odometry.txt");
        let odometry = if odometry_path.is_file() {
            read_lines(&odometry_path, parse_pose)?
        } else {
            truth.clone().ok_or_else(|| {
                KittiError::Inconsistent(format!(
                    "{}: neither odometry.txt nor poses.txt",
                    root.display()
                ))
            })?
        };
        if odometry.len() != stamps.len() || truth.as_ref().is_some_and(|t| t.len() != stamps.len())
        {
            return Err(KittiError::Inconsistent(format!(
                "{}: {} stamps, {} odometry poses, {} reference poses",
                root.display(),
                stamps.len(),
                odometry.len(),
                truth.as_ref().map_or(0, Vec::len)
            )));
        }
        Ok(Self {
            root: root.to_path_buf(),
            stamps,
            odometry,
            truth,
        })
    }

    /// Number of frames listed in `times.txt`.
    pub fn len(&self) -> usize {
        self.stamps.len()
    }

    /// Whether the run lists no frame.
    pub fn is_empty(&self) -> bool {
        self.stamps.is_empty()
    }

    /// The reference pose of every listed frame, when the run has `poses.txt`.
    pub fn truth(&self) -> Option<&[Pose2]> {
        self.truth.as_deref()
    }

    /// Frame `index`, or `None` (after a warning) when its cloud is missing or truncated.
    pub fn frame(&self, index: usize) -> Option<Frame> {
        let path = self.root.join("velodyne").join(format!("{index:06}.bin"));
        let bytes = match std::fs::read(&path) {
            Ok(bytes) if bytes.len() % 16 == 0 => bytes,
            Ok(bytes) => {
                tracing::warn!(
                    "{}: {} bytes is not a whole number of points; frame skipped",
                    path.display(),
                    bytes.len()
                );
                return None;
            }
            Err(error) => {
                tracing::warn!("{}: {error}; frame skipped", path.display());
                return None;
            }
        };
        let points = bytes
            .chunks_exact(16)
            .map(|c| {
                let value = |k: usize| {
                    f32::from_le_bytes([c[4 * k], c[4 * k + 1], c[4 * k + 2], c[4 * k + 3]])
                };
                [value(0), value(1), value(2)]
            })
            .collect();
        Some(Frame {
            stamp: *self.stamps.get(index)?,
            odom_from_base: self.odometry[index],
            range: RangeData::Cloud(PointCloud { points }),
            images: Vec::new(),
            truth: self.truth.as_ref().map(|t| t[index]),
        })
    }

    /// The frames in order, read lazily; unreadable ones are skipped with a warning.
    pub fn frames(&self) -> impl Iterator<Item = Frame> + '_ {
        (0..self.len()).filter_map(|index| self.frame(index))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_run_round_trips_and_damage_is_reported() {
        let root = std::env::temp_dir().join(format!("prism-kitti-{}", std::process::id()));
        let mut writer = KittiWriter::create(&root).unwrap();
        for k in 0..3 {
            writer
                .write(&Frame {
                    stamp: k as f64 * 0.1,
                    odom_from_base: Pose2::new(k as f64, 0.5, 0.3 * k as f64),
                    range: RangeData::Cloud(PointCloud {
                        points: vec![[1.0, 2.0, 0.5]; k + 1],
                    }),
                    images: Vec::new(),
                    truth: Some(Pose2::new(0.0, k as f64, -0.2)),
                })
                .unwrap();
        }
        assert_eq!(writer.finish().unwrap(), 3);
        let run = KittiRun::open(&root).unwrap();
        let frames: Vec<Frame> = run.frames().collect();
        assert_eq!(frames.len(), 3);
        let last = &frames[2];
        assert!(last.odom_from_base.distance_to(&Pose2::new(2.0, 0.5, 0.6)) < 1e-6);
        assert!((last.odom_from_base.theta - 0.6).abs() < 1e-6);
        assert!((last.truth.unwrap().theta + 0.2).abs() < 1e-6);
        let RangeData::Cloud(cloud) = &last.range else {
            panic!()
        };
        assert_eq!(cloud.points, vec![[1.0, 2.0, 0.5]; 3]);

        // A truncated cloud is skipped, a bad pose line is an error naming its line.
        std::fs::write(root.join("velodyne/000001.bin"), [0u8; 10]).unwrap();
        assert_eq!(KittiRun::open(&root).unwrap().frames().count(), 2);
        std::fs::write(
            root.join("odometry.txt"),
            "1 0 0 0 0 1 0 0 0 0 1 0\nnan x\n1 0 0 0 0 1 0 0 0 0 1 0\n",
        )
        .unwrap();
        let error = KittiRun::open(&root).err().unwrap().to_string();
        assert!(error.contains("odometry.txt:2"), "{error}");
        std::fs::remove_dir_all(&root).ok();
    }
}
