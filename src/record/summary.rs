//! A finalized recording's summary, read by seeking: the footer at the end of the file names
//! where the summary section starts, and that section alone is read (schemas, channels,
//! statistics, chunk, metadata and attachment indexes), through the same length-checked record
//! parsing as the data ([`super::reader`]). A file without footer or summary (cut short) has
//! none: its readers fall back to a linear scan.

use mcap::records::{
    op, AttachmentIndex, Channel, ChunkIndex, MetadataIndex, Record, SchemaHeader, Statistics,
};
use mcap::sans_io::LinearReaderOptions;
use std::collections::BTreeMap;
use std::io::{Read, Seek, SeekFrom};

use super::reader::{parse, Feed, ReadError};

/// The MCAP magic, at both ends of a finalized file.
pub(super) const MAGIC: &[u8; 8] = b"\x89MCAP0\r\n";
/// The footer record (opcode, length, three fields) and the end magic.
const TAIL_LEN: u64 = 1 + 8 + 20 + 8;

/// What a finalized recording's summary section holds.
#[derive(Clone, Debug, Default)]
pub struct Summary {
    /// By id: header and `ros2msg` text.
    pub schemas: BTreeMap<u16, (SchemaHeader, Vec<u8>)>,
    pub channels: BTreeMap<u16, Channel>,
    pub statistics: Option<Statistics>,
    /// In file order.
    pub chunk_indexes: Vec<ChunkIndex>,
    pub metadata_indexes: Vec<MetadataIndex>,
    pub attachment_indexes: Vec<AttachmentIndex>,
    /// Where the summary section starts: the end of the data section [bytes].
    pub summary_start: u64,
}

impl Summary {
    /// Whether every chunk, metadata and attachment index points inside the data section
    /// (after the start magic, before `summary_start`) and no two at overlapping bytes.
    pub fn indexes_are_sound(&self) -> bool {
        let mut ranges: Vec<(u64, u64)> = (self.chunk_indexes.iter())
            .map(|c| (c.chunk_start_offset, c.chunk_length))
            .chain(self.metadata_indexes.iter().map(|m| (m.offset, m.length)))
            .chain(self.attachment_indexes.iter().map(|a| (a.offset, a.length)))
            .collect();
        ranges.sort_unstable();
        let mut free_from = MAGIC.len() as u64;
        for (offset, length) in ranges {
            match offset.checked_add(length) {
                Some(end) if offset >= free_from && end <= self.summary_start => free_from = end,
                _ => return false,
            }
        }
        true
    }
}

/// The summary of the `len`-byte recording in `file`, or `None` when it has no footer or an
/// empty summary (a file cut short, or written without one).
pub fn read_summary<R: Read + Seek>(file: &mut R, len: u64) -> Result<Option<Summary>, ReadError> {
    if len < MAGIC.len() as u64 + TAIL_LEN {
        return Ok(None);
    }
    file.seek(SeekFrom::Start(len - TAIL_LEN))?;
    let mut tail = [0u8; TAIL_LEN as usize];
    file.read_exact(&mut tail)?;
    let u64_at = |at: usize| {
        let mut b = [0u8; 8];
        b.copy_from_slice(&tail[at..at + 8]);
        u64::from_le_bytes(b)
    };
    if tail[0] != op::FOOTER || u64_at(1) != 20 || &tail[29..] != MAGIC {
        return Ok(None);
    }
    let start = u64_at(9);
    let footer_at = len - TAIL_LEN;
    if start == 0 {
        return Ok(None);
    }
    if start < MAGIC.len() as u64 || start > footer_at {
        return Err(mcap::McapError::BadFooter.into());
    }
    file.seek(SeekFrom::Start(start))?;
    let section = footer_at - start;
    // Chunks emitted whole (a summary holds none; a damaged one may): the reader's own chunk
    // handling is the one that underflows (see super::reader).
    let options = LinearReaderOptions::default()
        .with_skip_start_magic(true)
        .with_skip_end_magic(true)
        .with_emit_chunks(true)
        .with_record_length_limit(usize::try_from(section).unwrap_or(usize::MAX));
    let mut feed = Feed::new(file.take(section), section, options);
    let mut s = Summary {
        summary_start: start,
        ..Summary::default()
    };
    while let Some(r) = feed.next(parse) {
        match r? {
            Record::Schema { header, data } => {
                s.schemas.insert(header.id, (header, data.into_owned()));
            }
            Record::Channel(c) => {
                s.channels.insert(c.id, c);
            }
            Record::Statistics(st) => s.statistics = Some(st),
            Record::ChunkIndex(c) => s.chunk_indexes.push(c),
            Record::MetadataIndex(m) => s.metadata_indexes.push(m),
            Record::AttachmentIndex(a) => s.attachment_indexes.push(a),
            _ => {}
        }
    }
    Ok(Some(s))
}
