//! [`McapOut`]: the MCAP file format written directly (spec: mcap.dev/spec), chunked, indexed
//! and with a summary, as the mcap crate's `Writer` writes it, at a fraction of its cost per
//! message: a message is one 31-byte header and a copy into the open chunk's buffer (the crate's
//! writer makes a dozen small writes through three layers of writers for each), and a chunk is
//! compressed in one call when it closes.
//!
//! No chunk is ever closed without a message in it: schema and channel records wait until a
//! message follows them, and go into that message's chunk; those that no message follows are
//! never written (nor summarized).

use mcap::records::{Channel, MessageHeader, Metadata};
use mcap::Attachment;
use std::collections::BTreeMap;
use std::io::{Seek, Write};
use std::sync::mpsc::{sync_channel, Receiver, SyncSender};

use super::RecordError;

const MAGIC: &[u8; 8] = b"\x89MCAP0\r\n";

mod op {
    pub const HEADER: u8 = 0x01;
    pub const FOOTER: u8 = 0x02;
    pub const SCHEMA: u8 = 0x03;
    pub const CHANNEL: u8 = 0x04;
    pub const MESSAGE: u8 = 0x05;
    pub const CHUNK: u8 = 0x06;
    pub const MESSAGE_INDEX: u8 = 0x07;
    pub const CHUNK_INDEX: u8 = 0x08;
    pub const ATTACHMENT: u8 = 0x09;
    pub const ATTACHMENT_INDEX: u8 = 0x0A;
    pub const STATISTICS: u8 = 0x0B;
    pub const METADATA: u8 = 0x0C;
    pub const METADATA_INDEX: u8 = 0x0D;
    pub const SUMMARY_OFFSET: u8 = 0x0E;
    pub const DATA_END: u8 = 0x0F;
}

/// Little-endian MCAP primitives appended to a byte buffer.
trait Put {
    fn u8(&mut self, v: u8);
    fn u16(&mut self, v: u16);
    fn u32(&mut self, v: u32);
    fn u64(&mut self, v: u64);
    fn str(&mut self, s: &str);
    /// Opens a record: its opcode and a length to patch with [`Put::end_record`].
    fn record(&mut self, op: u8) -> usize;
    fn end_record(&mut self, start: usize);
    /// Opens a u32-length-prefixed field (a map or array) to patch with [`Put::end_u32`].
    fn begin_u32(&mut self) -> usize;
    fn end_u32(&mut self, start: usize);
    fn string_map(&mut self, m: &BTreeMap<String, String>);
}

impl Put for Vec<u8> {
    fn u8(&mut self, v: u8) {
        self.push(v);
    }
    fn u16(&mut self, v: u16) {
        self.extend_from_slice(&v.to_le_bytes());
    }
    fn u32(&mut self, v: u32) {
        self.extend_from_slice(&v.to_le_bytes());
    }
    fn u64(&mut self, v: u64) {
        self.extend_from_slice(&v.to_le_bytes());
    }
    fn str(&mut self, s: &str) {
        self.u32(s.len() as u32);
        self.extend_from_slice(s.as_bytes());
    }
    fn record(&mut self, op: u8) -> usize {
        self.push(op);
        self.u64(0);
        self.len()
    }
    fn end_record(&mut self, start: usize) {
        let len = (self.len() - start) as u64;
        self[start - 8..start].copy_from_slice(&len.to_le_bytes());
    }
    fn begin_u32(&mut self) -> usize {
        self.u32(0);
        self.len()
    }
    fn end_u32(&mut self, start: usize) {
        let len = (self.len() - start) as u32;
        self[start - 4..start].copy_from_slice(&len.to_le_bytes());
    }
    fn string_map(&mut self, m: &BTreeMap<String, String>) {
        let s = self.begin_u32();
        for (k, v) in m {
            self.str(k);
            self.str(v);
        }
        self.end_u32(s);
    }
}

/// How chunks are compressed: zstd at a level, or not at all.
pub(super) type Level = Option<i32>;

struct ChunkIndex {
    start: u64,
    length: u64,
    time: (u64, u64),
    index_offsets: Vec<(u16, u64)>,
    index_length: u64,
    compressed: u64,
    uncompressed: u64,
}

/// A closed chunk on its way to compression: its records, its message indexes (per channel id)
/// and a buffer for the compressed bytes.
struct Job {
    time: (u64, u64),
    index: Vec<Vec<(u64, u64)>>,
    chunk: Vec<u8>,
    out: Vec<u8>,
}

/// A compressed chunk: the job, its records' CRC, and whether `out` holds them compressed.
struct Done {
    job: Job,
    crc: u32,
    zstd: bool,
}

/// Compresses `job.chunk` into `job.out` (with `z`; left uncompressed without).
fn compress(
    z: Option<&mut zstd::bulk::Compressor<'static>>,
    mut job: Job,
) -> std::io::Result<Done> {
    let crc = crc32fast::hash(&job.chunk);
    let zstd = z.is_some();
    if let Some(z) = z {
        job.out.clear();
        job.out
            .reserve(zstd::zstd_safe::compress_bound(job.chunk.len()));
        z.compress_to_buffer(&job.chunk, &mut job.out)?;
    }
    Ok(Done { job, crc, zstd })
}

/// A thread that compresses each closed chunk while the next one fills.
struct Aside {
    tx: SyncSender<Job>,
    rx: Receiver<std::io::Result<Done>>,
    /// A chunk was handed over and not yet written.
    pending: bool,
}

impl Aside {
    fn spawn(level: i32) -> Result<Self, RecordError> {
        let mut z = zstd::bulk::Compressor::new(level)?;
        let (tx, jobs) = sync_channel::<Job>(1);
        let (done, rx) = sync_channel(1);
        std::thread::Builder::new()
            .name("quadsim-zstd".into())
            .spawn(move || {
                for job in jobs {
                    if done.send(compress(Some(&mut z), job)).is_err() {
                        break;
                    }
                }
            })?;
        Ok(Aside {
            tx,
            rx,
            pending: false,
        })
    }
}

fn compressor_gone() -> RecordError {
    RecordError::Io(std::io::Error::other("the chunk compressor thread stopped"))
}

/// The file: everything written to it goes through [`File::emit`].
struct File<W: Write + Seek> {
    w: W,
    /// Bytes written to `w` so far (the offset of the next record).
    pos: u64,
    /// CRC of everything written before the data end record.
    crc: crc32fast::Hasher,
}

impl<W: Write + Seek> File<W> {
    /// Writes `b` to the file, counted in the data section's CRC.
    fn emit(&mut self, b: &[u8]) -> Result<(), RecordError> {
        self.w.write_all(b)?;
        self.crc.update(b);
        self.pos += b.len() as u64;
        Ok(())
    }
}

/// How closed chunks are compressed: on this thread (`zstd`), beside it (`aside`), or neither
/// (uncompressed).
struct Compression {
    /// The compressor, when chunks are compressed on this thread.
    zstd: Option<zstd::bulk::Compressor<'static>>,
    /// The compressor thread, when they are compressed beside it.
    aside: Option<Aside>,
}

/// The chunk being filled.
#[derive(Default)]
struct OpenChunk {
    /// Its records (uncompressed); empty when no chunk is open.
    records: Vec<u8>,
    /// The first and last log time of its messages; `None` when no chunk is open.
    time: Option<(u64, u64)>,
    /// Per channel id: (log_time, offset in `records`) of each of its messages.
    index: Vec<Vec<(u64, u64)>>,
}

/// The buffers of the last chunk written, for the next one, and one for building records.
#[derive(Default)]
struct Spare {
    chunk: Vec<u8>,
    out: Vec<u8>,
    index: Vec<Vec<(u64, u64)>>,
    scratch: Vec<u8>,
}

/// Schema and channel records no message has followed yet.
#[derive(Default)]
struct Held {
    /// All of them, in order, as they go into the next chunk.
    records: Vec<u8>,
    schemas: Vec<Vec<u8>>,
    channels: Vec<(u16, Vec<u8>)>,
}

/// An attachment, as its summary index names it.
struct AttachmentEntry {
    offset: u64,
    length: u64,
    log_time: u64,
    create_time: u64,
    data_size: u64,
    name: String,
    media_type: String,
}

/// What the summary is made of, gathered as the file is written.
#[derive(Default)]
struct Gathered {
    /// Schema and channel records written.
    schemas: Vec<Vec<u8>>,
    channels: Vec<Vec<u8>>,
    chunks: Vec<ChunkIndex>,
    attachments: Vec<AttachmentEntry>,
    /// (offset, length, name) of each metadata record.
    metadata: Vec<(u64, u64, String)>,
    messages: u64,
    /// The first and last log time of all messages written in chunks.
    time: Option<(u64, u64)>,
    per_channel: BTreeMap<u16, u64>,
}

/// An MCAP writer over `W`: [`McapOut::finish`] writes the summary.
pub(super) struct McapOut<W: Write + Seek> {
    file: File<W>,
    chunk_size: usize,
    compression: Compression,
    open: OpenChunk,
    spare: Spare,
    held: Held,
    summary: Gathered,
}

impl<W: Write + Seek> McapOut<W> {
    /// Writes the magic and the header record.
    pub(super) fn new(
        w: W,
        profile: &str,
        library: &str,
        chunk_size: u64,
        level: Level,
        aside: bool,
    ) -> Result<Self, RecordError> {
        let (zstd, aside) = match level {
            Some(l) if aside => (None, Some(Aside::spawn(l)?)),
            Some(l) => (Some(zstd::bulk::Compressor::new(l)?), None),
            None => (None, None),
        };
        let mut out = McapOut {
            file: File {
                w,
                pos: 0,
                crc: crc32fast::Hasher::new(),
            },
            chunk_size: chunk_size as usize,
            compression: Compression { zstd, aside },
            open: OpenChunk::default(),
            spare: Spare::default(),
            held: Held::default(),
            summary: Gathered::default(),
        };
        let mut b = MAGIC.to_vec();
        let r = b.record(op::HEADER);
        b.str(profile);
        b.str(library);
        b.end_record(r);
        out.file.emit(&b)?;
        Ok(out)
    }

    pub(super) fn schema(
        &mut self,
        id: u16,
        name: &str,
        encoding: &str,
        data: &[u8],
    ) -> Result<(), RecordError> {
        let mut b = Vec::new();
        let r = b.record(op::SCHEMA);
        b.u16(id);
        b.str(name);
        b.str(encoding);
        b.u32(data.len() as u32);
        b.extend_from_slice(data);
        b.end_record(r);
        self.held.records.extend_from_slice(&b);
        self.held.schemas.push(b);
        Ok(())
    }

    pub(super) fn channel(&mut self, c: Channel) -> Result<(), RecordError> {
        let mut b = Vec::new();
        let r = b.record(op::CHANNEL);
        b.u16(c.id);
        b.u16(c.schema_id);
        b.str(&c.topic);
        b.str(&c.message_encoding);
        b.string_map(&c.metadata);
        b.end_record(r);
        self.held.records.extend_from_slice(&b);
        self.held.channels.push((c.id, b));
        Ok(())
    }

    /// Writes the held records, then the message, into the open chunk (or a new one).
    pub(super) fn message(&mut self, h: &MessageHeader, data: &[u8]) -> Result<(), RecordError> {
        if !self.held.records.is_empty() {
            self.open.records.extend_from_slice(&self.held.records);
            self.held.records.clear();
            self.summary.schemas.append(&mut self.held.schemas);
            for (id, c) in self.held.channels.drain(..) {
                let id = usize::from(id);
                if self.open.index.len() <= id {
                    self.open.index.resize_with(id + 1, Vec::new);
                }
                self.summary.channels.push(c);
            }
        }
        let slot = self
            .open
            .index
            .get_mut(usize::from(h.channel_id))
            .ok_or(RecordError::UnknownChannel(h.channel_id))?;
        slot.push((h.log_time, self.open.records.len() as u64));
        let c = &mut self.open.records;
        c.reserve(31 + data.len());
        c.push(op::MESSAGE);
        c.u64(22 + data.len() as u64);
        c.u16(h.channel_id);
        c.u32(h.sequence);
        c.u64(h.log_time);
        c.u64(h.publish_time);
        c.extend_from_slice(data);
        let t = h.log_time;
        self.open.time = Some(self.open.time.map_or((t, t), |(a, b)| (a.min(t), b.max(t))));
        self.summary.messages += 1;
        *self.summary.per_channel.entry(h.channel_id).or_insert(0) += 1;
        if self.open.records.len() >= self.chunk_size {
            self.close_chunk()?;
        }
        Ok(())
    }

    /// Closes the open chunk (if any): compresses and writes it, or, with a compressor thread,
    /// hands it over and writes the one handed over before (if any), which is then done.
    fn close_chunk(&mut self) -> Result<(), RecordError> {
        let Some(time) = self.open.time.take() else {
            return Ok(());
        };
        self.write_pending()?;
        let n = self.open.index.len();
        let index = std::mem::replace(&mut self.open.index, std::mem::take(&mut self.spare.index));
        self.open.index.resize_with(n, Vec::new);
        let job = Job {
            time,
            index,
            chunk: std::mem::replace(
                &mut self.open.records,
                std::mem::take(&mut self.spare.chunk),
            ),
            out: std::mem::take(&mut self.spare.out),
        };
        match &mut self.compression.aside {
            Some(a) => {
                a.tx.send(job).map_err(|_| compressor_gone())?;
                a.pending = true;
                Ok(())
            }
            None => {
                let done = compress(self.compression.zstd.as_mut(), job)?;
                self.write_chunk(done)
            }
        }
    }

    /// Waits for the chunk the compressor thread holds (if any) and writes it.
    fn write_pending(&mut self) -> Result<(), RecordError> {
        let Some(a) = self.compression.aside.as_mut().filter(|a| a.pending) else {
            return Ok(());
        };
        a.pending = false;
        let done = a.rx.recv().map_err(|_| compressor_gone())??;
        self.write_chunk(done)
    }

    /// Writes a compressed chunk and its message indexes, keeping its buffers for the next.
    fn write_chunk(&mut self, mut d: Done) -> Result<(), RecordError> {
        let uncompressed = d.job.chunk.len() as u64;
        let (name, body) = if d.zstd {
            ("zstd", &d.job.out)
        } else {
            ("", &d.job.chunk)
        };
        let compressed = body.len() as u64;
        let time = d.job.time;
        let start = self.file.pos;
        let mut b = std::mem::take(&mut self.spare.scratch);
        b.clear();
        let r = b.record(op::CHUNK);
        b.u64(time.0);
        b.u64(time.1);
        b.u64(uncompressed);
        b.u32(d.crc);
        b.str(name);
        b.u64(compressed);
        // The record's length counts the body, written after the header without a copy.
        let len = (b.len() - r) as u64 + compressed;
        b[r - 8..r].copy_from_slice(&len.to_le_bytes());
        let mut written = self.file.emit(&b).and_then(|()| self.file.emit(body));
        let length = self.file.pos - start;
        // Message indexes, by channel id.
        b.clear();
        let mut index_offsets = Vec::new();
        for (id, entries) in d.job.index.iter_mut().enumerate() {
            if entries.is_empty() {
                continue;
            }
            index_offsets.push((id as u16, self.file.pos + b.len() as u64));
            let r = b.record(op::MESSAGE_INDEX);
            b.u16(id as u16);
            b.u32((entries.len() * 16) as u32);
            for &(t, off) in entries.iter() {
                b.u64(t);
                b.u64(off);
            }
            b.end_record(r);
            entries.clear();
        }
        let index_length = b.len() as u64;
        if written.is_ok() {
            written = self.file.emit(&b);
        }
        self.spare.scratch = b;
        d.job.chunk.clear();
        self.spare.chunk = d.job.chunk;
        self.spare.out = d.job.out;
        self.spare.index = d.job.index;
        written?;
        self.summary.chunks.push(ChunkIndex {
            start,
            length,
            time,
            index_offsets,
            index_length,
            compressed,
            uncompressed,
        });
        self.summary.time = Some(match self.summary.time {
            None => time,
            Some((a, b)) => (a.min(time.0), b.max(time.1)),
        });
        Ok(())
    }

    pub(super) fn metadata(&mut self, m: &Metadata) -> Result<(), RecordError> {
        self.close_chunk()?;
        self.write_pending()?;
        let mut b = Vec::new();
        let r = b.record(op::METADATA);
        b.str(&m.name);
        b.string_map(&m.metadata);
        b.end_record(r);
        self.summary
            .metadata
            .push((self.file.pos, b.len() as u64, m.name.clone()));
        self.file.emit(&b)
    }

    pub(super) fn attach(&mut self, a: &Attachment) -> Result<(), RecordError> {
        self.close_chunk()?;
        self.write_pending()?;
        let mut b = Vec::new();
        let r = b.record(op::ATTACHMENT);
        b.u64(a.log_time);
        b.u64(a.create_time);
        b.str(&a.name);
        b.str(&a.media_type);
        b.u64(a.data.len() as u64);
        b.extend_from_slice(&a.data);
        let crc = crc32fast::hash(&b[r..]);
        b.u32(crc);
        b.end_record(r);
        self.summary.attachments.push(AttachmentEntry {
            offset: self.file.pos,
            length: b.len() as u64,
            log_time: a.log_time,
            create_time: a.create_time,
            data_size: a.data.len() as u64,
            name: a.name.clone(),
            media_type: a.media_type.clone(),
        });
        self.file.emit(&b)
    }

    /// Closes the open chunk (if any) and flushes the file.
    pub(super) fn flush(&mut self) -> Result<(), RecordError> {
        self.close_chunk()?;
        self.write_pending()?;
        self.file.w.flush()?;
        Ok(())
    }

    /// Writes the data end record, the summary (schemas, channels, statistics, chunk,
    /// attachment and metadata indexes, summary offsets) and the footer; returns the writer.
    pub(super) fn finish(mut self) -> Result<W, RecordError> {
        self.close_chunk()?;
        self.write_pending()?;
        let mut b = Vec::new();
        let r = b.record(op::DATA_END);
        b.u32(self.file.crc.clone().finalize());
        b.end_record(r);
        self.file.emit(&b)?;
        let compressed = self.compression.zstd.is_some() || self.compression.aside.is_some();
        let s = self.summary.bytes(self.file.pos, compressed);
        self.file.w.write_all(&s)?;
        self.file.w.flush()?;
        Ok(self.file.w)
    }
}

impl Gathered {
    /// The summary section, its summary offsets and the footer, for a summary that starts at
    /// `summary_start` in the file.
    fn bytes(&self, summary_start: u64, compressed: bool) -> Vec<u8> {
        let mut s = Vec::new();
        // (opcode, start in `s`, length) of each group of records, for the summary offsets.
        let mut groups = Vec::new();
        let mut group = |s: &mut Vec<u8>, opcode: u8, write: &dyn Fn(&mut Vec<u8>)| {
            let start = s.len();
            write(s);
            if s.len() > start {
                groups.push((opcode, start, s.len() - start));
            }
        };
        group(&mut s, op::SCHEMA, &|s| {
            s.extend(self.schemas.iter().flatten())
        });
        group(&mut s, op::CHANNEL, &|s| {
            s.extend(self.channels.iter().flatten())
        });
        group(&mut s, op::STATISTICS, &|s| self.statistics(s));
        group(&mut s, op::CHUNK_INDEX, &|s| {
            self.chunk_indexes(s, compressed)
        });
        group(&mut s, op::ATTACHMENT_INDEX, &|s| {
            self.attachment_indexes(s)
        });
        group(&mut s, op::METADATA_INDEX, &|s| self.metadata_indexes(s));
        let summary_offset_start = summary_start + s.len() as u64;
        for (opcode, start, len) in groups {
            let r = s.record(op::SUMMARY_OFFSET);
            s.u8(opcode);
            s.u64(summary_start + start as u64);
            s.u64(len as u64);
            s.end_record(r);
        }
        // The footer's CRC covers the summary up to its own field.
        s.u8(op::FOOTER);
        s.u64(8 + 8 + 4);
        s.u64(summary_start);
        s.u64(summary_offset_start);
        let crc = crc32fast::hash(&s);
        s.u32(crc);
        s.extend_from_slice(MAGIC);
        s
    }

    fn statistics(&self, s: &mut Vec<u8>) {
        let r = s.record(op::STATISTICS);
        s.u64(self.messages);
        s.u16(self.schemas.len() as u16);
        s.u32(self.channels.len() as u32);
        s.u32(self.attachments.len() as u32);
        s.u32(self.metadata.len() as u32);
        s.u32(self.chunks.len() as u32);
        let (t0, t1) = self.time.unwrap_or((0, 0));
        s.u64(t0);
        s.u64(t1);
        let m = s.begin_u32();
        for (&id, &n) in &self.per_channel {
            s.u16(id);
            s.u64(n);
        }
        s.end_u32(m);
        s.end_record(r);
    }

    fn chunk_indexes(&self, s: &mut Vec<u8>, compressed: bool) {
        for c in &self.chunks {
            let r = s.record(op::CHUNK_INDEX);
            s.u64(c.time.0);
            s.u64(c.time.1);
            s.u64(c.start);
            s.u64(c.length);
            let m = s.begin_u32();
            for &(id, off) in &c.index_offsets {
                s.u16(id);
                s.u64(off);
            }
            s.end_u32(m);
            s.u64(c.index_length);
            s.str(if compressed { "zstd" } else { "" });
            s.u64(c.compressed);
            s.u64(c.uncompressed);
            s.end_record(r);
        }
    }

    fn attachment_indexes(&self, s: &mut Vec<u8>) {
        for a in &self.attachments {
            let r = s.record(op::ATTACHMENT_INDEX);
            s.u64(a.offset);
            s.u64(a.length);
            s.u64(a.log_time);
            s.u64(a.create_time);
            s.u64(a.data_size);
            s.str(&a.name);
            s.str(&a.media_type);
            s.end_record(r);
        }
    }

    fn metadata_indexes(&self, s: &mut Vec<u8>) {
        for (offset, length, name) in &self.metadata {
            let r = s.record(op::METADATA_INDEX);
            s.u64(*offset);
            s.u64(*length);
            s.str(name);
            s.end_record(r);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::borrow::Cow;
    use std::io::Cursor;

    /// Two channels, messages across several chunks (small chunk size) and flushes, metadata
    /// and an attachment between them: every index and CRC checks out with the mcap crate's
    /// reader and by hand.
    fn file(level: Level, aside: bool) -> Vec<u8> {
        let mut out =
            McapOut::new(Cursor::new(Vec::new()), "ros2", "test", 4096, level, aside).unwrap();
        out.schema(1, "pkg/msg/T", "ros2msg", b"int32 a").unwrap();
        for id in [1u16, 2] {
            out.channel(Channel {
                id,
                schema_id: 1,
                topic: format!("/t{id}"),
                message_encoding: "cdr".into(),
                metadata: BTreeMap::from([("k".into(), "v".into())]),
            })
            .unwrap();
        }
        for k in 0..1000u64 {
            let h = MessageHeader {
                channel_id: 1 + (k % 2) as u16,
                sequence: k as u32,
                log_time: k * 10,
                publish_time: k * 10 + 1,
            };
            out.message(&h, &[k as u8; 40]).unwrap();
            if k == 500 {
                out.metadata(&Metadata {
                    name: "mid".into(),
                    metadata: BTreeMap::from([("a".into(), "b".into())]),
                })
                .unwrap();
                out.attach(&Attachment {
                    log_time: 5,
                    create_time: 6,
                    name: "a.txt".into(),
                    media_type: "text/plain".into(),
                    data: Cow::Borrowed(b"hello"),
                })
                .unwrap();
            }
            if k % 300 == 0 {
                out.flush().unwrap();
            }
        }
        out.finish().unwrap().into_inner()
    }

    #[test]
    fn indexes_statistics_and_crcs_check_out() {
        for (level, aside) in [(Some(-3), false), (Some(1), true), (None, false)] {
            let bytes = file(level, aside);
            let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
            let stats = summary.stats.as_ref().unwrap();
            assert_eq!(stats.message_count, 1000);
            assert_eq!(
                stats.channel_message_counts,
                BTreeMap::from([(1, 500), (2, 500)])
            );
            assert_eq!(
                (stats.message_start_time, stats.message_end_time),
                (0, 9990)
            );
            assert_eq!(stats.chunk_count as usize, summary.chunk_indexes.len());
            assert!(summary.chunk_indexes.len() > 5, "{level:?}");
            assert_eq!((stats.schema_count, stats.channel_count), (1, 2));
            // Each chunk's messages, through its index and through its message indexes.
            let mut n = 0;
            for ci in &summary.chunk_indexes {
                let msgs: Vec<_> = summary
                    .stream_chunk(&bytes, ci)
                    .unwrap()
                    .map(|m| m.unwrap())
                    .collect();
                let indexed: usize = summary
                    .read_message_indexes(&bytes, ci)
                    .unwrap()
                    .values()
                    .map(Vec::len)
                    .sum();
                assert_eq!(indexed, msgs.len());
                let first = msgs.first().unwrap();
                assert_eq!(ci.message_start_time, first.log_time);
                assert_eq!(first.publish_time, first.log_time + 1);
                n += msgs.len();
            }
            assert_eq!(n, 1000);
            let a = mcap::read::attachment(&bytes, &summary.attachment_indexes[0]).unwrap();
            assert_eq!((&*a.data, a.name.as_str()), (&b"hello"[..], "a.txt"));
            let m = mcap::read::metadata(&bytes, &summary.metadata_indexes[0]).unwrap();
            assert_eq!(m.name, "mid");
            // The data section's CRC (in the data end record, just before the summary) and the
            // summary's (in the footer).
            let footer = mcap::read::footer(&bytes).unwrap();
            let data_end = footer.summary_start as usize - 13;
            assert_eq!(bytes[data_end], op::DATA_END);
            let crc = u32::from_le_bytes(bytes[data_end + 9..data_end + 13].try_into().unwrap());
            assert_eq!(crc, crc32fast::hash(&bytes[..data_end]));
            let footer_crc_at = bytes.len() - 8 - 4;
            assert_eq!(
                footer.summary_crc,
                crc32fast::hash(&bytes[footer.summary_start as usize..footer_crc_at])
            );
            // The linear reader (which checks chunk CRCs) reads every message in order.
            let seqs: Vec<u32> = mcap::MessageStream::new(&bytes)
                .unwrap()
                .map(|m| m.unwrap().sequence)
                .collect();
            assert_eq!(seqs, (0..1000).collect::<Vec<u32>>());
        }
    }
}
