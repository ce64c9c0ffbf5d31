//! Tests of [`super::Recording`]: log-time order across chunks, the linear fallback for a file
//! cut short, and what stays resident.

use super::*;
use std::io::Cursor;

/// A reader that counts what is read through it.
struct Counting<R> {
    inner: R,
    total: u64,
    largest: usize,
}

impl<R: Read> Read for Counting<R> {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        let n = self.inner.read(buf)?;
        self.total += n as u64;
        self.largest = self.largest.max(n);
        Ok(n)
    }
}

impl<R: Seek> Seek for Counting<R> {
    fn seek(&mut self, pos: SeekFrom) -> std::io::Result<u64> {
        self.inner.seek(pos)
    }
}

fn counting(bytes: &[u8]) -> Counting<Cursor<&[u8]>> {
    Counting {
        inner: Cursor::new(bytes),
        total: 0,
        largest: 0,
    }
}

fn times<R: Read + Seek>(rec: &mut Recording<R>) -> (Vec<u64>, Option<String>, usize) {
    let mut out = Vec::new();
    let mut err = None;
    let mut msgs = rec.messages().unwrap();
    for m in &mut msgs {
        match m {
            Ok(m) => out.push(m.header.log_time),
            Err(e) => err = Some(e.to_string()),
        }
    }
    (out, err, msgs.peak_resident())
}

/// Messages on `/t` at the given log times, a chunk closed after each group.
fn chunked(groups: &[&[u64]]) -> Vec<u8> {
    let mut w = mcap::WriteOptions::new()
        .profile("ros2")
        .create(Cursor::new(Vec::new()))
        .unwrap();
    let schema = w.add_schema("p/msg/T", "ros2msg", b"int32 x\n").unwrap();
    let ch = w
        .add_channel(schema, "/t", "cdr", &Default::default())
        .unwrap();
    let mut sequence = 0;
    for g in groups {
        for &t in *g {
            sequence += 1;
            let header = MessageHeader {
                channel_id: ch,
                sequence,
                log_time: t,
                publish_time: t,
            };
            w.write_to_known_channel(&header, &[0, 1, 0, 0, 1, 0, 0, 0])
                .unwrap();
        }
        w.flush().unwrap();
    }
    w.finish().unwrap();
    w.into_inner().into_inner()
}

#[test]
fn messages_come_in_log_time_order_across_overlapping_chunks() {
    let bytes = chunked(&[&[5, 1, 3], &[0, 2, 4, 6], &[7, 9, 8]]);
    let mut rec = Recording::open(Cursor::new(&bytes[..])).unwrap();
    assert_eq!(rec.summary().unwrap().chunk_indexes.len(), 3);
    let (t, err, _) = times(&mut rec);
    assert_eq!(t, [0, 1, 2, 3, 4, 5, 6, 7, 8, 9]);
    assert!(err.is_none());
    // Without its footer the file is scanned: each chunk sorted, the chunks in file order.
    let mut rec = Recording::open(Cursor::new(&bytes[..bytes.len() - 1])).unwrap();
    assert!(rec.summary().is_none());
    let (t, err, _) = times(&mut rec);
    assert_eq!(t, [1, 3, 5, 0, 2, 4, 6, 7, 8, 9]);
    assert!(err.is_none(), "{err:?}");
}

#[test]
fn a_finalized_file_holds_about_one_chunk_at_a_time() {
    let bytes = crate::record::pose_recording(1000, &[("mode", "sim")], &[("ticks", "999")]);
    let mut file = counting(&bytes);
    let mut rec = Recording::open(&mut file).unwrap();
    let summary = rec.summary().unwrap();
    let largest_chunk = summary
        .chunk_indexes
        .iter()
        .map(|c| c.chunk_length)
        .max()
        .unwrap();
    assert_eq!(summary.chunk_indexes.len(), 10);
    let (t, err, peak) = times(&mut rec);
    assert!(err.is_none());
    assert_eq!(t, (0..1000).map(|k| k * 1_000_000).collect::<Vec<_>>());
    assert_eq!(peak, 100, "one chunk's messages");
    drop(rec);
    assert!(
        file.largest as u64 <= largest_chunk,
        "{} bytes in one read",
        file.largest
    );
    assert!(
        file.total < bytes.len() as u64 * 2,
        "each byte read about once"
    );
}

#[test]
fn a_file_cut_short_streams_its_closed_chunks_then_the_damage() {
    let full = crate::record::pose_recording(1000, &[("mode", "sim")], &[]);
    let cut = &full[..full.len() * 2 / 3];
    let mut file = counting(cut);
    let mut rec = Recording::open(&mut file).unwrap();
    assert!(rec.summary().is_none());
    let (t, err, peak) = times(&mut rec);
    assert!(t.len() >= 600 && t.len() % 100 == 0, "{}", t.len());
    assert!(t.windows(2).all(|w| w[0] < w[1]));
    assert!(err.unwrap().contains("ended in the middle"));
    assert!(peak <= 100, "{peak}");
    drop(rec);
    assert!(
        file.largest < cut.len() / 4,
        "{} bytes in one read",
        file.largest
    );
}

#[test]
fn channels_and_metadata_by_index_or_by_scan() {
    let full = crate::record::pose_recording(300, &[("mode", "sim")], &[("ticks", "299")]);
    let cut = &full[..full.len() * 3 / 4];
    for (bytes, names) in [
        (&full[..], &["quadsim", "quadsim.stats"][..]),
        (cut, &["quadsim"][..]),
    ] {
        let mut rec = Recording::open(Cursor::new(bytes)).unwrap();
        let ch = rec.channels().unwrap();
        let c = &ch[&1];
        assert_eq!(
            (c.topic.as_str(), c.type_name.as_str()),
            ("/quad/pose", "geometry_msgs/msg/PoseStamped")
        );
        let meta: Vec<_> = rec
            .metadata()
            .unwrap()
            .into_iter()
            .map(|m| m.name)
            .collect();
        assert_eq!(meta, names);
        assert_eq!(rec.metadata().unwrap()[0].metadata["mode"], "sim");
        assert!(rec.attachments().unwrap().is_empty());
        assert_eq!(rec.header().profile, "ros2");
    }
}

#[test]
fn garbage_and_empty_files_are_refused() {
    assert!(Recording::open(Cursor::new(&b"not an mcap at all"[..])).is_err());
    assert!(Recording::open(Cursor::new(&b""[..])).is_err());
}

/// Everything a log tool asks of a recording, on any bytes: errors are fine, panics are not.
fn read_everything(bytes: &[u8]) -> usize {
    let Ok(mut rec) = Recording::open(Cursor::new(bytes)) else {
        return 0;
    };
    let _ = rec.channels();
    let _ = rec.metadata();
    let _ = rec.attachments();
    rec.messages().map_or(0, |m| m.count())
}

#[test]
fn damaged_summaries_and_cuts_never_panic() {
    let full = crate::record::pose_recording(300, &[("mode", "sim")], &[("ticks", "299")]);
    let summary_start = Recording::open(Cursor::new(&full[..]))
        .unwrap()
        .summary()
        .unwrap()
        .summary_start as usize;
    for cut in (0..full.len()).step_by(97) {
        read_everything(&full[..cut]);
    }
    // Every byte of the summary section and footer, flipped in turn.
    for at in summary_start..full.len() {
        for flip in [0x01, 0x80, 0xff] {
            let mut bytes = full.clone();
            bytes[at] ^= flip;
            read_everything(&bytes);
        }
    }
    // The fuzz seeds and the inputs that once broke the tools.
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let dirs = [
        "fuzz/seeds/mcap",
        "tests/data/fuzz/mcap_info",
        "tests/data/fuzz/mcap_resim",
    ];
    let mut n = 0;
    for d in dirs {
        for f in std::fs::read_dir(root.join(d)).unwrap() {
            read_everything(&std::fs::read(f.unwrap().path()).unwrap());
            n += 1;
        }
    }
    assert!(n >= 10, "{n} inputs");
}

#[test]
fn indexes_pointing_at_the_same_bytes_leave_the_summary_unused() {
    let bytes = chunked(&[&[0, 1], &[2, 3]]);
    let rec = Recording::open(Cursor::new(&bytes[..])).unwrap();
    let mut s = rec.summary().unwrap().clone();
    assert!(s.indexes_are_sound());
    let first = s.chunk_indexes[0].clone();
    s.chunk_indexes.push(first);
    assert!(!s.indexes_are_sound(), "the same chunk twice");
    s.chunk_indexes.pop();
    s.chunk_indexes[1].chunk_length = u64::MAX;
    assert!(!s.indexes_are_sound(), "past the data section");
}

#[test]
fn a_chunk_in_the_summary_section_is_read_whole_not_by_mcaps_chunk_reader() {
    // fuzz (mcap_stream): the summary section held an uncompressed chunk whose record runs
    // past its compressed_size; mcap's own chunk reading underflowed its count of bytes left
    // (a panic where overflow checks are on, as in the fuzz build).
    let mut inner = vec![0x03];
    inner.extend_from_slice(&20u64.to_le_bytes());
    inner.extend_from_slice(&[0; 20]);
    let mut body = Vec::new();
    for x in [0u64, 0, 29] {
        body.extend_from_slice(&x.to_le_bytes());
    }
    body.extend_from_slice(&0u32.to_le_bytes());
    body.extend_from_slice(&0u32.to_le_bytes()); // compression ""
    body.extend_from_slice(&9u64.to_le_bytes()); // compressed_size: the record's header only
    body.extend(inner);
    let mut bytes = b"\x89MCAP0\r\n".to_vec();
    bytes.push(op::HEADER);
    bytes.extend_from_slice(&8u64.to_le_bytes());
    bytes.extend_from_slice(&[0; 8]);
    let summary_start = bytes.len() as u64;
    bytes.push(op::CHUNK);
    bytes.extend_from_slice(&(body.len() as u64).to_le_bytes());
    bytes.extend(body);
    bytes.push(op::FOOTER);
    bytes.extend_from_slice(&20u64.to_le_bytes());
    bytes.extend_from_slice(&summary_start.to_le_bytes());
    bytes.extend_from_slice(&[0; 12]);
    bytes.extend_from_slice(b"\x89MCAP0\r\n");
    let rec = Recording::open(Cursor::new(&bytes[..])).unwrap();
    assert!(rec.summary().is_some_and(|s| s.chunk_indexes.is_empty()));
    assert!(read_everything(&bytes) <= 1, "at most the error");
}
