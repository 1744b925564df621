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

mod chunk;
mod compression;
mod events;
mod first_pass;
pub mod images;
pub mod mcap_read;
pub mod mcap_write;
pub mod messages;
pub mod ros1;
pub mod ros2_write;
mod run;
pub mod trajectory;
pub mod wire;

pub use events::{BytesSummary, EventStream, inspect_bytes};
pub use first_pass::{TopicSummary, summarize};
pub use run::BagRun;

use std::fs::File;
use std::path::{Path, PathBuf};
use thiserror::Error;
use wire::Wire;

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
    pub(crate) fn new(
        topic: String,
        type_name: &str,
        wire: Option<Wire>,
        encoding: String,
    ) -> Self {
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
