//! The first pass over a bag: its topics and counts, the odometry, transforms and reference
//! it holds, and the choice of the scan topic and odometry source from them.

use super::messages::{self, StampedTransform};
use super::trajectory::{StaticTree, Trajectory};
use super::wire::Wire;
use super::{BagError, BagEvent, BagOptions, Connection, EventStream, MessageKind};
use std::collections::BTreeMap;
use std::path::Path;

/// Base frames tried, in order, when neither the odometry nor the options name one.
pub(super) const BASE_FRAMES: [&str; 3] = ["base_link", "base_footprint", "base"];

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
pub(super) struct FirstPass {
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

/// One message's kind and stamps, as [`FirstPass::keep`] needs them.
struct Kept {
    kind: MessageKind,
    wire: Wire,
    is_reference: bool,
    log_time_ns: i64,
}

/// What the first pass chose.
pub(super) struct Choice {
    pub topics: Vec<TopicSummary>,
    pub scan: Connection,
    pub odometry: Trajectory,
    pub odometry_source: String,
    pub base_frame: String,
    pub reference: Option<Trajectory>,
    pub static_tree: StaticTree,
}

impl FirstPass {
    /// Streams the whole bag once; returns what was kept and why reading stopped early, if it
    /// did.
    pub(super) fn read(
        path: &Path,
        options: &BagOptions,
    ) -> Result<(FirstPass, Option<String>), BagError> {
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
        Ok((pass, stream.truncated))
    }

    /// Picks the scan topic, the odometry, the base frame and the reference, and checks the
    /// sensor's mounting and the camera topics; an error lists what the bag holds.
    pub(super) fn choose(
        self,
        path: &Path,
        options: &BagOptions,
        truncated: Option<&str>,
    ) -> Result<Choice, BagError> {
        let topics: Vec<TopicSummary> = self.topics.values().cloned().collect();
        let mut contents = describe(&topics, &self.static_tree, &self.dynamic_tf);
        if let Some(reason) = truncated {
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
        .map_err(&fail)?
        .connection
        .clone();
        let (odometry, odometry_source, odometry_base) =
            choose_odometry(&self, &topics, options).map_err(&fail)?;
        if odometry.is_empty() {
            return Err(fail(format!("{odometry_source} holds no usable pose")));
        }
        let base_frame = options
            .base_frame
            .clone()
            .or(odometry_base)
            .unwrap_or_else(|| BASE_FRAMES[0].to_string());
        self.check_mount(&scan.topic, &base_frame).map_err(&fail)?;
        for topic in &options.image_topics {
            let kinds = [MessageKind::Image, MessageKind::CompressedImage];
            choose_topic(&topics, Some(topic), &kinds, "camera", "--image-topic").map_err(&fail)?;
        }
        if let Some(topic) = &options.reference_topic {
            let kinds = [MessageKind::Odometry, MessageKind::PoseStamped];
            let flag = "--reference-topic";
            choose_topic(&topics, Some(topic), &kinds, "reference", flag).map_err(&fail)?;
        }
        let reference = match &options.reference_topic {
            Some(_) => Some(Trajectory::new(
                self.references
                    .iter()
                    .map(|m| (m.header.stamp_ns, m.transform.to_pose2()))
                    .collect(),
            )),
            None => None,
        };
        Ok(Choice {
            topics,
            scan,
            odometry,
            odometry_source,
            base_frame,
            reference,
            static_tree: self.static_tree,
        })
    }

    /// The scan topic's sensor frame must hang from the base frame through `/tf_static`.
    fn check_mount(&self, scan_topic: &str, base_frame: &str) -> Result<(), String> {
        match self.sensor_frames.get(scan_topic) {
            Some(frame)
                if !frame.is_empty()
                    && frame != base_frame
                    && self.static_tree.resolve(base_frame, frame).is_none() =>
            {
                Err(format!(
                    "no /tf_static transform from {base_frame} to {frame}, the frame of {scan_topic}: the sensor's mounting is unknown (--base-frame {frame} maps in the sensor's frame)"
                ))
            }
            _ => Ok(()),
        }
    }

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
                connection,
                data,
                log_time_ns,
            } => {
                let Some(topic) = self.ids.get(&connection) else {
                    return;
                };
                let Some(summary) = self.topics.get_mut(topic) else {
                    return;
                };
                summary.count += 1;
                if let (kind, Some(wire)) = (summary.connection.kind, summary.connection.wire) {
                    let topic = topic.clone();
                    let is_reference = options.reference_topic.as_ref() == Some(&topic);
                    let message = Kept {
                        kind,
                        wire,
                        is_reference,
                        log_time_ns,
                    };
                    self.keep(topic, message, &data);
                }
            }
        }
    }

    /// Keeps what the first pass needs of one message: the sensor frame of a scan topic's
    /// first message, odometry, transforms and the reference.
    fn keep(&mut self, topic: String, message: Kept, data: &[u8]) {
        let Kept {
            kind,
            wire,
            is_reference,
            log_time_ns,
        } = message;
        let decoded = match kind {
            MessageKind::LaserScan | MessageKind::PointCloud2 => {
                if !self.sensor_frames.contains_key(&topic)
                    && let Ok(header) = messages::Header::decode_bytes(data, wire)
                {
                    self.sensor_frames.insert(topic, header.frame_id);
                }
                return;
            }
            MessageKind::Odometry => StampedTransform::decode_odometry(data, wire).map(|m| vec![m]),
            MessageKind::PoseStamped if is_reference => {
                StampedTransform::decode_pose_stamped(data, wire).map(|m| vec![m])
            }
            MessageKind::Tf => StampedTransform::decode_tf(data, wire),
            _ => return,
        };
        let mut messages = match decoded {
            Ok(messages) => messages,
            Err(error) => {
                self.undecodable += 1;
                if self.problems.len() < 3 {
                    self.problems.push(format!("{topic}: {error}"));
                }
                return;
            }
        };
        // A pose without a stamp is taken at its receive time, as scans are.
        for m in &mut messages {
            if m.header.stamp_ns <= 0 {
                m.header.stamp_ns = log_time_ns;
            }
        }
        match kind {
            _ if is_reference => self.references.extend(messages),
            MessageKind::Odometry => self.odometry.entry(topic).or_default().extend(messages),
            MessageKind::Tf if topic.ends_with("tf_static") => {
                for m in messages {
                    self.static_tree
                        .insert(&m.header.frame_id, &m.child_frame, m.transform);
                }
            }
            _ => self.dynamic_tf.extend(messages),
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
                let base = messages
                    .first()
                    .map(|m| m.child_frame.clone())
                    .filter(|frame| !frame.is_empty());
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
        let plural = if topic.count == 1 { "" } else { "s" };
        text.push_str(&format!(
            "\n  {} [{}] {} message{plural}",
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

/// What a bag holds and what `map` would take from it (or why it cannot), for `info`: its
/// topics with types and counts, its transforms, and the chosen scan topic, odometry source
/// and base frame under `options`.
pub fn summarize(path: &Path, options: &BagOptions) -> Result<String, BagError> {
    let (pass, truncated) = FirstPass::read(path, options)?;
    let topics: Vec<TopicSummary> = pass.topics.values().cloned().collect();
    let mut text = describe(&topics, &pass.static_tree, &pass.dynamic_tf);
    if let Some(reason) = &truncated {
        text.push_str(&format!("\n  (reading stopped early: {reason})"));
    }
    match pass.choose(path, options, truncated.as_deref()) {
        Ok(choice) => text.push_str(&format!(
            "\nmap would use: scans from {} ({}, {} messages), odometry from {}, base frame {}",
            choice.scan.topic,
            choice.scan.type_name,
            choice
                .topics
                .iter()
                .find(|t| t.connection.topic == choice.scan.topic)
                .map_or(0, |t| t.count),
            choice.odometry_source,
            choice.base_frame
        )),
        Err(BagError::Contents { reason, .. }) => {
            text.push_str(&format!("\nmap cannot use it as it is: {reason}"));
        }
        Err(error) => return Err(error),
    }
    Ok(text)
}
