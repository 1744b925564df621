//! ROS bags as mapper input: ROS 2 bags in MCAP (a `.mcap` file, or a bag folder with
//! `metadata.yaml`) and ROS 1 `.bag` files.
//!
//! Reading takes two passes over the file, each streaming it one chunk at a time:
//! 1. [`BagRun::open`] lists the topics and keeps the small messages: odometry
//!    (`nav_msgs/Odometry`, or `/tf` when there is none), `/tf_static` and the optional
//!    reference topic. It then picks the scan topic (`sensor_msgs/LaserScan`, else
//!    `sensor_msgs/PointCloud2`) and the odometry source, or says clearly why it cannot.
//! 2. [`BagRun::frames`] reads the scans again and makes one [`Frame`] per scan, with the
//!    odometry interpolated at the scan's stamp and the range data in the base frame.

mod compression;
pub mod images;
pub mod mcap_read;
pub mod mcap_write;
pub mod messages;
pub mod ros1;
pub mod ros2_write;
pub mod trajectory;
pub mod wire;

use messages::{LaserScanMsg, PointCloudMsg, StampedTransform, Transform3};
use prism_topomap::clock::{Clock, ClockConfig};
use prism_topomap::{CameraImage, Frame, LaserScan, PointCloud, Pose2, RangeData};
use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufReader;
use std::path::{Path, PathBuf};
use thiserror::Error;
use trajectory::{StaticTree, Trajectory};
use wire::Wire;

/// Odometry is used up to this far beyond its first or last sample, nanoseconds.
const ODOMETRY_TOLERANCE_NS: i64 = 200_000_000;
/// An image is attached to a scan up to this far from the scan's stamp, nanoseconds.
const IMAGE_TOLERANCE_NS: i64 = 500_000_000;
/// Base frames tried, in order, when neither the odometry nor the options name one.
const BASE_FRAMES: [&str; 3] = ["base_link", "base_footprint", "base"];

/// What a message's type is to the reader.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MessageKind {
    /// `sensor_msgs/LaserScan`.
    LaserScan,
    /// `sensor_msgs/PointCloud2`.
    PointCloud2,
    /// `nav_msgs/Odometry`.
    Odometry,
    /// `geometry_msgs/PoseStamped`.
    PoseStamped,
    /// `tf2_msgs/TFMessage` (ROS 1: also `tf/tfMessage`).
    Tf,
    /// `sensor_msgs/Image`.
    Image,
    /// `sensor_msgs/CompressedImage`.
    CompressedImage,
    /// Anything else (read past).
    Other,
}

impl MessageKind {
    /// The kind of a type name, ROS 1 (`sensor_msgs/LaserScan`) or ROS 2
    /// (`sensor_msgs/msg/LaserScan`) spelling.
    pub fn of(type_name: &str) -> MessageKind {
        match type_name.replace("/msg/", "/").as_str() {
            "sensor_msgs/LaserScan" => MessageKind::LaserScan,
            "sensor_msgs/PointCloud2" => MessageKind::PointCloud2,
            "nav_msgs/Odometry" => MessageKind::Odometry,
            "geometry_msgs/PoseStamped" => MessageKind::PoseStamped,
            "tf2_msgs/TFMessage" | "tf/tfMessage" => MessageKind::Tf,
            "sensor_msgs/Image" => MessageKind::Image,
            "sensor_msgs/CompressedImage" => MessageKind::CompressedImage,
            _ => MessageKind::Other,
        }
    }
}

/// A topic of the bag: what a channel (MCAP) or connection (ROS 1) carries.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Connection {
    /// Topic name.
    pub topic: String,
    /// Message type as the file names it.
    pub type_name: String,
    /// The reader's kind of it.
    pub kind: MessageKind,
    /// Wire format; `None` for encodings other than ROS 1 and CDR (JSON, protobuf, …).
    pub wire: Option<Wire>,
    /// The file's name of the encoding.
    pub encoding: String,
}

impl Connection {
    fn new(topic: String, type_name: &str, wire: Option<Wire>, encoding: String) -> Self {
        Connection {
            topic,
            type_name: type_name.to_string(),
            kind: MessageKind::of(type_name),
            wire,
            encoding,
        }
    }
}

/// One step of a bag reader.
#[derive(Clone, Debug)]
pub enum BagEvent {
    /// A connection (ROS 1) or channel (MCAP) with its id.
    Connection(u32, Connection),
    /// A message of a connection.
    Message {
        /// The connection's id.
        connection: u32,
        /// Receive time, nanoseconds.
        log_time_ns: i64,
        /// The serialized message.
        data: Vec<u8>,
    },
}

/// Errors opening a bag.
#[derive(Debug, Error)]
pub enum BagError {
    /// The file could not be opened or read.
    #[error("cannot read {path}: {error}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The error.
        error: std::io::Error,
    },
    /// The file is not a bag this reader knows.
    #[error("{path}: {reason}")]
    Format {
        /// The file.
        path: PathBuf,
        /// Why.
        reason: String,
    },
    /// The bag lacks what the mapper needs, or holds it ambiguously.
    #[error("{path}: {reason}\n{contents}")]
    Contents {
        /// The file.
        path: PathBuf,
        /// What is missing or ambiguous.
        reason: String,
        /// What the bag holds: topics with types and counts, transforms.
        contents: String,
    },
}

/// Which topics and frames to use; `None` means detect.
#[derive(Clone, Debug, Default)]
pub struct BagOptions {
    /// The `LaserScan` or `PointCloud2` topic.
    pub scan_topic: Option<String>,
    /// The `Odometry` topic, or `/tf` to take odometry from transforms.
    pub odom_topic: Option<String>,
    /// The robot's base frame.
    pub base_frame: Option<String>,
    /// A topic (`Odometry` or `PoseStamped`) with the reference trajectory for evaluation.
    pub reference_topic: Option<String>,
    /// Camera topics (`Image` or `CompressedImage`) whose latest image within 0.5 s of each
    /// scan is attached to its frame, for place recognition with images; none by default.
    pub image_topics: Vec<String>,
}

/// Whether `path` is a bag: a `.bag` or `.mcap` file, a file with either magic, or a ROS 2
/// bag folder (`metadata.yaml`).
pub fn is_bag(path: &Path) -> bool {
    if path.is_dir() {
        return path.join("metadata.yaml").is_file();
    }
    let extension = path.extension().and_then(|e| e.to_str()).unwrap_or("");
    if extension.eq_ignore_ascii_case("bag") || extension.eq_ignore_ascii_case("mcap") {
        return true;
    }
    let mut head = [0u8; 13];
    let read = File::open(path)
        .and_then(|mut file| std::io::Read::read(&mut file, &mut head))
        .unwrap_or(0);
    head[..read].starts_with(&mcap_read::MAGIC) || head[..read].starts_with(ros1::MAGIC)
}

/// The files of a bag: the file itself, or the MCAP files of a ROS 2 bag folder in name order.
fn bag_files(path: &Path) -> Result<Vec<PathBuf>, BagError> {
    if !path.is_dir() {
        return Ok(vec![path.to_path_buf()]);
    }
    let io = |error| BagError::Io {
        path: path.to_path_buf(),
        error,
    };
    let mut files: Vec<PathBuf> = std::fs::read_dir(path)
        .map_err(io)?
        .filter_map(|entry| entry.ok().map(|e| e.path()))
        .collect();
    files.sort();
    let mcap: Vec<PathBuf> = files
        .iter()
        .filter(|f| f.extension().is_some_and(|e| e == "mcap"))
        .cloned()
        .collect();
    if mcap.is_empty() {
        let reason = if files
            .iter()
            .any(|f| f.extension().is_some_and(|e| e == "db3"))
        {
            "a ROS 2 bag in SQLite storage (.db3) is not read; convert it with \
             `ros2 bag convert` to the MCAP storage (the default since ROS 2 Iron)"
        } else {
            "a bag folder without .mcap files"
        };
        return Err(BagError::Format {
            path: path.to_path_buf(),
            reason: reason.into(),
        });
    }
    Ok(mcap)
}

enum FileReader {
    Mcap(mcap_read::McapReader<BufReader<File>>),
    Ros1(ros1::Ros1Reader<BufReader<File>>),
}

/// The events of every file of a bag, in order; connection ids are made unique across files.
pub struct EventStream {
    files: Vec<PathBuf>,
    next_file: usize,
    reader: Option<FileReader>,
    /// Why the last file ended early, if it did.
    pub truncated: Option<String>,
}

impl EventStream {
    /// Opens a bag (file or folder); the first file's format is checked here.
    pub fn open(path: &Path) -> Result<Self, BagError> {
        let mut stream = EventStream {
            files: bag_files(path)?,
            next_file: 0,
            reader: None,
            truncated: None,
        };
        stream.open_next()?;
        Ok(stream)
    }

    fn open_next(&mut self) -> Result<bool, BagError> {
        let Some(path) = self.files.get(self.next_file).cloned() else {
            self.reader = None;
            return Ok(false);
        };
        self.next_file += 1;
        let file = File::open(&path).map_err(|error| BagError::Io {
            path: path.clone(),
            error,
        })?;
        let mut source = BufReader::with_capacity(1 << 16, file);
        let head = std::io::BufRead::fill_buf(&mut source).map_err(|error| BagError::Io {
            path: path.clone(),
            error,
        })?;
        let format = |reason| BagError::Format {
            path: path.clone(),
            reason,
        };
        self.reader = Some(if head.starts_with(ros1::MAGIC[..9].as_ref()) {
            FileReader::Ros1(ros1::Ros1Reader::new(source).map_err(format)?)
        } else {
            FileReader::Mcap(mcap_read::McapReader::new(source).map_err(|reason| {
                format(format!(
                    "{reason}; a ROS 1 .bag or a ROS 2 MCAP bag was expected"
                ))
            })?)
        });
        Ok(true)
    }

    /// The next event; problems within a file (a cut, a corrupt chunk) are logged once each and
    /// reading goes on with what is readable.
    pub fn next_event(&mut self) -> Option<BagEvent> {
        loop {
            let event = match self.reader.as_mut()? {
                FileReader::Mcap(reader) => reader.next_event(),
                FileReader::Ros1(reader) => reader.next_event(),
            };
            let file_tag = ((self.next_file - 1) as u32) << 16;
            match event {
                Some(Ok(BagEvent::Connection(id, connection))) => {
                    return Some(BagEvent::Connection(file_tag ^ id, connection));
                }
                Some(Ok(BagEvent::Message {
                    connection,
                    log_time_ns,
                    data,
                })) => {
                    return Some(BagEvent::Message {
                        connection: file_tag ^ connection,
                        log_time_ns,
                        data,
                    });
                }
                Some(Err(reason)) => {
                    let file = self.files[self.next_file - 1].display().to_string();
                    self.truncated.get_or_insert(format!("{file}: {reason}"));
                }
                None => match self.open_next() {
                    Ok(true) => {}
                    Ok(false) => return None,
                    Err(error) => {
                        self.truncated = Some(error.to_string());
                        self.reader = None;
                        return None;
                    }
                },
            }
        }
    }
}

/// A topic and what the first pass saw of it.
#[derive(Clone, Debug)]
pub struct TopicSummary {
    /// The topic's connection.
    pub connection: Connection,
    /// Messages on it.
    pub count: usize,
}

/// What the first pass keeps.
#[derive(Default)]
struct FirstPass {
    topics: BTreeMap<String, TopicSummary>,
    ids: BTreeMap<u32, String>,
    odometry: BTreeMap<String, Vec<StampedTransform>>,
    references: Vec<StampedTransform>,
    dynamic_tf: Vec<StampedTransform>,
    static_tree: StaticTree,
    /// The frame of the first message of each scan or cloud topic.
    sensor_frames: BTreeMap<String, String>,
    undecodable: usize,
    problems: Vec<String>,
}

/// A bag opened for mapping: topics chosen, odometry and mounting resolved.
pub struct BagRun {
    path: PathBuf,
    /// Every topic of the bag.
    pub topics: Vec<TopicSummary>,
    /// The scan topic in use.
    pub scan_topic: String,
    scan_kind: MessageKind,
    /// Where odometry comes from (a topic, or `/tf` with its frames).
    pub odometry_source: String,
    /// The base frame.
    pub base_frame: String,
    image_topics: Vec<String>,
    odometry: Trajectory,
    reference: Option<Trajectory>,
    static_tree: StaticTree,
    /// Why reading stopped early, if it did (what came before is used).
    pub truncated: Option<String>,
}

impl BagRun {
    /// First pass: reads the bag's topics, odometry and transforms, and picks what to map.
    pub fn open(path: &Path, options: &BagOptions) -> Result<BagRun, BagError> {
        let mut stream = EventStream::open(path)?;
        let mut pass = FirstPass::default();
        while let Some(event) = stream.next_event() {
            pass.take(event, options);
        }
        if let Some(reason) = &stream.truncated {
            tracing::warn!("{reason}; using what was read before it");
        }
        if pass.undecodable > 0 {
            tracing::warn!(
                "{}: {} odometry or transform messages did not decode and were skipped ({})",
                path.display(),
                pass.undecodable,
                pass.problems.first().map(String::as_str).unwrap_or("")
            );
        }
        BagRun::choose(path, pass, options, stream.truncated)
    }

    fn choose(
        path: &Path,
        pass: FirstPass,
        options: &BagOptions,
        truncated: Option<String>,
    ) -> Result<BagRun, BagError> {
        let topics: Vec<TopicSummary> = pass.topics.values().cloned().collect();
        let mut contents = describe(&topics, &pass.static_tree, &pass.dynamic_tf);
        if let Some(reason) = &truncated {
            contents.push_str(&format!("\n  (reading stopped early: {reason})"));
        }
        let fail = |reason: String| BagError::Contents {
            path: path.to_path_buf(),
            reason,
            contents: contents.clone(),
        };
        let scan = choose_topic(
            &topics,
            options.scan_topic.as_deref(),
            &[MessageKind::LaserScan, MessageKind::PointCloud2],
            "scan",
            "--scan-topic",
        )
        .map_err(&fail)?;
        let (odometry, odometry_source, odometry_base) =
            choose_odometry(&pass, &topics, options).map_err(&fail)?;
        let base_frame = options
            .base_frame
            .clone()
            .or(odometry_base)
            .unwrap_or_else(|| BASE_FRAMES[0].to_string());
        let reference = options
            .reference_topic
            .as_ref()
            .map(|topic| {
                if !pass.topics.contains_key(topic) {
                    return Err(fail(format!("no reference topic {topic}")));
                }
                Ok(Trajectory::new(
                    pass.references
                        .iter()
                        .map(|m| (m.header.stamp_ns, m.transform.to_pose2()))
                        .collect(),
                ))
            })
            .transpose()?;
        if odometry.is_empty() {
            return Err(fail(format!("{odometry_source} holds no usable pose")));
        }
        if let Some(frame) = pass.sensor_frames.get(&scan.connection.topic)
            && !frame.is_empty()
            && *frame != base_frame
            && pass.static_tree.resolve(&base_frame, frame).is_none()
        {
            return Err(fail(format!(
                "no /tf_static transform from {base_frame} to {frame}, the frame of {}: the sensor's mounting is unknown (--base-frame {frame} maps in the sensor's frame)",
                scan.connection.topic
            )));
        }
        for topic in &options.image_topics {
            choose_topic(
                &topics,
                Some(topic),
                &[MessageKind::Image, MessageKind::CompressedImage],
                "camera",
                "--image-topic",
            )
            .map_err(&fail)?;
        }
        tracing::info!(
            "{}: scans from {} ({}), odometry from {odometry_source}, base frame {base_frame}",
            path.display(),
            scan.connection.topic,
            scan.connection.type_name
        );
        Ok(BagRun {
            path: path.to_path_buf(),
            scan_topic: scan.connection.topic.clone(),
            scan_kind: scan.connection.kind,
            topics,
            odometry_source,
            base_frame,
            image_topics: options.image_topics.clone(),
            odometry,
            reference,
            static_tree: pass.static_tree,
            truncated,
        })
    }

    /// Number of scans (messages on the scan topic).
    pub fn len(&self) -> usize {
        self.topics
            .iter()
            .find(|t| t.connection.topic == self.scan_topic)
            .map_or(0, |t| t.count)
    }

    /// Whether the scan topic is empty.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Whether the bag carries a reference trajectory (`reference_topic`).
    pub fn has_reference(&self) -> bool {
        self.reference.is_some()
    }

    /// Second pass: one frame per decodable scan with odometry at its stamp, streamed from the
    /// file. Scans outside the odometry's time span, or whose sensor frame has no static
    /// transform to the base, are skipped and counted in one warning at the end.
    pub fn frames(&self, clock: &ClockConfig) -> impl Iterator<Item = Frame> + '_ {
        let stream = EventStream::open(&self.path).ok();
        FrameIter {
            run: self,
            stream,
            scan_ids: Vec::new(),
            image_ids: BTreeMap::new(),
            latest_images: BTreeMap::new(),
            clock: Clock::new(clock.clone(), "bag"),
            previous: None,
            skipped: Skipped::default(),
            mounts: BTreeMap::new(),
            last_stamp_ns: 0,
        }
    }

    fn frame(
        &self,
        connection: &Connection,
        data: &[u8],
        log_time_ns: i64,
    ) -> Result<RawFrame, Skip> {
        let wire = connection.wire.ok_or(Skip::Decode)?;
        let (header, range) = match self.scan_kind {
            MessageKind::LaserScan => {
                let scan = LaserScanMsg::decode(data, wire).map_err(|_| Skip::Decode)?;
                let scan_range = LaserScan {
                    angle_min: f64::from(scan.angle_min),
                    angle_increment: f64::from(scan.angle_increment),
                    ranges: scan.ranges,
                    range_max: scan.range_max,
                    base_from_laser: Pose2::IDENTITY,
                };
                (scan.header, RangeData::Scan(scan_range))
            }
            _ => {
                let cloud = PointCloudMsg::decode(data, wire).map_err(|_| Skip::Decode)?;
                let points = cloud.points;
                (cloud.header, RangeData::Cloud(PointCloud { points }))
            }
        };
        let stamp_ns = if header.stamp_ns > 0 {
            header.stamp_ns
        } else {
            log_time_ns
        };
        let odom_from_base = self
            .odometry
            .at(stamp_ns, ODOMETRY_TOLERANCE_NS)
            .ok_or(Skip::NoOdometry)?;
        let truth = match &self.reference {
            Some(reference) => Some(
                reference
                    .at(stamp_ns, ODOMETRY_TOLERANCE_NS)
                    .ok_or(Skip::NoReference)?,
            ),
            None => None,
        };
        Ok(RawFrame {
            stamp_ns,
            sensor_frame: header.frame_id,
            odom_from_base,
            range,
            truth,
        })
    }

    fn mount(&self, sensor_frame: &str) -> Option<Transform3> {
        if sensor_frame.is_empty() || sensor_frame == self.base_frame {
            return Some(Transform3::default());
        }
        self.static_tree.resolve(&self.base_frame, sensor_frame)
    }
}

/// A scan decoded, before the mounting and the clock are applied.
struct RawFrame {
    stamp_ns: i64,
    sensor_frame: String,
    odom_from_base: Pose2,
    range: RangeData,
    truth: Option<Pose2>,
}

/// Why a scan gave no frame.
enum Skip {
    Decode,
    NoOdometry,
    NoReference,
    NoMount,
}

#[derive(Default)]
struct Skipped {
    decode: usize,
    no_odometry: usize,
    no_reference: usize,
    no_mount: Vec<String>,
    images: usize,
}

struct FrameIter<'a> {
    run: &'a BagRun,
    stream: Option<EventStream>,
    scan_ids: Vec<u32>,
    /// Camera connections: their topic and kind.
    image_ids: BTreeMap<u32, (String, MessageKind, Option<Wire>)>,
    /// The latest image of each camera topic, with its stamp.
    latest_images: BTreeMap<String, (i64, CameraImage)>,
    clock: Clock,
    previous: Option<Pose2>,
    skipped: Skipped,
    mounts: BTreeMap<String, Option<Transform3>>,
    /// The stamp of the last scan made into a frame, nanoseconds.
    last_stamp_ns: i64,
}

impl FrameIter<'_> {
    fn finish(&mut self) {
        let s = &self.skipped;
        if s.images > 0 {
            tracing::warn!(
                "{}: {} camera images did not decode",
                self.run.path.display(),
                s.images
            );
        }
        let total = s.decode + s.no_odometry + s.no_reference + s.no_mount.len();
        if total > 0 {
            tracing::warn!(
                "{}: {total} scans skipped: {} did not decode, {} outside the odometry's time span, {} outside the reference's, {} in a frame with no static transform to {}{}",
                self.run.path.display(),
                s.decode,
                s.no_odometry,
                s.no_reference,
                s.no_mount.len(),
                self.run.base_frame,
                s.no_mount
                    .first()
                    .map(|f| format!(" ({f})"))
                    .unwrap_or_default()
            );
        }
        self.skipped = Skipped::default();
    }

    fn apply_mount(&mut self, raw: RawFrame) -> Result<Frame, Skip> {
        self.last_stamp_ns = raw.stamp_ns;
        let mount = *self
            .mounts
            .entry(raw.sensor_frame.clone())
            .or_insert_with(|| self.run.mount(&raw.sensor_frame));
        let Some(base_from_sensor) = mount else {
            self.skipped.no_mount.push(raw.sensor_frame);
            return Err(Skip::NoMount);
        };
        let range = match raw.range {
            RangeData::Scan(mut scan) => {
                scan.base_from_laser = base_from_sensor.to_pose2();
                RangeData::Scan(scan)
            }
            RangeData::Cloud(cloud) => RangeData::Cloud(PointCloud {
                points: cloud
                    .points
                    .iter()
                    .map(|p| {
                        base_from_sensor
                            .transform_point(p.map(f64::from))
                            .map(|v| v as f32)
                    })
                    .collect(),
            }),
        };
        let step = self
            .previous
            .map_or(Pose2::IDENTITY, |p| p.between(&raw.odom_from_base));
        self.previous = Some(raw.odom_from_base);
        let stamp = self.clock.tick(raw.stamp_ns as f64 * 1e-9, step);
        Ok(Frame {
            stamp,
            odom_from_base: raw.odom_from_base,
            range,
            images: Vec::new(),
            truth: raw.truth,
        })
    }
}

impl Iterator for FrameIter<'_> {
    type Item = Frame;

    fn next(&mut self) -> Option<Frame> {
        loop {
            let Some(event) = self.stream.as_mut().and_then(EventStream::next_event) else {
                self.finish();
                return None;
            };
            let (id, log_time_ns, data) = match event {
                BagEvent::Connection(id, connection) => {
                    if connection.topic == self.run.scan_topic {
                        self.scan_ids.push(id);
                    }
                    if self.run.image_topics.contains(&connection.topic) {
                        let Connection {
                            topic, kind, wire, ..
                        } = connection;
                        self.image_ids.insert(id, (topic, kind, wire));
                    }
                    continue;
                }
                BagEvent::Message {
                    connection,
                    log_time_ns,
                    data,
                } => (connection, log_time_ns, data),
            };
            if let Some((topic, kind, wire)) = self.image_ids.get(&id) {
                let decoded = match (kind, wire) {
                    (MessageKind::Image, Some(wire)) => images::decode_raw(&data, *wire, topic),
                    (_, Some(wire)) => images::decode_compressed(&data, *wire, topic),
                    _ => continue,
                };
                match decoded {
                    Ok((stamp_ns, image)) => {
                        let stamp_ns = if stamp_ns > 0 { stamp_ns } else { log_time_ns };
                        self.latest_images.insert(topic.clone(), (stamp_ns, image));
                    }
                    Err(_) => self.skipped.images += 1,
                }
                continue;
            }
            if !self.scan_ids.contains(&id) {
                continue;
            }
            let connection = &self
                .run
                .topics
                .iter()
                .find(|t| t.connection.topic == self.run.scan_topic)
                .expect("the scan topic is listed")
                .connection;
            let frame = self
                .run
                .frame(connection, &data, log_time_ns)
                .and_then(|raw| self.apply_mount(raw));
            match frame {
                Ok(mut frame) => {
                    let stamp_ns = self.last_stamp_ns;
                    frame.images = self
                        .latest_images
                        .values()
                        .filter(|(t, _)| (t - stamp_ns).abs() <= IMAGE_TOLERANCE_NS)
                        .map(|(_, image)| image.clone())
                        .collect();
                    return Some(frame);
                }
                Err(Skip::Decode) => self.skipped.decode += 1,
                Err(Skip::NoOdometry) => self.skipped.no_odometry += 1,
                Err(Skip::NoReference) => self.skipped.no_reference += 1,
                Err(Skip::NoMount) => {}
            }
        }
    }
}

impl FirstPass {
    fn take(&mut self, event: BagEvent, options: &BagOptions) {
        match event {
            BagEvent::Connection(id, connection) => {
                self.ids.insert(id, connection.topic.clone());
                self.topics
                    .entry(connection.topic.clone())
                    .or_insert(TopicSummary {
                        connection,
                        count: 0,
                    });
            }
            BagEvent::Message {
                connection, data, ..
            } => {
                let Some(topic) = self.ids.get(&connection) else {
                    return;
                };
                let Some(summary) = self.topics.get_mut(topic) else {
                    return;
                };
                summary.count += 1;
                let (kind, Some(wire)) = (summary.connection.kind, summary.connection.wire) else {
                    return;
                };
                let topic = topic.clone();
                if matches!(kind, MessageKind::LaserScan | MessageKind::PointCloud2)
                    && !self.sensor_frames.contains_key(&topic)
                    && let Ok(header) = messages::Header::decode_bytes(&data, wire)
                {
                    self.sensor_frames.insert(topic.clone(), header.frame_id);
                }
                let is_reference = options.reference_topic.as_deref() == Some(topic.as_str());
                let decoded = match kind {
                    MessageKind::Odometry => {
                        StampedTransform::decode_odometry(&data, wire).map(|m| vec![m])
                    }
                    MessageKind::PoseStamped if is_reference => {
                        StampedTransform::decode_pose_stamped(&data, wire).map(|m| vec![m])
                    }
                    MessageKind::Tf => StampedTransform::decode_tf(&data, wire),
                    _ => return,
                };
                let messages = match decoded {
                    Ok(messages) => messages,
                    Err(error) => {
                        self.undecodable += 1;
                        if self.problems.len() < 3 {
                            self.problems.push(format!("{topic}: {error}"));
                        }
                        return;
                    }
                };
                match kind {
                    _ if is_reference => self.references.extend(messages),
                    MessageKind::Odometry => {
                        self.odometry.entry(topic).or_default().extend(messages)
                    }
                    MessageKind::Tf if topic.ends_with("tf_static") => {
                        for m in messages {
                            self.static_tree.insert(
                                &m.header.frame_id,
                                &m.child_frame,
                                m.transform,
                            );
                        }
                    }
                    MessageKind::Tf => self.dynamic_tf.extend(messages),
                    _ => {}
                }
            }
        }
    }
}

/// Picks the topic of one of `kinds` (in order of preference): the named one, or the only
/// one of the first kind present.
fn choose_topic<'a>(
    topics: &'a [TopicSummary],
    named: Option<&str>,
    kinds: &[MessageKind],
    what: &str,
    flag: &str,
) -> Result<&'a TopicSummary, String> {
    if let Some(name) = named {
        let topic = topics
            .iter()
            .find(|t| t.connection.topic == name)
            .ok_or_else(|| format!("no topic {name} ({flag})"))?;
        if !kinds.contains(&topic.connection.kind) {
            return Err(format!(
                "{name} carries {}, not a {what} message ({})",
                topic.connection.type_name,
                kind_names(kinds)
            ));
        }
        return Ok(topic);
    }
    for &kind in kinds {
        let candidates: Vec<&TopicSummary> = topics
            .iter()
            .filter(|t| t.connection.kind == kind && t.count > 0)
            .collect();
        match candidates.as_slice() {
            [] => continue,
            [one] => return Ok(one),
            several => {
                let names: Vec<&str> = several
                    .iter()
                    .map(|t| t.connection.topic.as_str())
                    .collect();
                return Err(format!(
                    "{} candidate {what} topics ({}): choose one with {flag}",
                    several.len(),
                    names.join(", ")
                ));
            }
        }
    }
    Err(format!("no {what} topic ({})", kind_names(kinds)))
}

fn kind_names(kinds: &[MessageKind]) -> String {
    let names: Vec<&str> = kinds
        .iter()
        .map(|kind| match kind {
            MessageKind::LaserScan => "sensor_msgs/LaserScan",
            MessageKind::PointCloud2 => "sensor_msgs/PointCloud2",
            MessageKind::Odometry => "nav_msgs/Odometry",
            MessageKind::PoseStamped => "geometry_msgs/PoseStamped",
            MessageKind::Tf => "tf2_msgs/TFMessage",
            MessageKind::Image => "sensor_msgs/Image",
            MessageKind::CompressedImage => "sensor_msgs/CompressedImage",
            MessageKind::Other => "other",
        })
        .collect();
    names.join(" or ")
}

/// The odometry trajectory, a description of its source, and the base frame it names.
fn choose_odometry(
    pass: &FirstPass,
    topics: &[TopicSummary],
    options: &BagOptions,
) -> Result<(Trajectory, String, Option<String>), String> {
    let use_tf = options
        .odom_topic
        .as_deref()
        .is_some_and(|t| t == "/tf" || t == "tf");
    if !use_tf {
        let mut candidates: Vec<TopicSummary> = topics
            .iter()
            .filter(|t| Some(&t.connection.topic) != options.reference_topic.as_ref())
            .cloned()
            .collect();
        if options.odom_topic.is_none() {
            prefer_odom_frame(&mut candidates, pass);
        }
        let odometry = choose_topic(
            &candidates,
            options.odom_topic.as_deref(),
            &[MessageKind::Odometry],
            "odometry",
            "--odom-topic",
        );
        match odometry {
            Ok(topic) => {
                let messages = pass
                    .odometry
                    .get(&topic.connection.topic)
                    .map(Vec::as_slice)
                    .unwrap_or_default();
                let base = messages.first().map(|m| m.child_frame.clone());
                let trajectory = Trajectory::new(
                    messages
                        .iter()
                        .map(|m| (m.header.stamp_ns, m.transform.to_pose2()))
                        .collect(),
                );
                return Ok((trajectory, topic.connection.topic.clone(), base));
            }
            Err(error) if options.odom_topic.is_some() => return Err(error),
            Err(error) if error.starts_with("no ") => {}
            Err(error) => return Err(error),
        }
    }
    odometry_from_tf(pass, options)
}

/// Among several `Odometry` topics, keeps only the one whose poses are given in an odometry
/// frame (`odom`, `…/odom`, REP 105) when exactly one is: the others (in `map`, `world`, …)
/// are global poses such as a reference or a localization's output.
fn prefer_odom_frame(candidates: &mut Vec<TopicSummary>, pass: &FirstPass) {
    let in_odom_frame = |t: &TopicSummary| {
        pass.odometry
            .get(&t.connection.topic)
            .and_then(|messages| messages.first())
            .is_some_and(|m| m.header.frame_id.trim_start_matches('/').ends_with("odom"))
    };
    let odometry: Vec<&TopicSummary> = candidates
        .iter()
        .filter(|t| t.connection.kind == MessageKind::Odometry && t.count > 0)
        .collect();
    if odometry.len() > 1 && odometry.iter().filter(|t| in_odom_frame(t)).count() == 1 {
        candidates.retain(|t| t.connection.kind != MessageKind::Odometry || in_odom_frame(t));
    }
}

/// Odometry from `/tf`: the dynamic transform whose child is the base frame, or a frame the
/// base hangs from through static transforms (`odom → base_footprint`, static
/// `base_footprint → base_link`).
fn odometry_from_tf(
    pass: &FirstPass,
    options: &BagOptions,
) -> Result<(Trajectory, String, Option<String>), String> {
    let bases: Vec<&str> = match options.base_frame.as_deref() {
        Some(base) => vec![base],
        None => BASE_FRAMES.to_vec(),
    };
    for base in bases {
        for (parent, child) in dynamic_edges(&pass.dynamic_tf) {
            let Some(child_from_base) = pass.static_tree.resolve(&child, base) else {
                continue;
            };
            let samples = pass
                .dynamic_tf
                .iter()
                .filter(|m| m.header.frame_id == parent && m.child_frame == child)
                .map(|m| {
                    let odom_from_base = m.transform.compose(&child_from_base);
                    (m.header.stamp_ns, odom_from_base.to_pose2())
                })
                .collect();
            let source = format!("/tf ({parent} → {child})");
            return Ok((Trajectory::new(samples), source, Some(base.to_string())));
        }
    }
    Err(format!(
        "no odometry: no nav_msgs/Odometry topic, and no /tf transform to {} (--odom-topic, --base-frame)",
        options
            .base_frame
            .as_deref()
            .unwrap_or("base_link, base_footprint or base")
    ))
}

/// The distinct `(parent, child)` pairs of dynamic transforms, in first-seen order.
fn dynamic_edges(transforms: &[StampedTransform]) -> Vec<(String, String)> {
    let mut edges: Vec<(String, String)> = Vec::new();
    for m in transforms {
        let edge = (m.header.frame_id.clone(), m.child_frame.clone());
        if !edges.contains(&edge) {
            edges.push(edge);
        }
    }
    edges
}

/// What a bag holds, for error messages: topics with types and counts, and transforms.
fn describe(topics: &[TopicSummary], tree: &StaticTree, dynamic: &[StampedTransform]) -> String {
    let mut text = String::from("the bag holds:");
    if topics.is_empty() {
        text.push_str(" no topic");
    }
    for topic in topics {
        text.push_str(&format!(
            "\n  {} [{}] {} messages",
            topic.connection.topic, topic.connection.type_name, topic.count
        ));
    }
    let dynamic: Vec<String> = dynamic_edges(dynamic)
        .into_iter()
        .map(|(p, c)| format!("{p} → {c}"))
        .collect();
    if !dynamic.is_empty() {
        text.push_str(&format!("\n  /tf: {}", dynamic.join(", ")));
    }
    let statics = tree.edges();
    if !statics.is_empty() {
        text.push_str(&format!("\n  /tf_static: {}", statics.join(", ")));
    }
    text
}

/// What [`inspect_bytes`] found.
#[derive(Clone, Debug, Default)]
pub struct BytesSummary {
    /// Connections (channels) seen.
    pub connections: usize,
    /// Messages seen.
    pub messages: usize,
    /// Messages of a known kind that decoded.
    pub decoded: usize,
    /// Why reading stopped early or skipped a chunk, if it did.
    pub damage: Option<String>,
}

/// Reads a bag held in memory (ROS 1 or MCAP, from its magic) and decodes every message of a
/// kind the mapper reads: the readers' whole path on bytes, for the property tests.
pub fn inspect_bytes(bytes: &[u8]) -> Result<BytesSummary, String> {
    enum Reader<'a> {
        Mcap(mcap_read::McapReader<&'a [u8]>),
        Ros1(ros1::Ros1Reader<&'a [u8]>),
    }
    let mut reader = if bytes.starts_with(&ros1::MAGIC[..9]) {
        Reader::Ros1(ros1::Ros1Reader::new(bytes)?)
    } else {
        Reader::Mcap(mcap_read::McapReader::new(bytes)?)
    };
    let mut summary = BytesSummary::default();
    let mut kinds: BTreeMap<u32, (MessageKind, Option<Wire>)> = BTreeMap::new();
    loop {
        let event = match &mut reader {
            Reader::Mcap(r) => r.next_event(),
            Reader::Ros1(r) => r.next_event(),
        };
        match event {
            None => return Ok(summary),
            Some(Err(reason)) => summary.damage = Some(reason),
            Some(Ok(BagEvent::Connection(id, connection))) => {
                summary.connections += 1;
                kinds.insert(id, (connection.kind, connection.wire));
            }
            Some(Ok(BagEvent::Message {
                connection, data, ..
            })) => {
                summary.messages += 1;
                let Some(&(kind, Some(wire))) = kinds.get(&connection) else {
                    continue;
                };
                let decoded = match kind {
                    MessageKind::LaserScan => LaserScanMsg::decode(&data, wire).is_ok(),
                    MessageKind::PointCloud2 => PointCloudMsg::decode(&data, wire).is_ok(),
                    MessageKind::Odometry => StampedTransform::decode_odometry(&data, wire).is_ok(),
                    MessageKind::PoseStamped => {
                        StampedTransform::decode_pose_stamped(&data, wire).is_ok()
                    }
                    MessageKind::Tf => StampedTransform::decode_tf(&data, wire).is_ok(),
                    MessageKind::Image => images::decode_raw(&data, wire, "").is_ok(),
                    MessageKind::CompressedImage => {
                        images::decode_compressed(&data, wire, "").is_ok()
                    }
                    MessageKind::Other => false,
                };
                summary.decoded += usize::from(decoded);
            }
        }
    }
}
