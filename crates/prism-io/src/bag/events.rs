//! The events of a bag's files in order, whatever their format: the streaming layer under
//! both passes, and [`inspect_bytes`] for bytes in memory.

use super::messages::{LaserScanMsg, PointCloudMsg, StampedTransform};
use super::wire::Wire;
use super::{BagError, BagEvent, MessageKind, images, mcap_read, ros1};
use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufReader;
use std::path::{Path, PathBuf};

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
    let mut mcap: Vec<PathBuf> = files
        .iter()
        .filter(|f| f.extension().is_some_and(|e| e == "mcap"))
        .cloned()
        .collect();
    // Split bags: in the order metadata.yaml lists them (`bag_2` before `bag_10`), else in
    // the order of their trailing numbers.
    let listed = listed_files(&path.join("metadata.yaml"));
    mcap.sort_by_key(|f| {
        let name = f
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        let position = listed.iter().position(|l| *l == name).unwrap_or(usize::MAX);
        (position, trailing_number(&name), name)
    });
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

/// The `relative_file_paths` of a ROS 2 bag's `metadata.yaml` (the `- name` lines under that
/// key), in order; empty when the file is missing or lists none.
fn listed_files(metadata: &Path) -> Vec<String> {
    let text = std::fs::read_to_string(metadata).unwrap_or_default();
    let mut lines = text
        .lines()
        .skip_while(|l| l.trim() != "relative_file_paths:")
        .skip(1);
    let mut names = Vec::new();
    while let Some(name) = lines.next().and_then(|l| l.trim().strip_prefix("- ")) {
        names.push(
            name.trim()
                .trim_matches(|c| c == '"' || c == '\'')
                .to_string(),
        );
    }
    names
}

/// The number a file name ends with before its extension (`bag_12.mcap` → 12).
fn trailing_number(name: &str) -> u64 {
    let stem = name.rsplit_once('.').map_or(name, |(stem, _)| stem);
    let digits: String = stem
        .chars()
        .rev()
        .take_while(char::is_ascii_digit)
        .collect();
    digits
        .chars()
        .rev()
        .collect::<String>()
        .parse()
        .unwrap_or(0)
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn split_bags_are_read_in_their_listed_or_numbered_order() {
        let dir = std::env::temp_dir().join(format!("prism-split-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        for name in ["run_10.mcap", "run_2.mcap", "run_1.mcap"] {
            std::fs::write(dir.join(name), b"").unwrap();
        }
        std::fs::write(
            dir.join("metadata.yaml"),
            "rosbag2_bagfile_information:\n  version: 9\n",
        )
        .unwrap();
        let names = |files: Vec<PathBuf>| -> Vec<String> {
            files
                .iter()
                .map(|f| f.file_name().unwrap().to_string_lossy().into_owned())
                .collect()
        };
        assert_eq!(
            names(bag_files(&dir).unwrap()),
            ["run_1.mcap", "run_2.mcap", "run_10.mcap"]
        );
        std::fs::write(
            dir.join("metadata.yaml"),
            "  relative_file_paths:\n  - run_2.mcap\n  - run_1.mcap\n  - run_10.mcap\n  starting_time:\n",
        )
        .unwrap();
        assert_eq!(
            names(bag_files(&dir).unwrap()),
            ["run_2.mcap", "run_1.mcap", "run_10.mcap"]
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
