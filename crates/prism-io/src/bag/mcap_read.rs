//! A streaming reader of MCAP files (<https://mcap.dev/spec>), the storage of ROS 2 bags.
//!
//! The file is `\x89MCAP0\r\n`, records, and the magic again. A record is an opcode (`u8`),
//! a length (`u64`) and its fields; strings and byte arrays carry a `u32` length, integers are
//! little-endian. Messages sit in the data section, usually inside chunks (optionally zstd or
//! lz4 compressed) that hold schema, channel and message records themselves. The reader goes
//! through the data section in file order, one chunk in memory at a time, and ignores the
//! indexes and summary: it reads files that were never finished, and a cut file yields every
//! message before the cut.

use super::chunk::Chunk;
use super::compression::{decompress, decompress_partial};
use super::{BagEvent, Connection};
use crate::bag::wire::Wire;
use std::collections::HashMap;
use std::io::Read;

/// The 8 bytes that open and close an MCAP file.
pub const MAGIC: [u8; 8] = *b"\x89MCAP0\r\n";

/// Record opcodes (MCAP specification, "Records").
pub(crate) mod op {
    pub const HEADER: u8 = 0x01;
    pub const FOOTER: u8 = 0x02;
    pub const SCHEMA: u8 = 0x03;
    pub const CHANNEL: u8 = 0x04;
    pub const MESSAGE: u8 = 0x05;
    pub const CHUNK: u8 = 0x06;
    pub const MESSAGE_INDEX: u8 = 0x07;
    pub const CHUNK_INDEX: u8 = 0x08;
    pub const STATISTICS: u8 = 0x0B;
    pub const SUMMARY_OFFSET: u8 = 0x0E;
    pub const DATA_END: u8 = 0x0F;
}

/// Reads the records of one MCAP file in order.
pub struct McapReader<R: Read> {
    source: R,
    offset: u64,
    /// The chunk being read.
    chunk: Chunk,
    schemas: HashMap<u16, (String, String)>,
    done: bool,
}

impl<R: Read> McapReader<R> {
    /// Checks the magic; the source is read in order from there on.
    pub fn new(mut source: R) -> Result<Self, String> {
        let mut magic = [0u8; 8];
        source
            .read_exact(&mut magic)
            .map_err(|_| "shorter than an MCAP header".to_string())?;
        if magic != MAGIC {
            return Err("not an MCAP file (no MCAP magic)".into());
        }
        Ok(McapReader {
            source,
            offset: 8,
            chunk: Chunk::default(),
            schemas: HashMap::new(),
            done: false,
        })
    }

    /// The next schema-carrying channel or message; `Err` once when the file is cut or a chunk
    /// is corrupt (a corrupt chunk is skipped and reading goes on), `None` at the end.
    pub fn next_event(&mut self) -> Option<Result<BagEvent, String>> {
        loop {
            let schemas = &mut self.schemas;
            let event = self.chunk.next_event(split_record, |(opcode, body)| {
                record_event(schemas, opcode, body)
            });
            if event.is_some() {
                return event;
            }
            if self.done {
                return None;
            }
            let (opcode, body) = match self.read_record() {
                Ok(Some(record)) => record,
                Ok(None) => {
                    self.done = true;
                    return Some(Err("the file ends without its footer (cut short?)".into()));
                }
                Err((error, cut)) => {
                    self.done = true;
                    if let Some((op::CHUNK, body)) = cut {
                        self.salvage_chunk(&body);
                    }
                    return Some(Err(error));
                }
            };
            match opcode {
                op::CHUNK => {
                    if let Err(error) = self.open_chunk(&body) {
                        return Some(Err(format!(
                            "chunk at byte {}: {error}; skipped",
                            self.offset
                        )));
                    }
                }
                op::DATA_END | op::FOOTER => {
                    self.done = true;
                    return None;
                }
                _ => {
                    if let Some(event) = record_event(&mut self.schemas, opcode, &body) {
                        return Some(event);
                    }
                }
            }
        }
    }

    /// One record from the file: `Ok(None)` at a clean end of file; a record cut short is an
    /// error with what was read of it.
    #[allow(clippy::type_complexity)]
    fn read_record(&mut self) -> Result<Option<(u8, Vec<u8>)>, (String, Option<(u8, Vec<u8>)>)> {
        let mut head = [0u8; 9];
        let mut filled = 0;
        while filled < head.len() {
            match self.source.read(&mut head[filled..]) {
                Ok(0) if filled == 0 => return Ok(None),
                Ok(0) => {
                    return Err((
                        format!("cut inside the record at byte {}", self.offset),
                        None,
                    ));
                }
                Ok(read) => filled += read,
                Err(error) if error.kind() == std::io::ErrorKind::Interrupted => {}
                Err(error) => {
                    return Err((format!("read error at byte {}: {error}", self.offset), None));
                }
            }
        }
        let length = u64::from_le_bytes(head[1..].try_into().expect("8 bytes"));
        let mut body = Vec::new();
        let read = (&mut self.source).take(length).read_to_end(&mut body);
        if read.is_err() || (body.len() as u64) < length {
            let reason = format!(
                "cut inside the record at byte {} ({} of {length} bytes there)",
                self.offset,
                body.len()
            );
            return Err((reason, Some((head[0], body))));
        }
        self.offset += 9 + length;
        Ok(Some((head[0], body)))
    }

    fn open_chunk(&mut self, body: &[u8]) -> Result<(), String> {
        let mut fields = Fields::new(body);
        let _start = fields.u64()?;
        let _end = fields.u64()?;
        let uncompressed_size = fields.u64()?;
        let uncompressed_crc = fields.u32()?;
        let compression = fields.string()?;
        let records = fields.bytes_u64()?;
        let records = decompress(&compression, records, uncompressed_size)?;
        if uncompressed_crc != 0 && crc32fast::hash(&records) != uncompressed_crc {
            return Err("its CRC does not match".into());
        }
        self.chunk.load(records, false);
        Ok(())
    }

    /// Keeps the complete records of a chunk cut short.
    fn salvage_chunk(&mut self, body: &[u8]) {
        let mut fields = Fields::new(body);
        let header = (|| {
            fields.u64()?;
            fields.u64()?;
            let size = fields.u64()?;
            fields.u32()?;
            let compression = fields.string()?;
            fields.u64()?;
            Ok::<_, String>((size, compression))
        })();
        if let Ok((size, compression)) = header {
            self.chunk
                .load(decompress_partial(&compression, fields.rest(), size), true);
        }
    }
}

/// The event of a schema, channel or message record; `None` for the others. Schemas are kept
/// in `schemas` for the channels that name them.
fn record_event(
    schemas: &mut HashMap<u16, (String, String)>,
    opcode: u8,
    body: &[u8],
) -> Option<Result<BagEvent, String>> {
    let mut fields = Fields::new(body);
    let parsed = match opcode {
        op::SCHEMA => (|| {
            let id = fields.u16()?;
            let name = fields.string()?;
            let encoding = fields.string()?;
            schemas.insert(id, (name, encoding));
            Ok(None)
        })(),
        op::CHANNEL => (|| {
            let id = fields.u16()?;
            let schema_id = fields.u16()?;
            let topic = fields.string()?;
            let message_encoding = fields.string()?;
            let (schema, _) = schemas.get(&schema_id).cloned().unwrap_or_default();
            let wire = match message_encoding.as_str() {
                "cdr" => Some(Wire::Cdr),
                "ros1" => Some(Wire::Ros1),
                _ => None,
            };
            Ok(Some(BagEvent::Connection(
                u32::from(id),
                Connection::new(topic, &schema, wire, message_encoding),
            )))
        })(),
        op::MESSAGE => (|| {
            let channel = fields.u16()?;
            let _sequence = fields.u32()?;
            let log_time = fields.u64()?;
            let _publish_time = fields.u64()?;
            Ok(Some(BagEvent::Message {
                connection: u32::from(channel),
                log_time_ns: i64::try_from(log_time).unwrap_or(i64::MAX),
                data: fields.rest().to_vec(),
            }))
        })(),
        _ => Ok(None),
    };
    parsed.transpose()
}

/// Splits the first record off `bytes`: ((opcode, body), bytes used).
fn split_record(bytes: &[u8]) -> Option<((u8, &[u8]), usize)> {
    let opcode = *bytes.first()?;
    let length = u64::from_le_bytes(bytes.get(1..9)?.try_into().ok()?);
    let end = usize::try_from(length).ok()?.checked_add(9)?;
    Some(((opcode, bytes.get(9..end)?), end))
}

/// The fields of one record body, read in order.
pub(crate) struct Fields<'a> {
    bytes: &'a [u8],
}

impl<'a> Fields<'a> {
    pub(crate) fn new(bytes: &'a [u8]) -> Self {
        Fields { bytes }
    }

    fn take(&mut self, count: usize) -> Result<&'a [u8], String> {
        if count > self.bytes.len() {
            return Err(format!(
                "a field of {count} bytes runs past its record ({} left)",
                self.bytes.len()
            ));
        }
        let (head, rest) = self.bytes.split_at(count);
        self.bytes = rest;
        Ok(head)
    }

    pub(crate) fn u16(&mut self) -> Result<u16, String> {
        Ok(u16::from_le_bytes(
            self.take(2)?.try_into().expect("2 bytes"),
        ))
    }

    pub(crate) fn u32(&mut self) -> Result<u32, String> {
        Ok(u32::from_le_bytes(
            self.take(4)?.try_into().expect("4 bytes"),
        ))
    }

    pub(crate) fn u64(&mut self) -> Result<u64, String> {
        Ok(u64::from_le_bytes(
            self.take(8)?.try_into().expect("8 bytes"),
        ))
    }

    pub(crate) fn string(&mut self) -> Result<String, String> {
        let length = self.u32()? as usize;
        Ok(String::from_utf8_lossy(self.take(length)?).into_owned())
    }

    pub(crate) fn bytes_u64(&mut self) -> Result<&'a [u8], String> {
        let length = usize::try_from(self.u64()?).map_err(|_| "a length beyond memory")?;
        self.take(length)
    }

    pub(crate) fn rest(&mut self) -> &'a [u8] {
        std::mem::take(&mut self.bytes)
    }
}
