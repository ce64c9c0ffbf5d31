//! A recording opened for streaming from a file (any `Read + Seek`), for the log tools: a 2 GB
//! recording must not need 2 GB of memory.
//!
//! [`Recording::open`] reads the header, then the summary by seeking ([`super::summary`]).
//! [`Recording::messages`] yields the messages in log-time order: with a summary, chunk by
//! chunk in the order of their first log time (from the chunk indexes), a chunk read only when
//! the next message could come from it, so what is resident is the chunks whose time ranges
//! overlap the current log time (one, for quadsim's files); without one (a file cut short), by a
//! linear streaming scan, each chunk's messages sorted and the chunks in file order (quadsim
//! writes them in log-time order), up to the first damaged record. Metadata and attachments come
//! from their indexes by seeking, or from a linear scan.

use mcap::records::{op, AttachmentHeader, ChunkIndex, Header, MessageHeader, Metadata, Record};
use mcap::sans_io::LinearReaderOptions;
use std::cmp::Reverse;
use std::collections::{BTreeMap, BinaryHeap, VecDeque};
use std::io::{Read, Seek, SeekFrom};
use std::sync::Arc;

use super::reader::{chunk_records, parse, records_from, Feed, ReadError, Records};
use super::summary::{read_summary, Summary};

/// A channel as the log tools use it: its topic, type (its schema's name) and metadata.
#[derive(Clone, Debug, PartialEq)]
pub struct ChannelInfo {
    pub id: u16,
    pub topic: String,
    /// The schema's name (`pkg/msg/Type`), empty when the schema is unknown.
    pub type_name: String,
    pub message_encoding: String,
    pub metadata: BTreeMap<String, String>,
}

/// One recorded message.
#[derive(Clone, Debug, PartialEq)]
pub struct Message {
    pub channel: Arc<ChannelInfo>,
    pub header: MessageHeader,
    /// The message as recorded (CDR, with its 4-byte encapsulation header).
    pub data: Vec<u8>,
}

/// A recording being read from `file`.
pub struct Recording<R> {
    file: R,
    len: u64,
    header: Header,
    summary: Option<Summary>,
}

impl<R: Read + Seek> Recording<R> {
    /// Opens the recording in `file`: its header record, and its summary when it has one
    /// (a summary that does not parse, or whose indexes point outside the data section or at
    /// overlapping bytes, is left unused, as if the file were cut short: so no byte of the
    /// file is read twice through the indexes).
    pub fn open(mut file: R) -> Result<Self, ReadError> {
        let len = file.seek(SeekFrom::End(0))?;
        file.seek(SeekFrom::Start(0))?;
        let header = match records_from(&mut file, len).next() {
            Some(Ok(Record::Header(h))) => h,
            Some(Err(e)) => return Err(e),
            _ => return Err(mcap::McapError::BadMagic.into()),
        };
        let summary = match read_summary(&mut file, len) {
            Ok(s) => s.filter(Summary::indexes_are_sound),
            Err(ReadError::Io(e)) => return Err(e.into()),
            Err(_) => None,
        };
        Ok(Recording {
            file,
            len,
            header,
            summary,
        })
    }

    pub fn header(&self) -> &Header {
        &self.header
    }

    /// The summary, for a finalized file.
    pub fn summary(&self) -> Option<&Summary> {
        self.summary.as_ref()
    }

    /// The summary when its chunk indexes can serve the messages.
    fn indexed(&self) -> Option<&Summary> {
        self.summary.as_ref().filter(|s| {
            !s.chunk_indexes.is_empty()
                || s.statistics
                    .as_ref()
                    .is_some_and(|st| st.message_count == 0)
        })
    }

    /// Every record in file order, streamed from the start (see [`super::records`]).
    pub fn records(&mut self) -> Result<Records<&mut R>, ReadError> {
        self.file.seek(SeekFrom::Start(0))?;
        Ok(records_from(&mut self.file, self.len))
    }

    /// The channels by id: from the summary, or a linear scan of the data (up to its damage).
    pub fn channels(&mut self) -> Result<BTreeMap<u16, Arc<ChannelInfo>>, ReadError> {
        if let Some(s) = self.indexed() {
            return Ok(summary_channels(s));
        }
        let mut known = Known::default();
        for r in self.records()? {
            match r {
                Ok(Record::DataEnd(_)) | Err(_) => break,
                Ok(r) => known.learn(&r),
            }
        }
        Ok(known.channels)
    }

    /// The metadata records in file order: by their indexes, or a linear scan (up to the damage
    /// of a file cut short).
    pub fn metadata(&mut self) -> Result<Vec<Metadata>, ReadError> {
        let index = |s: &Summary| {
            s.metadata_indexes
                .iter()
                .map(|m| (m.offset, m.length))
                .collect()
        };
        self.indexed_or_scanned(index, |r| match r {
            Record::Metadata(m) => Some(m),
            _ => None,
        })
    }

    /// The attachments in file order: by their indexes, or a linear scan (up to the damage of a
    /// file cut short).
    pub fn attachments(&mut self) -> Result<Vec<(AttachmentHeader, Vec<u8>)>, ReadError> {
        let index = |s: &Summary| {
            s.attachment_indexes
                .iter()
                .map(|a| (a.offset, a.length))
                .collect()
        };
        self.indexed_or_scanned(index, |r| match r {
            Record::Attachment { header, data, .. } => Some((header, data.into_owned())),
            _ => None,
        })
    }

    /// The records `pick` takes: read at the (offset, length) the summary's `index` gives
    /// (another record there is a bad index), or found by a linear scan without a summary.
    fn indexed_or_scanned<T>(
        &mut self,
        index: impl FnOnce(&Summary) -> Vec<(u64, u64)>,
        mut pick: impl FnMut(Record<'static>) -> Option<T>,
    ) -> Result<Vec<T>, ReadError> {
        let Some(at) = self.summary.as_ref().map(index) else {
            return self.scan(pick);
        };
        at.into_iter()
            .map(|(offset, length)| {
                pick(self.record_at(offset, length)?).ok_or(mcap::McapError::BadIndex.into())
            })
            .collect()
    }

    /// The messages in log-time order (see the module doc). The iterator ends after its first
    /// error.
    pub fn messages(&mut self) -> Result<Messages<'_, R>, ReadError> {
        let len = self.len;
        let source = match self.summary.as_ref().filter(|_| self.indexed().is_some()) {
            Some(s) => {
                let mut chunks = s.chunk_indexes.clone();
                chunks.sort_by_key(|c| (c.message_start_time, c.chunk_start_offset));
                Source::Indexed {
                    file: &mut self.file,
                    len: s.summary_start.min(len),
                    channels: summary_channels(s),
                    chunks: chunks.into(),
                }
            }
            None => {
                self.file.seek(SeekFrom::Start(0))?;
                Source::Linear {
                    records: Box::new(records_from(&mut self.file, len)),
                    known: Known::default(),
                    held: None,
                    exhausted: false,
                }
            }
        };
        Ok(Messages {
            source,
            heap: BinaryHeap::new(),
            order: 0,
            error: None,
            done: false,
            peak: 0,
            resident: 0,
        })
    }

    /// The records of the data section matching `f`, by a linear scan up to its damage (a
    /// file cut short gives what it holds before the cut).
    fn scan<T>(
        &mut self,
        mut f: impl FnMut(Record<'static>) -> Option<T>,
    ) -> Result<Vec<T>, ReadError> {
        let mut out = Vec::new();
        for r in self.records()? {
            match r {
                Ok(Record::DataEnd(_)) | Err(_) => break,
                Ok(r) => out.extend(f(r)),
            }
        }
        Ok(out)
    }

    /// The record of `length` bytes at `offset` (an index's target).
    fn record_at(&mut self, offset: u64, length: u64) -> Result<Record<'static>, ReadError> {
        read_at(&mut self.file, self.len, offset, length, parse)
    }
}

/// `f(opcode, body)` of the record of `length` bytes at `offset` in `file`, whose first `len`
/// bytes may hold it.
fn read_at<R: Read + Seek, T>(
    file: &mut R,
    len: u64,
    offset: u64,
    length: u64,
    f: impl FnOnce(u8, &[u8]) -> Result<T, ReadError>,
) -> Result<T, ReadError> {
    if offset.checked_add(length).is_none_or(|end| end > len) {
        return Err(mcap::McapError::BadIndex.into());
    }
    file.seek(SeekFrom::Start(offset))?;
    let options = LinearReaderOptions::default()
        .with_skip_start_magic(true)
        .with_skip_end_magic(true)
        .with_emit_chunks(true)
        .with_record_length_limit(usize::try_from(length).unwrap_or(usize::MAX));
    Feed::new(file.take(length), length, options)
        .next(f)
        .unwrap_or_else(|| Err(mcap::McapError::BadIndex.into()))
}

fn summary_channels(s: &Summary) -> BTreeMap<u16, Arc<ChannelInfo>> {
    s.channels
        .values()
        .map(|c| {
            let type_name = s.schemas.get(&c.schema_id).map(|(h, _)| h.name.clone());
            (c.id, Arc::new(info(c, type_name.unwrap_or_default())))
        })
        .collect()
}

fn info(c: &mcap::records::Channel, type_name: String) -> ChannelInfo {
    ChannelInfo {
        id: c.id,
        topic: c.topic.clone(),
        type_name,
        message_encoding: c.message_encoding.clone(),
        metadata: c.metadata.clone(),
    }
}

/// Schemas and channels met so far in a linear scan.
#[derive(Default)]
struct Known {
    schemas: BTreeMap<u16, String>,
    channels: BTreeMap<u16, Arc<ChannelInfo>>,
}

impl Known {
    fn learn(&mut self, r: &Record<'_>) {
        match r {
            Record::Schema { header, .. } => {
                self.schemas.insert(header.id, header.name.clone());
            }
            Record::Channel(c) if !self.channels.contains_key(&c.id) => {
                let type_name = self.schemas.get(&c.schema_id).cloned().unwrap_or_default();
                self.channels.insert(c.id, Arc::new(info(c, type_name)));
            }
            _ => {}
        }
    }

    fn message(&self, header: MessageHeader, data: Vec<u8>) -> Option<Message> {
        let channel = self.channels.get(&header.channel_id)?.clone();
        Some(Message {
            channel,
            header,
            data,
        })
    }
}

/// Where the chunks come from.
enum Source<'a, R> {
    Indexed {
        file: &'a mut R,
        /// The end of the data section: no chunk reaches past it.
        len: u64,
        channels: BTreeMap<u16, Arc<ChannelInfo>>,
        /// Not yet read, by first log time.
        chunks: VecDeque<ChunkIndex>,
    },
    Linear {
        records: Box<Records<&'a mut R>>,
        known: Known,
        /// A record read past the end of the last chunk's messages, and its chunk.
        held: Option<(Record<'static>, Option<u64>)>,
        exhausted: bool,
    },
}

/// A message waiting in the merge, ordered by log time, then by the order it was read.
struct Pending(Message, u64);

impl PartialEq for Pending {
    fn eq(&self, other: &Self) -> bool {
        self.key() == other.key()
    }
}
impl Eq for Pending {}
impl PartialOrd for Pending {
    fn partial_cmp(&self, other: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(other))
    }
}
impl Ord for Pending {
    fn cmp(&self, other: &Self) -> std::cmp::Ordering {
        self.key().cmp(&other.key())
    }
}
impl Pending {
    fn key(&self) -> (u64, u64) {
        (self.0.header.log_time, self.1)
    }
}

/// The iterator of [`Recording::messages`].
pub struct Messages<'a, R> {
    source: Source<'a, R>,
    /// Messages read and not yet yielded: the chunks being merged.
    heap: BinaryHeap<Reverse<Pending>>,
    order: u64,
    /// Met while loading: yielded once the messages before it are.
    error: Option<ReadError>,
    /// No more chunks to load.
    done: bool,
    peak: usize,
    /// Bytes of message data held in the merge.
    resident: usize,
}

/// The most message bytes the merge holds for the sake of order [bytes]: past it (chunks
/// overlapping in time by this much, which quadsim never writes), messages go out as read.
pub const MERGE_LIMIT: usize = 256 << 20;

impl<R: Read + Seek> Messages<'_, R> {
    /// The most messages held at once so far (about one chunk's worth).
    pub fn peak_resident(&self) -> usize {
        self.peak
    }

    fn push(&mut self, m: Message) {
        self.resident += m.data.len();
        self.heap.push(Reverse(Pending(m, self.order)));
        self.order += 1;
    }

    /// Whether the next chunk may hold a message due before those held.
    fn need_chunk(&self) -> bool {
        match (self.heap.peek(), &self.source) {
            (None, _) => true,
            (Some(Reverse(p)), Source::Indexed { chunks, .. }) => {
                self.resident < MERGE_LIMIT
                    && chunks
                        .front()
                        .is_some_and(|c| c.message_start_time <= p.0.header.log_time)
            }
            (Some(_), Source::Linear { .. }) => false,
        }
    }

    /// Reads the next chunk into the heap; `false` when there is none.
    fn load(&mut self) -> Result<bool, ReadError> {
        let mut got = Vec::new();
        let (read, more) = match &mut self.source {
            Source::Indexed {
                file,
                len,
                channels,
                chunks,
            } => match chunks.pop_front() {
                None => (Ok(()), false),
                Some(c) => (read_chunk(file, *len, &c, channels, &mut got), true),
            },
            Source::Linear {
                records,
                known,
                held,
                exhausted,
            } => {
                let r = read_group(records, known, held, exhausted, &mut got);
                let more = !got.is_empty() || !*exhausted;
                (r, more)
            }
        };
        self.peak = self.peak.max(self.heap.len() + got.len());
        for m in got {
            self.push(m);
        }
        read.map(|()| more)
    }
}

/// The messages of the chunk that `index` points to, into `out` (those read before an error).
fn read_chunk<R: Read + Seek>(
    file: &mut R,
    len: u64,
    index: &ChunkIndex,
    channels: &BTreeMap<u16, Arc<ChannelInfo>>,
    out: &mut Vec<Message>,
) -> Result<(), ReadError> {
    let mut feed = read_at(
        file,
        len,
        index.chunk_start_offset,
        index.chunk_length,
        |opcode, body| match opcode {
            op::CHUNK => chunk_records(body),
            _ => Err(mcap::McapError::BadIndex.into()),
        },
    )?;
    while let Some(r) = feed.next(parse) {
        match r {
            Ok(Record::Message { header, data }) => {
                if let Some(channel) = channels.get(&header.channel_id) {
                    out.push(Message {
                        channel: channel.clone(),
                        header,
                        data: data.into_owned(),
                    });
                }
            }
            Ok(_) => {}
            Err(ReadError::Mcap(mcap::McapError::UnexpectedEof)) => {
                return Err(mcap::McapError::UnexpectedEoc.into())
            }
            Err(e) => return Err(e),
        }
    }
    Ok(())
}

/// The messages of the next chunk in file order (or of the next run of messages outside any
/// chunk), into `out`; stops at the data end, the end of the file or the first error.
fn read_group<R: Read>(
    records: &mut Records<R>,
    known: &mut Known,
    held: &mut Option<(Record<'static>, Option<u64>)>,
    exhausted: &mut bool,
    out: &mut Vec<Message>,
) -> Result<(), ReadError> {
    let mut group = None;
    while !*exhausted {
        let (r, chunk) = match held.take() {
            Some(held) => held,
            None => match records.next() {
                None => {
                    *exhausted = true;
                    break;
                }
                Some(Err(e)) => {
                    *exhausted = true;
                    return Err(e);
                }
                Some(Ok(r)) => (r, records.chunk()),
            },
        };
        match r {
            Record::Message { header, data } => match group {
                Some(g) if g != chunk => {
                    *held = Some((Record::Message { header, data }, chunk));
                    break;
                }
                _ => {
                    group = Some(chunk);
                    out.extend(known.message(header, data.into_owned()));
                }
            },
            Record::DataEnd(_) => *exhausted = true,
            r => known.learn(&r),
        }
    }
    Ok(())
}

impl<R: Read + Seek> Iterator for Messages<'_, R> {
    type Item = Result<Message, ReadError>;

    fn next(&mut self) -> Option<Self::Item> {
        loop {
            if !self.done && self.error.is_none() && self.need_chunk() {
                match self.load() {
                    Ok(true) => {}
                    Ok(false) => self.done = true,
                    Err(e) => self.error = Some(e),
                }
                continue;
            }
            if let Some(Reverse(p)) = self.heap.pop() {
                self.resident -= p.0.data.len();
                return Some(Ok(p.0));
            }
            self.done = true;
            return self.error.take().map(Err);
        }
    }
}

#[cfg(test)]
#[path = "stream_tests.rs"]
mod tests;
