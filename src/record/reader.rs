//! Reading a recording back: every record in file order, chunks unpacked, the end magic not
//! required (so a file cut short reads up to its damage), like mcap's `ChunkFlattener` with
//! `IgnoreEndMagic`, but safe on any input. The flattener trusts two length fields that fuzzing
//! (fuzz/: `mcap_info`, `mcap_resim`) showed it must not:
//! - a record's length: it has no limit, so a length of 2⁶⁴ − 1 wrapped `9 + len` (a slice
//!   panic), and one of 2⁴⁰ inside a compressed chunk was reserved and zero-filled before a byte
//!   was decompressed (an abort);
//! - an uncompressed chunk's `compressed_size`: a record running past it, into the padding after
//!   the records, underflowed the count of bytes left (an overflow panic where overflow checks
//!   are on; in release it read on through the rest of the file as if inside the chunk).
//!
//! So the file's records are read whole (a chunk too, at most the file's length), and a chunk's
//! records come from a reader that holds only that chunk, cut at `compressed_size`, with
//! [`MAX_RECORD_LEN`] as its limit. The iterator ends after its first error. A chunk cut short at
//! the end of a file is lost whole (quadsim writes each chunk in one piece, so a killed file ends
//! between chunks).
//!
//! The records stream from any [`Read`] ([`records_from`]): what is resident is one record (a
//! chunk, compressed, and its records decompressed), never the file.

use mcap::records::{op, Record};
use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};
use mcap::McapError;
use std::io::{Cursor, Read};

/// The longest record accepted inside a chunk [bytes]. quadsim writes none over a few KiB
/// (messages, its config); rosbag2 images or point clouds stay well under this.
pub const MAX_RECORD_LEN: usize = 64 << 20;

/// The records of the MCAP in `bytes`; see the module doc. A record too long for the file (or,
/// inside a chunk, for [`MAX_RECORD_LEN`]) is an error, [`McapError::RecordTooLarge`],
/// that names its opcode and length.
pub fn records(bytes: &[u8]) -> Records<&[u8]> {
    records_from(bytes, bytes.len() as u64)
}

/// The records of the MCAP streamed from `file`, which holds `len` bytes (its length: no record
/// may be longer, and no more is read); otherwise as [`records`].
pub fn records_from<R: Read>(file: R, len: u64) -> Records<R> {
    let options = LinearReaderOptions::default()
        .with_skip_end_magic(true)
        .with_emit_chunks(true)
        .with_record_length_limit(usize::try_from(len).unwrap_or(usize::MAX));
    Records {
        file: Feed::new(file, len, options),
        chunk: None,
        chunks: 0,
        done: false,
    }
}

/// Why reading stopped.
#[derive(Debug, thiserror::Error)]
pub enum ReadError {
    #[error("{0}")]
    Mcap(#[from] McapError),
    #[error("{0}")]
    Io(#[from] std::io::Error),
    #[error(
        "record with opcode {opcode:02x}: the length field at byte {at} says {len} bytes, past \
         the end of the record ({body} bytes)"
    )]
    FieldTooLong {
        opcode: u8,
        at: usize,
        len: u64,
        body: usize,
    },
}

/// The iterator of [`records`] and [`records_from`].
pub struct Records<R> {
    file: Feed<R>,
    /// The records of the chunk being read.
    chunk: Option<Feed<Cursor<Vec<u8>>>>,
    /// Chunks entered so far.
    chunks: u64,
    done: bool,
}

impl<R> Records<R> {
    /// The chunk the last record came from: its number in the file (from 1), or `None` for a
    /// record outside any chunk.
    pub fn chunk(&self) -> Option<u64> {
        self.chunk.as_ref().map(|_| self.chunks)
    }
}

/// A sans-io reader and the source it reads.
pub(super) struct Feed<R> {
    src: R,
    /// Bytes the source may still give.
    left: u64,
    reader: LinearReader,
}

impl<R: Read> Feed<R> {
    pub(super) fn new(src: R, len: u64, options: LinearReaderOptions) -> Self {
        Feed {
            src,
            left: len,
            reader: LinearReader::new_with_options(options),
        }
    }

    /// `f(opcode, body)` of the next record, or `None` at the end of the bytes.
    pub(super) fn next<T>(
        &mut self,
        f: impl FnOnce(u8, &[u8]) -> Result<T, ReadError>,
    ) -> Option<Result<T, ReadError>> {
        while let Some(event) = self.reader.next_event() {
            match event {
                Ok(LinearReadEvent::ReadRequest(need)) => {
                    // Never more room than the source has left: a length field may lie.
                    let n = need.min(usize::try_from(self.left).unwrap_or(usize::MAX));
                    let buf = self.reader.insert(n);
                    let got = loop {
                        match self.src.read(buf) {
                            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                            Err(e) => return Some(Err(e.into())),
                            Ok(got) => break got,
                        }
                    };
                    self.reader.notify_read(got);
                    self.left -= got as u64;
                }
                Ok(LinearReadEvent::Record { data, opcode }) => return Some(f(opcode, data)),
                Err(e) => return Some(Err(e.into())),
            }
        }
        None
    }
}

pub(super) fn parse(opcode: u8, body: &[u8]) -> Result<Record<'static>, ReadError> {
    check_lengths(opcode, body)?;
    Ok(mcap::parse_record(opcode, body).map(Record::into_owned)?)
}

/// The parts of a record body, in order (MCAP spec), as far as its length fields go.
#[derive(Clone, Copy)]
enum Field {
    /// Fixed-size fields.
    Fixed(usize),
    /// A u32 length, then that many bytes (a string, or a map or array of fixed-size entries).
    Bytes32,
    /// A u32 length, then that many bytes of string → string pairs.
    StringMap,
    /// A u64 length, that many bytes, then a u32 CRC (an attachment's data).
    Bytes64Crc,
}

/// The length-prefixed fields of each record that has them.
fn layout(opcode: u8) -> &'static [Field] {
    use Field::*;
    match opcode {
        op::HEADER => &[Bytes32, Bytes32],
        op::SCHEMA => &[Fixed(2), Bytes32, Bytes32, Bytes32],
        op::CHANNEL => &[Fixed(4), Bytes32, Bytes32, StringMap],
        op::CHUNK => &[Fixed(28), Bytes32],
        op::MESSAGE_INDEX => &[Fixed(2), Bytes32],
        op::CHUNK_INDEX => &[Fixed(32), Bytes32, Fixed(8), Bytes32],
        op::ATTACHMENT => &[Fixed(16), Bytes32, Bytes32, Bytes64Crc],
        op::ATTACHMENT_INDEX => &[Fixed(40), Bytes32, Bytes32],
        op::STATISTICS => &[Fixed(42), Bytes32],
        op::METADATA => &[Bytes32, StringMap],
        op::METADATA_INDEX => &[Fixed(16), Bytes32],
        _ => &[],
    }
}

/// Every length field of a record body must fit in the body: mcap's parsing (binrw) reserves
/// a string's length before reading a byte of it, so a corrupted u32 length cost up to 4 GiB
/// (fuzz/, under ASan's malloc limit), and an attachment without room for its CRC panicked in
/// `parse_record` (slicing `body[header..len - 4]`). A body too short for its fixed fields is
/// left to `parse_record`, which reports it.
fn check_lengths(opcode: u8, body: &[u8]) -> Result<(), ReadError> {
    let too_long = |at: usize, len: u64| ReadError::FieldTooLong {
        opcode,
        at,
        len,
        body: body.len(),
    };
    // The end of the u32-length-prefixed field at `at`, if it fits within `end`.
    let field32 = |at: usize, end: usize| -> Result<Option<usize>, ReadError> {
        let Some(b) = body.get(at..at + 4) else {
            return Ok(None);
        };
        let len = u32::from_le_bytes(b.try_into().expect("4 bytes"));
        match (at + 4).checked_add(len as usize).filter(|&e| e <= end) {
            Some(e) => Ok(Some(e)),
            None => Err(too_long(at, len.into())),
        }
    };
    let mut at = 0;
    for field in layout(opcode) {
        at = match *field {
            Field::Fixed(n) => at + n,
            Field::Bytes32 => match field32(at, body.len())? {
                Some(e) => e,
                None => return Ok(()),
            },
            Field::StringMap => {
                let Some(end) = field32(at, body.len())? else {
                    return Ok(());
                };
                let mut p = at + 4;
                while p < end {
                    for _ in 0..2 {
                        p = field32(p, end)?.ok_or_else(|| too_long(p, 4))?;
                    }
                }
                end
            }
            Field::Bytes64Crc => {
                let Some(b) = body.get(at..at + 8) else {
                    return Ok(());
                };
                let len = u64::from_le_bytes(b.try_into().expect("8 bytes"));
                let room = (body.len() - at - 8) as u64;
                if room < 4 || len > room - 4 {
                    return Err(too_long(at, len));
                }
                at + 8 + len as usize + 4
            }
        };
    }
    Ok(())
}

/// A reader over the records of the chunk record `body`: the chunk alone, its header and
/// `compressed_size` bytes of records, none of what follows.
pub(super) fn chunk_records(body: &[u8]) -> Result<Feed<Cursor<Vec<u8>>>, ReadError> {
    check_lengths(op::CHUNK, body)?;
    let Record::Chunk { header, data } = mcap::parse_record(op::CHUNK, body)? else {
        unreachable!("a chunk record parses as a chunk");
    };
    // start and end time, uncompressed size and CRC, compression, compressed size (MCAP spec).
    let len = 8 + 8 + 8 + 4 + (4 + header.compression.len()) + 8 + data.len();
    let mut stream = Vec::with_capacity(9 + len);
    stream.push(op::CHUNK);
    stream.extend_from_slice(&(len as u64).to_le_bytes());
    stream.extend_from_slice(&body[..len]);
    let options = LinearReaderOptions::default()
        .with_skip_start_magic(true)
        .with_skip_end_magic(true)
        .with_record_length_limit(MAX_RECORD_LEN);
    let len = stream.len() as u64;
    Ok(Feed::new(Cursor::new(stream), len, options))
}

enum Next {
    Record(Record<'static>),
    Chunk(Feed<Cursor<Vec<u8>>>),
}

impl<R: Read> Iterator for Records<R> {
    type Item = Result<Record<'static>, ReadError>;

    fn next(&mut self) -> Option<Self::Item> {
        while !self.done {
            let next = match &mut self.chunk {
                Some(chunk) => match chunk.next(parse) {
                    // The chunk's reader sees the chunk's end as the end of its file.
                    Some(Err(ReadError::Mcap(McapError::UnexpectedEof))) => {
                        Err(McapError::UnexpectedEoc.into())
                    }
                    Some(r) => r.map(Next::Record),
                    None => {
                        self.chunk = None;
                        continue;
                    }
                },
                None => self.file.next(|opcode, body| match opcode {
                    op::CHUNK => chunk_records(body).map(Next::Chunk),
                    _ => parse(opcode, body).map(Next::Record),
                })?,
            };
            match next {
                Ok(Next::Record(r)) => return Some(Ok(r)),
                Ok(Next::Chunk(c)) => {
                    self.chunk = Some(c);
                    self.chunks += 1;
                }
                Err(e) => {
                    self.done = true;
                    return Some(Err(e));
                }
            }
        }
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use mcap::read::{ChunkFlattener, Options};

    fn string(s: &str) -> Vec<u8> {
        let mut v = (s.len() as u32).to_le_bytes().to_vec();
        v.extend_from_slice(s.as_bytes());
        v
    }

    fn record(op: u8, body: &[u8]) -> Vec<u8> {
        let mut v = vec![op];
        v.extend_from_slice(&(body.len() as u64).to_le_bytes());
        v.extend_from_slice(body);
        v
    }

    /// Magic, a header record, then `rest`.
    fn file(rest: &[u8]) -> Vec<u8> {
        let mut v = b"\x89MCAP0\r\n".to_vec();
        v.extend(record(0x01, &[string("ros2"), string("test")].concat()));
        v.extend_from_slice(rest);
        v
    }

    /// A chunk whose records are stored in one raw (uncompressed) zstd block.
    fn zstd_chunk(records: &[u8]) -> Vec<u8> {
        let mut frame = 0xFD2F_B528u32.to_le_bytes().to_vec();
        frame.extend_from_slice(&[0x00, 0x58]); // no content size, 2 MiB window
        frame.extend_from_slice(&(1 | (records.len() as u32) << 3).to_le_bytes()[..3]);
        frame.extend_from_slice(records);
        let mut body = Vec::new();
        for x in [0u64, 0, records.len() as u64] {
            body.extend_from_slice(&x.to_le_bytes());
        }
        body.extend_from_slice(&0u32.to_le_bytes()); // no CRC
        body.extend(string("zstd"));
        body.extend_from_slice(&(frame.len() as u64).to_le_bytes());
        body.extend(frame);
        record(0x06, &body)
    }

    /// The records up to and including the first error (mcap's flattener repeats its error
    /// forever at a cut).
    fn debug<'a, E: std::fmt::Debug>(
        records: impl Iterator<Item = Result<Record<'a>, E>>,
    ) -> Vec<String> {
        let mut out = Vec::new();
        for r in records {
            out.push(format!("{r:?}"));
            if r.is_err() {
                break;
            }
        }
        out
    }

    #[test]
    fn reads_what_chunk_flattener_reads() {
        let bytes = crate::record::pose_recording(250, &[("mode", "sim")], &[("ticks", "249")]);
        let flattener = |b: &[u8]| {
            debug(ChunkFlattener::new_with_options(b, Options::IgnoreEndMagic.into()).unwrap())
        };
        let ours = debug(records(&bytes));
        assert!(ours.len() > 250);
        assert_eq!(ours, flattener(&bytes));
        // Cut short inside the third chunk: the records of the first two, then the damage.
        let cut = &bytes[..bytes.len() * 2 / 3];
        let ours = debug(records(cut));
        assert_eq!(records(cut).count(), ours.len(), "ends after its error");
        let theirs = flattener(cut);
        let whole = ours.len() - 1;
        assert_eq!(ours[..whole], theirs[..whole]);
        assert!(ours[whole].contains("UnexpectedEof"), "{}", ours[whole]);
        assert!(ours.iter().filter(|r| r.contains("Message")).count() >= 200);
    }

    #[test]
    fn a_record_running_past_its_uncompressed_chunk_is_an_error() {
        // The chunk's records are 9 bytes of a record 20 bytes long, then 20 bytes of padding
        // that compressed_size leaves out: the flattener read the record from the padding and
        // its count of bytes left underflowed.
        let mut records_and_padding = vec![0x03];
        records_and_padding.extend_from_slice(&20u64.to_le_bytes());
        records_and_padding.extend_from_slice(&[0; 20]);
        let mut body = Vec::new();
        for x in [0u64, 0, 29] {
            body.extend_from_slice(&x.to_le_bytes());
        }
        body.extend_from_slice(&0u32.to_le_bytes());
        body.extend(string(""));
        body.extend_from_slice(&9u64.to_le_bytes()); // compressed_size: the record's header only
        body.extend(records_and_padding);
        let bytes = file(&record(0x06, &body));
        let all: Vec<_> = records(&bytes).collect();
        assert_eq!(all.len(), 2, "{all:?}");
        let e = all[1].as_ref().unwrap_err().to_string();
        assert_eq!(e, "Chunk ended in the middle of a record");
    }

    #[test]
    fn an_attachment_without_room_for_its_crc_is_an_error() {
        let mut body = Vec::new();
        body.extend_from_slice(&[0; 16]); // log and create time
        body.extend(string("config.yaml"));
        body.extend(string("text/yaml"));
        body.extend_from_slice(&5u64.to_le_bytes());
        let short = file(&record(op::ATTACHMENT, &body));
        let e = records(&short).nth(1).unwrap().unwrap_err().to_string();
        assert_eq!(
            e,
            "record with opcode 09: the length field at byte 44 says 5 bytes, past the end of \
             the record (52 bytes)"
        );
        body.extend_from_slice(b"a: 1\n");
        body.extend_from_slice(&0u32.to_le_bytes()); // no CRC
        let whole = file(&record(op::ATTACHMENT, &body));
        assert!(matches!(
            records(&whole).nth(1),
            Some(Ok(Record::Attachment { .. }))
        ));
    }

    #[test]
    fn a_string_longer_than_its_record_is_an_error_before_any_allocation() {
        // A header whose library string says 2³² − 1 bytes: binrw reserved that much first.
        let mut body = string("ros2");
        body.extend_from_slice(&u32::MAX.to_le_bytes());
        body.extend_from_slice(b"quadsim");
        let mut bytes = b"\x89MCAP0\r\n".to_vec();
        bytes.extend(record(op::HEADER, &body));
        let e = records(&bytes).next().unwrap().unwrap_err().to_string();
        assert_eq!(
            e,
            "record with opcode 01: the length field at byte 8 says 4294967295 bytes, past the \
             end of the record (19 bytes)"
        );
        // Inside a metadata map too.
        let mut map = string("config");
        map.extend_from_slice(&1000u32.to_le_bytes());
        let mut body = string("quadsim");
        body.extend_from_slice(&(map.len() as u32).to_le_bytes());
        body.extend(map);
        let bytes = file(&record(op::METADATA, &body));
        let e = records(&bytes).nth(1).unwrap().unwrap_err().to_string();
        assert!(e.contains("says 1000 bytes"), "{e}");
    }

    #[test]
    fn a_record_length_of_u64_max_is_an_error_not_a_panic() {
        // The flattener computed 9 + len, which wraps: a slice panic, or an overflow panic.
        let mut bytes = b"\x89MCAP0\r\n\x01".to_vec();
        bytes.extend_from_slice(&u64::MAX.to_le_bytes());
        let first = records(&bytes).next().unwrap().unwrap_err().to_string();
        assert!(first.contains("length exceeds limit"), "{first}");
    }

    #[test]
    fn a_compressed_chunk_cannot_ask_for_a_huge_record() {
        // A channel record "2⁴⁰ bytes long" inside a zstd chunk: the flattener reserved (and
        // zero-filled) that much before decompressing a byte.
        let mut inner = vec![0x03];
        inner.extend_from_slice(&(1u64 << 40).to_le_bytes());
        let bytes = file(&zstd_chunk(&inner));
        let all: Vec<_> = records(&bytes).collect();
        assert!(matches!(all[0], Ok(Record::Header(_))));
        let e = all[1].as_ref().unwrap_err().to_string();
        assert!(
            e.contains("opcode 03") && e.contains("1099511627776"),
            "{e}"
        );
        // A record within the limit still reads.
        let ok = record(0x03, &[]);
        let bytes = file(&zstd_chunk(&ok));
        assert_eq!(records(&bytes).count(), 2);
    }
}
