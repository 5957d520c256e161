//! The MCAP file as the writer thread writes it: schemas and channels, attachments and
//! metadata in the data section, messages in zstd chunks, then the summary (schemas, channels,
//! statistics, chunk, attachment and metadata indexes, their offsets) and the footer.
//!
//! A chunk is built in memory as plain records (a message is a copy of its bytes after a
//! 31-byte header) and compressed in one call when it ends, so that a message costs the
//! writer a copy, not a pass through a streaming compressor; the records around the messages
//! are the `mcap` crate's ([`mcap::records`]) written with its own serialisation. Records are
//! only appended (the file is never seeked), so what reaches the file is always a sequence
//! of finished records up to the last [`McapFile::flush`].

use std::collections::BTreeMap;
use std::io::{self, Cursor, Write};

use binrw::BinWrite;
use mcap::records::{
    op, AttachmentHeader, AttachmentIndex, Channel, ChunkHeader, ChunkIndex, DataEnd, Header,
    MessageIndexEntry, Metadata, MetadataIndex, SchemaHeader, Statistics, SummaryOffset,
};

/// A schema as [`McapFile::add_schema`] takes it.
struct Schema {
    id: u16,
    name: String,
    encoding: String,
    data: Vec<u8>,
}

/// An MCAP file written by appending to `W`.
pub(crate) struct McapFile<W: Write> {
    out: W,
    /// Bytes handed to `out`.
    pos: u64,
    chunk_bytes: usize,
    zstd: zstd::bulk::Compressor<'static>,
    /// The open chunk's records, uncompressed.
    chunk: Vec<u8>,
    /// The last chunk compressed.
    compressed: Vec<u8>,
    /// The open chunk's message times, ns.
    chunk_start: u64,
    chunk_end: u64,
    /// Per channel (by id − 1): the open chunk's message index, and the sequence number.
    index: Vec<Vec<MessageIndexEntry>>,
    sequence: Vec<u32>,
    schemas: Vec<Schema>,
    channels: Vec<Channel>,
    chunk_indexes: Vec<ChunkIndex>,
    attachment_indexes: Vec<AttachmentIndex>,
    metadata_indexes: Vec<MetadataIndex>,
    stats: Statistics,
    /// A scratch buffer for the records written outside chunks.
    scratch: Vec<u8>,
}

/// Serialises `body` (a `mcap` record body) after its opcode and length into `buf`.
fn record<T>(buf: &mut Vec<u8>, opcode: u8, body: &T) -> io::Result<()>
where
    T: for<'a> BinWrite<Args<'a> = ()>,
{
    let start = buf.len();
    buf.push(opcode);
    buf.extend_from_slice(&0u64.to_le_bytes());
    let mut c = Cursor::new(&mut *buf);
    c.set_position((start + 9) as u64);
    body.write_le(&mut c).map_err(io::Error::other)?;
    let len = (buf.len() - start - 9) as u64;
    buf[start + 1..start + 9].copy_from_slice(&len.to_le_bytes());
    Ok(())
}

fn put_str(buf: &mut Vec<u8>, s: &str) {
    buf.extend_from_slice(&(s.len() as u32).to_le_bytes());
    buf.extend_from_slice(s.as_bytes());
}

impl<W: Write> McapFile<W> {
    /// Writes the magic and the header; chunks end past `chunk_bytes` of records and are
    /// compressed with zstd at `level` (negative: zstd's fast levels).
    pub(crate) fn new(out: W, library: &str, level: i32, chunk_bytes: usize) -> io::Result<Self> {
        let mut f = Self {
            out,
            pos: 0,
            chunk_bytes,
            zstd: zstd::bulk::Compressor::new(level)?,
            chunk: Vec::new(),
            compressed: Vec::new(),
            chunk_start: u64::MAX,
            chunk_end: 0,
            index: Vec::new(),
            sequence: Vec::new(),
            schemas: Vec::new(),
            channels: Vec::new(),
            chunk_indexes: Vec::new(),
            attachment_indexes: Vec::new(),
            metadata_indexes: Vec::new(),
            stats: Statistics::default(),
            scratch: Vec::new(),
        };
        let mut buf = mcap::MAGIC.to_vec();
        record(
            &mut buf,
            op::HEADER,
            &Header {
                profile: String::new(),
                library: library.to_owned(),
            },
        )?;
        f.emit(&buf)?;
        Ok(f)
    }

    fn emit(&mut self, bytes: &[u8]) -> io::Result<()> {
        self.out.write_all(bytes)?;
        self.pos += bytes.len() as u64;
        Ok(())
    }

    fn emit_scratch(&mut self) -> io::Result<()> {
        let buf = std::mem::take(&mut self.scratch);
        let r = self.emit(&buf);
        self.scratch = buf;
        self.scratch.clear();
        r
    }

    fn schema_record(buf: &mut Vec<u8>, s: &Schema) -> io::Result<()> {
        let start = buf.len();
        record(
            buf,
            op::SCHEMA,
            &SchemaHeader {
                id: s.id,
                name: s.name.clone(),
                encoding: s.encoding.clone(),
            },
        )?;
        buf.extend_from_slice(&(s.data.len() as u32).to_le_bytes());
        buf.extend_from_slice(&s.data);
        let len = (buf.len() - start - 9) as u64;
        buf[start + 1..start + 9].copy_from_slice(&len.to_le_bytes());
        Ok(())
    }

    /// Adds a schema (written at once, outside chunks); returns its id.
    pub(crate) fn add_schema(
        &mut self,
        name: &str,
        encoding: &str,
        data: &[u8],
    ) -> io::Result<u16> {
        let s = Schema {
            id: self.schemas.len() as u16 + 1,
            name: name.to_owned(),
            encoding: encoding.to_owned(),
            data: data.to_vec(),
        };
        Self::schema_record(&mut self.scratch, &s)?;
        self.emit_scratch()?;
        self.schemas.push(s);
        Ok(self.schemas.len() as u16)
    }

    /// Adds a channel on `topic` (written at once, outside chunks); returns its id.
    pub(crate) fn add_channel(
        &mut self,
        schema_id: u16,
        topic: &str,
        message_encoding: &str,
    ) -> io::Result<u16> {
        let c = Channel {
            id: self.channels.len() as u16 + 1,
            schema_id,
            topic: topic.to_owned(),
            message_encoding: message_encoding.to_owned(),
            metadata: BTreeMap::new(),
        };
        record(&mut self.scratch, op::CHANNEL, &c)?;
        self.emit_scratch()?;
        self.channels.push(c);
        self.index.push(Vec::new());
        self.sequence.push(0);
        Ok(self.channels.len() as u16)
    }

    /// Writes an attachment record (outside chunks).
    pub(crate) fn attach(&mut self, name: &str, media_type: &str, data: &[u8]) -> io::Result<()> {
        let offset = self.pos;
        let mut buf = std::mem::take(&mut self.scratch);
        buf.push(op::ATTACHMENT);
        buf.extend_from_slice(&0u64.to_le_bytes());
        let mut c = Cursor::new(&mut buf);
        c.set_position(9);
        AttachmentHeader {
            log_time: 0,
            create_time: 0,
            name: name.to_owned(),
            media_type: media_type.to_owned(),
        }
        .write_le(&mut c)
        .map_err(io::Error::other)?;
        buf.extend_from_slice(&(data.len() as u64).to_le_bytes());
        buf.extend_from_slice(data);
        let crc = crc32fast::hash(&buf[9..]);
        buf.extend_from_slice(&crc.to_le_bytes());
        let len = (buf.len() - 9) as u64;
        buf[1..9].copy_from_slice(&len.to_le_bytes());
        self.scratch = buf;
        let length = self.scratch.len() as u64;
        self.emit_scratch()?;
        self.attachment_indexes.push(AttachmentIndex {
            offset,
            length,
            log_time: 0,
            create_time: 0,
            data_size: data.len() as u64,
            name: name.to_owned(),
            media_type: media_type.to_owned(),
        });
        self.stats.attachment_count += 1;
        Ok(())
    }

    /// Writes a metadata record (outside chunks).
    pub(crate) fn metadata(
        &mut self,
        name: &str,
        map: &BTreeMap<String, String>,
    ) -> io::Result<()> {
        let offset = self.pos;
        record(
            &mut self.scratch,
            op::METADATA,
            &Metadata {
                name: name.to_owned(),
                metadata: map.clone(),
            },
        )?;
        let length = self.scratch.len() as u64;
        self.emit_scratch()?;
        self.metadata_indexes.push(MetadataIndex {
            offset,
            length,
            name: name.to_owned(),
        });
        self.stats.metadata_count += 1;
        Ok(())
    }

    /// Adds a message on channel `channel` (an id from [`add_channel`](Self::add_channel))
    /// at log time `time_ns` to the open chunk, and ends the chunk if it is full.
    pub(crate) fn message(&mut self, channel: u16, time_ns: u64, data: &[u8]) -> io::Result<()> {
        let c = usize::from(channel) - 1;
        let offset = self.chunk.len() as u64;
        let seq = self.sequence[c];
        self.sequence[c] = seq.wrapping_add(1);
        let mut head = [0u8; 31];
        head[0] = op::MESSAGE;
        head[1..9].copy_from_slice(&(22 + data.len() as u64).to_le_bytes());
        head[9..11].copy_from_slice(&channel.to_le_bytes());
        head[11..15].copy_from_slice(&seq.to_le_bytes());
        head[15..23].copy_from_slice(&time_ns.to_le_bytes());
        head[23..31].copy_from_slice(&time_ns.to_le_bytes());
        self.chunk.extend_from_slice(&head);
        self.chunk.extend_from_slice(data);
        self.index[c].push(MessageIndexEntry {
            log_time: time_ns,
            offset,
        });
        self.chunk_start = self.chunk_start.min(time_ns);
        self.chunk_end = self.chunk_end.max(time_ns);
        let s = &mut self.stats;
        s.message_count += 1;
        s.message_start_time = if s.message_count == 1 {
            time_ns
        } else {
            s.message_start_time.min(time_ns)
        };
        s.message_end_time = s.message_end_time.max(time_ns);
        *s.channel_message_counts.entry(channel).or_insert(0) += 1;
        if self.chunk.len() >= self.chunk_bytes {
            self.end_chunk()?;
        }
        Ok(())
    }

    /// Ends the open chunk (if it holds a message): the chunk record, then its message
    /// indexes.
    fn end_chunk(&mut self) -> io::Result<()> {
        if self.chunk.is_empty() {
            return Ok(());
        }
        self.compressed.clear();
        self.compressed
            .reserve(zstd::zstd_safe::compress_bound(self.chunk.len()));
        self.zstd
            .compress_to_buffer(&self.chunk[..], &mut self.compressed)?;
        let chunk_start_offset = self.pos;
        let header = ChunkHeader {
            message_start_time: self.chunk_start,
            message_end_time: self.chunk_end,
            uncompressed_size: self.chunk.len() as u64,
            uncompressed_crc: crc32fast::hash(&self.chunk),
            compression: "zstd".into(),
            compressed_size: self.compressed.len() as u64,
        };
        let mut buf = std::mem::take(&mut self.scratch);
        let len = 8 + 8 + 8 + 4 + 4 + 4 + 8 + self.compressed.len() as u64;
        buf.push(op::CHUNK);
        buf.extend_from_slice(&len.to_le_bytes());
        buf.extend_from_slice(&header.message_start_time.to_le_bytes());
        buf.extend_from_slice(&header.message_end_time.to_le_bytes());
        buf.extend_from_slice(&header.uncompressed_size.to_le_bytes());
        buf.extend_from_slice(&header.uncompressed_crc.to_le_bytes());
        put_str(&mut buf, &header.compression);
        buf.extend_from_slice(&header.compressed_size.to_le_bytes());
        self.scratch = buf;
        self.emit_scratch()?;
        let compressed = std::mem::take(&mut self.compressed);
        let r = self.emit(&compressed);
        self.compressed = compressed;
        r?;
        let chunk_length = self.pos - chunk_start_offset;
        // The message indexes, by channel id.
        let mut offsets = BTreeMap::new();
        let index_start = self.pos;
        for (c, entries) in self.index.iter_mut().enumerate() {
            if entries.is_empty() {
                continue;
            }
            let id = c as u16 + 1;
            offsets.insert(id, index_start + self.scratch.len() as u64);
            self.scratch.push(op::MESSAGE_INDEX);
            let len = 2 + 4 + 16 * entries.len() as u64;
            self.scratch.extend_from_slice(&len.to_le_bytes());
            self.scratch.extend_from_slice(&id.to_le_bytes());
            self.scratch
                .extend_from_slice(&(16 * entries.len() as u32).to_le_bytes());
            for e in entries.iter() {
                self.scratch.extend_from_slice(&e.log_time.to_le_bytes());
                self.scratch.extend_from_slice(&e.offset.to_le_bytes());
            }
            entries.clear();
        }
        let message_index_length = self.scratch.len() as u64;
        self.emit_scratch()?;
        self.chunk_indexes.push(ChunkIndex {
            message_start_time: header.message_start_time,
            message_end_time: header.message_end_time,
            chunk_start_offset,
            chunk_length,
            message_index_offsets: offsets,
            message_index_length,
            compression: header.compression,
            compressed_size: header.compressed_size,
            uncompressed_size: header.uncompressed_size,
        });
        self.stats.chunk_count += 1;
        self.chunk.clear();
        (self.chunk_start, self.chunk_end) = (u64::MAX, 0);
        Ok(())
    }

    /// Ends the open chunk and flushes `out`: the file then ends at a record boundary,
    /// [`position`](Self::position).
    pub(crate) fn flush(&mut self) -> io::Result<()> {
        self.end_chunk()?;
        self.out.flush()
    }

    /// Ends the data section and writes the summary, the footer and the magic.
    pub(crate) fn close(&mut self) -> io::Result<()> {
        self.end_chunk()?;
        let mut buf = Vec::new();
        record(&mut buf, op::DATA_END, &DataEnd::default())?;
        self.emit(&buf)?;
        let summary_start = self.pos;
        let mut s = Vec::new();
        let mut groups = Vec::new();
        let mut group = |s: &mut Vec<u8>, opcode: u8, start: usize| {
            if s.len() > start {
                groups.push(SummaryOffset {
                    group_opcode: opcode,
                    group_start: summary_start + start as u64,
                    group_length: (s.len() - start) as u64,
                });
            }
        };
        let start = s.len();
        for schema in &self.schemas {
            Self::schema_record(&mut s, schema)?;
        }
        group(&mut s, op::SCHEMA, start);
        let start = s.len();
        for c in &self.channels {
            record(&mut s, op::CHANNEL, c)?;
        }
        group(&mut s, op::CHANNEL, start);
        let start = s.len();
        let mut stats = self.stats.clone();
        stats.schema_count = self.schemas.len() as u16;
        stats.channel_count = self.channels.len() as u32;
        record(&mut s, op::STATISTICS, &stats)?;
        group(&mut s, op::STATISTICS, start);
        let start = s.len();
        for c in &self.chunk_indexes {
            record(&mut s, op::CHUNK_INDEX, c)?;
        }
        group(&mut s, op::CHUNK_INDEX, start);
        let start = s.len();
        for a in &self.attachment_indexes {
            record(&mut s, op::ATTACHMENT_INDEX, a)?;
        }
        group(&mut s, op::ATTACHMENT_INDEX, start);
        let start = s.len();
        for m in &self.metadata_indexes {
            record(&mut s, op::METADATA_INDEX, m)?;
        }
        group(&mut s, op::METADATA_INDEX, start);
        let summary_offset_start = summary_start + s.len() as u64;
        for g in &groups {
            record(&mut s, op::SUMMARY_OFFSET, g)?;
        }
        // The footer: its CRC covers the summary and the footer up to the CRC.
        s.push(op::FOOTER);
        s.extend_from_slice(&20u64.to_le_bytes());
        s.extend_from_slice(&summary_start.to_le_bytes());
        s.extend_from_slice(&summary_offset_start.to_le_bytes());
        let crc = crc32fast::hash(&s);
        s.extend_from_slice(&crc.to_le_bytes());
        s.extend_from_slice(mcap::MAGIC);
        self.emit(&s)?;
        self.out.flush()
    }
}
