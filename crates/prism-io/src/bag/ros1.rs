//! A streaming reader of ROS 1 bags, format 2.0 (<http://wiki.ros.org/Bags/Format/2.0>).
//!
//! The file is `#ROSBAG V2.0\n` and records. A record is a header (`u32` length, then fields
//! `u32 length, name=value`; the field `op` gives the record type) and data (`u32` length,
//! bytes). Chunks (stored, bz2 or lz4) hold connection and message-data records; connection
//! records give a topic its type, message-data records carry `conn`, `time` and the ROS 1
//! serialized message. The reader goes through the file in order, one chunk in memory at a
//! time, and ignores the index records: unindexed bags read too, and a cut bag yields every
//! message before the cut.

use super::chunk::Chunk;
use super::compression::{decompress, decompress_partial};
use super::{BagEvent, Connection};
use crate::bag::wire::Wire;
use std::collections::HashMap;
use std::io::Read;

/// The line that opens a bag of format 2.0.
pub const MAGIC: &[u8; 13] = b"#ROSBAG V2.0\n";

/// Record types (the `op` field).
mod op {
    pub const MESSAGE_DATA: u8 = 0x02;
    pub const BAG_HEADER: u8 = 0x03;
    pub const CHUNK: u8 = 0x05;
    pub const CONNECTION: u8 = 0x07;
}

/// A header or data block beyond this is refused as corrupt.
const MAX_BLOCK: u32 = 1 << 30;

/// Reads the records of one ROS 1 bag in order.
pub struct Ros1Reader<R: Read> {
    source: R,
    offset: u64,
    chunk: Chunk,
    done: bool,
    /// Where the bag header says the index section starts (0 while the bag is being
    /// recorded): a clean end of file before it means the bag was cut.
    index_position: u64,
}

impl<R: Read> Ros1Reader<R> {
    /// Checks the version line; the source is read in order from there on.
    pub fn new(mut source: R) -> Result<Self, String> {
        let mut magic = [0u8; 13];
        source
            .read_exact(&mut magic)
            .map_err(|_| "shorter than a ROS bag's version line".to_string())?;
        if &magic != MAGIC {
            if magic.starts_with(b"#ROSBAG V") {
                return Err(format!(
                    "ROS bag format {} is not supported (only 2.0; `rosbag fix` upgrades old bags)",
                    String::from_utf8_lossy(&magic[9..12])
                ));
            }
            return Err("not a ROS 1 bag (no #ROSBAG V2.0 line)".into());
        }
        Ok(Ros1Reader {
            source,
            offset: 13,
            chunk: Chunk::default(),
            done: false,
            index_position: 0,
        })
    }

    /// The next connection or message; `Err` once when the bag is cut or a chunk is corrupt
    /// (a corrupt chunk is skipped and reading goes on), `None` at the end.
    pub fn next_event(&mut self) -> Option<Result<BagEvent, String>> {
        loop {
            let next = self
                .chunk
                .next_event(split_record, |(header, data)| event(&header, data));
            if next.is_some() {
                return next;
            }
            if self.done {
                return None;
            }
            let (header, data) = match self.read_record() {
                Ok(Some(record)) => record,
                Ok(None) => {
                    self.done = true;
                    if self.offset < self.index_position {
                        return Some(Err(format!(
                            "the bag ends at byte {}, before its index at byte {} (cut short?)",
                            self.offset, self.index_position
                        )));
                    }
                    return None;
                }
                Err((error, cut)) => {
                    self.done = true;
                    if let Some((header, data)) = cut {
                        self.salvage_chunk(&header, &data);
                    }
                    return Some(Err(error));
                }
            };
            let opcode = header.get("op").and_then(|v| v.first()).copied();
            if opcode == Some(op::BAG_HEADER) {
                self.index_position = header
                    .get("index_pos")
                    .and_then(|v| <[u8; 8]>::try_from(v.as_slice()).ok())
                    .map_or(0, u64::from_le_bytes);
            }
            if opcode == Some(op::CHUNK) {
                if let Err(error) = self.open_chunk(&header, &data) {
                    return Some(Err(format!(
                        "chunk before byte {}: {error}; skipped",
                        self.offset
                    )));
                }
            } else if let Some(event) = event(&header, &data) {
                return Some(event);
            }
        }
    }

    /// One length-prefixed block; a block cut short is an error with what was read of it.
    fn read_block(&mut self, first: bool) -> Result<Option<Vec<u8>>, (String, Vec<u8>)> {
        let mut length = [0u8; 4];
        let mut filled = 0;
        while filled < 4 {
            match self.source.read(&mut length[filled..]) {
                Ok(0) if filled == 0 && first => return Ok(None),
                Ok(0) => {
                    return Err((
                        format!("cut inside the record at byte {}", self.offset),
                        Vec::new(),
                    ));
                }
                Ok(read) => filled += read,
                Err(error) if error.kind() == std::io::ErrorKind::Interrupted => {}
                Err(error) => {
                    let reason = format!("read error at byte {}: {error}", self.offset);
                    return Err((reason, Vec::new()));
                }
            }
        }
        let length = u32::from_le_bytes(length);
        if length > MAX_BLOCK {
            let reason = format!("a block of {length} bytes at byte {}: corrupt", self.offset);
            return Err((reason, Vec::new()));
        }
        let mut block = Vec::new();
        let read = (&mut self.source)
            .take(u64::from(length))
            .read_to_end(&mut block);
        if read.is_err() || block.len() < length as usize {
            return Err((
                format!("cut inside the record at byte {}", self.offset),
                block,
            ));
        }
        self.offset += 4 + u64::from(length);
        Ok(Some(block))
    }

    /// One record: `Ok(None)` at a clean end of file; a record cut inside its data is an
    /// error with its header and what was read of the data.
    #[allow(clippy::type_complexity)]
    fn read_record(
        &mut self,
    ) -> Result<Option<(HeaderFields, Vec<u8>)>, (String, Option<(HeaderFields, Vec<u8>)>)> {
        let Some(header) = self
            .read_block(true)
            .map_err(|(reason, _)| (reason, None))?
        else {
            return Ok(None);
        };
        let header = parse_header(&header).ok_or_else(|| {
            (
                format!("a record header before byte {} does not parse", self.offset),
                None,
            )
        })?;
        match self.read_block(false) {
            Ok(data) => Ok(Some((header, data.unwrap_or_default()))),
            Err((reason, partial)) => Err((reason, Some((header, partial)))),
        }
    }

    /// Keeps the complete records of a chunk cut short.
    fn salvage_chunk(&mut self, header: &HeaderFields, data: &[u8]) {
        if header.get("op").and_then(|v| v.first()) != Some(&op::CHUNK) {
            return;
        }
        let compression = header
            .get("compression")
            .map(|v| String::from_utf8_lossy(v).into_owned())
            .unwrap_or_default();
        let size = field_u32(header, "size").unwrap_or(0);
        self.chunk.load(
            decompress_partial(&compression, data, u64::from(size)),
            true,
        );
    }

    fn open_chunk(&mut self, header: &HeaderFields, data: &[u8]) -> Result<(), String> {
        let compression = header
            .get("compression")
            .map(|v| String::from_utf8_lossy(v).into_owned())
            .ok_or("no compression field")?;
        let size = header
            .get("size")
            .and_then(|v| <[u8; 4]>::try_from(v.as_slice()).ok())
            .map(u32::from_le_bytes)
            .ok_or("no size field")?;
        self.chunk
            .load(decompress(&compression, data, u64::from(size))?, false);
        Ok(())
    }
}

type HeaderFields = HashMap<String, Vec<u8>>;

/// The fields of a record header: `u32` length, then `name=value`.
fn parse_header(bytes: &[u8]) -> Option<HeaderFields> {
    let mut fields = HashMap::new();
    let mut rest = bytes;
    while !rest.is_empty() {
        let length = u32::from_le_bytes(rest.get(..4)?.try_into().ok()?) as usize;
        let field = rest.get(4..4usize.checked_add(length)?)?;
        let split = field.iter().position(|&b| b == b'=')?;
        fields.insert(
            String::from_utf8_lossy(&field[..split]).into_owned(),
            field[split + 1..].to_vec(),
        );
        rest = &rest[4 + length..];
    }
    Some(fields)
}

/// Splits the first record off a chunk's bytes: ((header, data), bytes used).
fn split_record(bytes: &[u8]) -> Option<((HeaderFields, &[u8]), usize)> {
    let header_length = u32::from_le_bytes(bytes.get(..4)?.try_into().ok()?) as usize;
    let header_end = 4usize.checked_add(header_length)?;
    let header = parse_header(bytes.get(4..header_end)?)?;
    let data_length =
        u32::from_le_bytes(bytes.get(header_end..header_end + 4)?.try_into().ok()?) as usize;
    let data_end = (header_end + 4).checked_add(data_length)?;
    let data = bytes.get(header_end + 4..data_end)?;
    Some(((header, data), data_end))
}

fn field_u32(header: &HeaderFields, name: &str) -> Option<u32> {
    header
        .get(name)
        .and_then(|v| <[u8; 4]>::try_from(v.as_slice()).ok())
        .map(u32::from_le_bytes)
}

/// The event of a connection or message-data record; `None` for the others.
fn event(header: &HeaderFields, data: &[u8]) -> Option<Result<BagEvent, String>> {
    match *header.get("op")?.first()? {
        op::CONNECTION => {
            let Some(connection) = field_u32(header, "conn") else {
                return Some(Err("a connection record without conn".into()));
            };
            let topic = header
                .get("topic")
                .map(|v| String::from_utf8_lossy(v).into_owned())
                .unwrap_or_default();
            let type_name = parse_header(data)
                .and_then(|fields| fields.get("type").cloned())
                .map(|v| String::from_utf8_lossy(&v).into_owned())
                .unwrap_or_default();
            Some(Ok(BagEvent::Connection(
                connection,
                Connection::new(topic, &type_name, Some(Wire::Ros1), "ros1".into()),
            )))
        }
        op::MESSAGE_DATA => {
            let (Some(connection), Some(time)) = (
                field_u32(header, "conn"),
                header
                    .get("time")
                    .and_then(|v| <[u8; 8]>::try_from(v.as_slice()).ok()),
            ) else {
                return Some(Err("a message record without conn or time".into()));
            };
            let seconds = i64::from(u32::from_le_bytes(time[..4].try_into().expect("4 bytes")));
            let nanoseconds = i64::from(u32::from_le_bytes(time[4..].try_into().expect("4 bytes")));
            Some(Ok(BagEvent::Message {
                connection,
                log_time_ns: seconds * 1_000_000_000 + nanoseconds,
                data: data.to_vec(),
            }))
        }
        _ => None,
    }
}
