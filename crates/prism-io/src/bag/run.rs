//! A bag opened for mapping ([`BagRun`]) and its frames, streamed in the second pass.

use super::first_pass::{FirstPass, TopicSummary};
use super::messages::{LaserScanMsg, PointCloudMsg, Transform3};
use super::trajectory::{StaticTree, Trajectory};
use super::wire::Wire;
use super::{BagError, BagEvent, BagOptions, Connection, EventStream, MessageKind, images};
use prism_topomap::clock::{Clock, ClockConfig};
use prism_topomap::{CameraImage, Frame, LaserScan, PointCloud, Pose2, RangeData};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Odometry is used up to this far beyond its first or last sample, nanoseconds.
const ODOMETRY_TOLERANCE_NS: i64 = 200_000_000;
/// An image is attached to a scan up to this far from the scan's stamp, nanoseconds.
const IMAGE_TOLERANCE_NS: i64 = 500_000_000;

/// A bag opened for mapping: topics chosen, odometry and mounting resolved.
pub struct BagRun {
    path: PathBuf,
    /// Every topic of the bag.
    pub topics: Vec<TopicSummary>,
    /// The scan topic in use.
    pub scan_topic: String,
    scan_kind: MessageKind,
    scan_wire: Option<Wire>,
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
        let (pass, truncated) = FirstPass::read(path, options)?;
        let choice = pass.choose(path, options, truncated.as_deref())?;
        tracing::info!(
            "{}: scans from {} ({}), odometry from {}, base frame {}",
            path.display(),
            choice.scan.topic,
            choice.scan.type_name,
            choice.odometry_source,
            choice.base_frame
        );
        Ok(BagRun {
            path: path.to_path_buf(),
            scan_topic: choice.scan.topic,
            scan_kind: choice.scan.kind,
            scan_wire: choice.scan.wire,
            topics: choice.topics,
            odometry_source: choice.odometry_source,
            base_frame: choice.base_frame,
            image_topics: options.image_topics.clone(),
            odometry: choice.odometry,
            reference: choice.reference,
            static_tree: choice.static_tree,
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

    fn frame(&self, data: &[u8], log_time_ns: i64) -> Result<RawFrame, Skip> {
        let wire = self.scan_wire.ok_or(Skip::Decode)?;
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
    /// Notes which connections carry the scans and the chosen cameras.
    fn note_connection(&mut self, id: u32, connection: Connection) {
        if connection.topic == self.run.scan_topic {
            self.scan_ids.push(id);
        }
        if self.run.image_topics.contains(&connection.topic) {
            let Connection {
                topic, kind, wire, ..
            } = connection;
            self.image_ids.insert(id, (topic, kind, wire));
        }
    }

    /// Decodes a camera image and keeps it as its topic's latest.
    fn take_image(&mut self, id: u32, log_time_ns: i64, data: &[u8]) {
        let Some((topic, kind, Some(wire))) = self.image_ids.get(&id) else {
            return;
        };
        let decoded = match kind {
            MessageKind::Image => images::decode_raw(data, *wire, topic),
            _ => images::decode_compressed(data, *wire, topic),
        };
        match decoded {
            Ok((stamp_ns, image)) => {
                let stamp_ns = if stamp_ns > 0 { stamp_ns } else { log_time_ns };
                self.latest_images.insert(topic.clone(), (stamp_ns, image));
            }
            Err(_) => self.skipped.images += 1,
        }
    }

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
                // A laser mounted upside down (its z axis pointing down) sweeps the other way:
                // beam angle `a` in its frame is `−a` about the base's z axis.
                if base_from_sensor.transform_point([0.0, 0.0, 1.0])[2]
                    < base_from_sensor.translation[2]
                {
                    scan.angle_min = -scan.angle_min;
                    scan.angle_increment = -scan.angle_increment;
                }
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
                    self.note_connection(id, connection);
                    continue;
                }
                BagEvent::Message {
                    connection,
                    log_time_ns,
                    data,
                } => (connection, log_time_ns, data),
            };
            if self.image_ids.contains_key(&id) {
                self.take_image(id, log_time_ns, &data);
                continue;
            }
            if !self.scan_ids.contains(&id) {
                continue;
            }
            let frame = self
                .run
                .frame(&data, log_time_ns)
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
