//! An MCAP writer (<https://mcap.dev/spec>): chunks of about 1 MB (stored, or zstd-compressed
//! with [`McapWriter::compressed`]), each followed by its message indexes, and a summary section (schemas, channels, statistics,
//! chunk indexes, summary offsets) so that viewers such as Foxglove seek in the file.

use super::mcap_read::{MAGIC, op};
use std::collections::BTreeMap;
use std::io::{self, Seek, Write};

/// A chunk is closed once its records reach this size.
const CHUNK_BYTES: usize = 1 << 20;

/// Appends MCAP fields to a buffer.
#[derive(Default)]
struct Record(Vec<u8>);

impl Record {
    fn u8(&mut self, v: u8) -> &mut Self {
        self.0.push(v);
        self
    }
    fn u16(&mut self, v: u16) -> &mut Self {
        self.0.extend_from_slice(&v.to_le_bytes());
        self
    }
    fn u32(&mut self, v: u32) -> &mut Self {
        self.0.extend_from_slice(&v.to_le_bytes());
        self
    }
    fn u64(&mut self, v: u64) -> &mut Self {
        self.0.extend_from_slice(&v.to_le_bytes());
        self
    }
    fn string(&mut self, v: &str) -> &mut Self {
        self.u32(v.len() as u32);
        self.0.extend_from_slice(v.as_bytes());
        self
    }
    fn bytes(&mut self, v: &[u8]) -> &mut Self {
        self.0.extend_from_slice(v);
        self
    }
}

/// Frames a record: opcode, `u64` length, fields.
fn record(opcode: u8, fields: &Record) -> Vec<u8> {
    let mut bytes = Vec::with_capacity(9 + fields.0.len());
    bytes.push(opcode);
    bytes.extend_from_slice(&(fields.0.len() as u64).to_le_bytes());
    bytes.extend_from_slice(&fields.0);
    bytes
}

struct Schema {
    name: String,
    encoding: String,
    data: Vec<u8>,
}

struct Channel {
    schema: u16,
    topic: String,
    encoding: String,
    metadata: Vec<(String, String)>,
}

#[derive(Default)]
struct OpenChunk {
    records: Vec<u8>,
    start: u64,
    end: u64,
    /// Per channel: `(log_time, offset in records)`.
    index: BTreeMap<u16, Vec<(u64, u64)>>,
}

/// Writes one MCAP file.
pub struct McapWriter<W: Write + Seek> {
    out: W,
    schemas: Vec<Schema>,
    channels: Vec<Channel>,
    chunk: OpenChunk,
    chunk_indexes: Vec<Vec<u8>>,
    counts: BTreeMap<u16, u64>,
    sequence: u32,
    time_span: Option<(u64, u64)>,
    /// Schemas and channels written into the current chunk already.
    announced: (Vec<bool>, Vec<bool>),
    /// Chunks are zstd-compressed.
    zstd: bool,
}

impl<W: Write + Seek> McapWriter<W> {
    /// Starts a file with the given `profile` (`ros2`, or empty for Foxglove's own schemas).
    pub fn new(mut out: W, profile: &str) -> io::Result<Self> {
        out.write_all(&MAGIC)?;
        let mut header = Record::default();
        header.string(profile).string("prism-topomap");
        out.write_all(&record(op::HEADER, &header))?;
        Ok(McapWriter {
            out,
            schemas: Vec::new(),
            channels: Vec::new(),
            chunk: OpenChunk::default(),
            chunk_indexes: Vec::new(),
            counts: BTreeMap::new(),
            sequence: 0,
            time_span: None,
            announced: (Vec::new(), Vec::new()),
            zstd: false,
        })
    }

    /// Compresses the chunks with zstd (pure Rust, its fastest level).
    pub fn compressed(mut self) -> Self {
        self.zstd = true;
        self
    }

    /// Registers a schema (`name`, e.g. `sensor_msgs/msg/LaserScan`; `encoding`, e.g.
    /// `ros2msg` or `jsonschema`) and returns its id.
    pub fn add_schema(&mut self, name: &str, encoding: &str, data: &[u8]) -> u16 {
        self.schemas.push(Schema {
            name: name.into(),
            encoding: encoding.into(),
            data: data.into(),
        });
        self.announced.0.push(false);
        self.schemas.len() as u16
    }

    /// Registers a channel on `topic` with messages in `encoding` (`cdr`, `json`) and returns
    /// its id; `schema` is an id from [`McapWriter::add_schema`].
    pub fn add_channel(&mut self, schema: u16, topic: &str, encoding: &str) -> u16 {
        self.add_channel_with(schema, topic, encoding, &[])
    }

    /// [`McapWriter::add_channel`] with channel metadata (`key`, `value`) pairs.
    pub fn add_channel_with(
        &mut self,
        schema: u16,
        topic: &str,
        encoding: &str,
        metadata: &[(&str, &str)],
    ) -> u16 {
        assert!(
            (1..=self.schemas.len()).contains(&(schema as usize)),
            "schema {schema} was not added"
        );
        self.channels.push(Channel {
            schema,
            topic: topic.into(),
            encoding: encoding.into(),
            metadata: metadata
                .iter()
                .map(|(k, v)| (k.to_string(), v.to_string()))
                .collect(),
        });
        self.announced.1.push(false);
        (self.channels.len() - 1) as u16
    }

    fn schema_record(&self, id: u16) -> Vec<u8> {
        let schema = &self.schemas[id as usize - 1];
        let mut fields = Record::default();
        fields
            .u16(id)
            .string(&schema.name)
            .string(&schema.encoding)
            .u32(schema.data.len() as u32)
            .bytes(&schema.data);
        record(op::SCHEMA, &fields)
    }

    fn channel_record(&self, id: u16) -> Vec<u8> {
        let channel = &self.channels[id as usize];
        let mut metadata = Record::default();
        for (key, value) in &channel.metadata {
            metadata.string(key).string(value);
        }
        let mut fields = Record::default();
        fields
            .u16(id)
            .u16(channel.schema)
            .string(&channel.topic)
            .string(&channel.encoding)
            .u32(metadata.0.len() as u32)
            .bytes(&metadata.0);
        record(op::CHANNEL, &fields)
    }

    /// Writes one message at `log_time_ns` (also its publish time).
    pub fn write(&mut self, channel: u16, log_time_ns: u64, data: &[u8]) -> io::Result<()> {
        let schema = self.channels[channel as usize].schema;
        if !self.announced.0[schema as usize - 1] {
            let bytes = self.schema_record(schema);
            self.chunk.records.extend_from_slice(&bytes);
            self.announced.0[schema as usize - 1] = true;
        }
        if !self.announced.1[channel as usize] {
            let bytes = self.channel_record(channel);
            self.chunk.records.extend_from_slice(&bytes);
            self.announced.1[channel as usize] = true;
        }
        if self.chunk.index.is_empty() {
            self.chunk.start = log_time_ns;
            self.chunk.end = log_time_ns;
        }
        self.chunk.start = self.chunk.start.min(log_time_ns);
        self.chunk.end = self.chunk.end.max(log_time_ns);
        let offset = self.chunk.records.len() as u64;
        self.chunk
            .index
            .entry(channel)
            .or_default()
            .push((log_time_ns, offset));
        let mut fields = Record::default();
        fields
            .u16(channel)
            .u32(self.sequence)
            .u64(log_time_ns)
            .u64(log_time_ns)
            .bytes(data);
        self.chunk
            .records
            .extend_from_slice(&record(op::MESSAGE, &fields));
        self.sequence = self.sequence.wrapping_add(1);
        *self.counts.entry(channel).or_default() += 1;
        self.time_span = Some(match self.time_span {
            Some((start, end)) => (start.min(log_time_ns), end.max(log_time_ns)),
            None => (log_time_ns, log_time_ns),
        });
        if self.chunk.records.len() >= CHUNK_BYTES {
            self.flush_chunk()?;
        }
        Ok(())
    }

    fn flush_chunk(&mut self) -> io::Result<()> {
        if self.chunk.index.is_empty() {
            return Ok(());
        }
        let chunk = std::mem::take(&mut self.chunk);
        self.announced.0.iter_mut().for_each(|a| *a = false);
        self.announced.1.iter_mut().for_each(|a| *a = false);
        let chunk_start = self.out.stream_position()?;
        let (compression, stored) = if self.zstd {
            let level = ruzstd::encoding::CompressionLevel::Fastest;
            (
                "zstd",
                ruzstd::encoding::compress_to_vec(&chunk.records[..], level),
            )
        } else {
            ("", chunk.records.clone())
        };
        let mut fields = Record::default();
        fields
            .u64(chunk.start)
            .u64(chunk.end)
            .u64(chunk.records.len() as u64)
            .u32(crc32fast::hash(&chunk.records))
            .string(compression)
            .u64(stored.len() as u64)
            .bytes(&stored);
        let chunk_record = record(op::CHUNK, &fields);
        self.out.write_all(&chunk_record)?;
        let index_start = chunk_start + chunk_record.len() as u64;
        let mut index_offsets = Record::default();
        let mut written = 0u64;
        for (&channel, entries) in &chunk.index {
            let mut fields = Record::default();
            fields.u16(channel).u32((entries.len() * 16) as u32);
            for &(time, offset) in entries {
                fields.u64(time).u64(offset);
            }
            let bytes = record(op::MESSAGE_INDEX, &fields);
            index_offsets.u16(channel).u64(index_start + written);
            written += bytes.len() as u64;
            self.out.write_all(&bytes)?;
        }
        let mut chunk_index = Record::default();
        chunk_index
            .u64(chunk.start)
            .u64(chunk.end)
            .u64(chunk_start)
            .u64(chunk_record.len() as u64)
            .u32(index_offsets.0.len() as u32)
            .bytes(&index_offsets.0)
            .u64(written)
            .string(compression)
            .u64(stored.len() as u64)
            .u64(chunk.records.len() as u64);
        self.chunk_indexes
            .push(record(op::CHUNK_INDEX, &chunk_index));
        Ok(())
    }

    /// Closes the last chunk and writes the summary and footer; returns the output.
    pub fn finish(mut self) -> io::Result<W> {
        self.flush_chunk()?;
        self.out
            .write_all(&record(op::DATA_END, Record::default().u32(0)))?;
        let summary_start = self.out.stream_position()?;
        let mut groups: Vec<(u8, u64, u64)> = Vec::new();
        let mut group = |out: &mut W, opcode: u8, records: Vec<Vec<u8>>| -> io::Result<()> {
            if records.is_empty() {
                return Ok(());
            }
            let start = out.stream_position()?;
            for bytes in &records {
                out.write_all(bytes)?;
            }
            groups.push((opcode, start, out.stream_position()? - start));
            Ok(())
        };
        let schemas = (1..=self.schemas.len() as u16)
            .map(|id| self.schema_record(id))
            .collect();
        group(&mut self.out, op::SCHEMA, schemas)?;
        let channels = (0..self.channels.len() as u16)
            .map(|id| self.channel_record(id))
            .collect();
        group(&mut self.out, op::CHANNEL, channels)?;
        let (start, end) = self.time_span.unwrap_or((0, 0));
        let mut statistics = Record::default();
        statistics
            .u64(self.counts.values().sum())
            .u16(self.schemas.len() as u16)
            .u32(self.channels.len() as u32)
            .u32(0)
            .u32(0)
            .u32(self.chunk_indexes.len() as u32)
            .u64(start)
            .u64(end)
            .u32((self.counts.len() * 10) as u32);
        for (&channel, &count) in &self.counts {
            statistics.u16(channel).u64(count);
        }
        group(
            &mut self.out,
            op::STATISTICS,
            vec![record(op::STATISTICS, &statistics)],
        )?;
        let chunk_indexes = std::mem::take(&mut self.chunk_indexes);
        group(&mut self.out, op::CHUNK_INDEX, chunk_indexes)?;
        let summary_offset_start = self.out.stream_position()?;
        for (opcode, start, length) in groups {
            let mut fields = Record::default();
            fields.u8(opcode).u64(start).u64(length);
            self.out.write_all(&record(op::SUMMARY_OFFSET, &fields))?;
        }
        let mut footer = Record::default();
        footer.u64(summary_start).u64(summary_offset_start).u32(0);
        self.out.write_all(&record(op::FOOTER, &footer))?;
        self.out.write_all(&MAGIC)?;
        self.out.flush()?;
        Ok(self.out)
    }
}
