//! Salvage: turn a recording that was cut short (SIGKILL, power loss, full disk) into a
//! finalized MCAP. Every record up to the first damaged one is copied, in order (schemas and
//! channels keep their ids, messages their sequence numbers); the summary, indexes and
//! statistics are written anew, and no chunk without a message (as older recordings began
//! with) is carried over.

use mcap::records::Record;
use mcap::Attachment;
use std::borrow::Cow;
use std::io::{Read, Seek, Write};

use super::mcap_out::McapOut;
use super::RecordError;

/// What a salvage found and kept.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SalvageReport {
    pub messages: u64,
    /// log_time of the last message kept [ns].
    pub last_log_time: Option<u64>,
    /// The input had its data-end record: it was finalized already.
    pub complete: bool,
    /// Why reading stopped early (the damaged tail), if it did.
    pub stopped_at: Option<String>,
}

/// Copies what is readable of `input` into a finalized MCAP written to `out`.
pub fn salvage<W: Write + Seek>(input: &[u8], out: W) -> Result<(W, SalvageReport), RecordError> {
    salvage_from(input, input.len() as u64, out)
}

/// [`salvage`] of the recording streamed from `input` (`len` bytes long), one chunk resident
/// at a time.
pub fn salvage_from<R: Read, W: Write + Seek>(
    input: R,
    len: u64,
    out: W,
) -> Result<(W, SalvageReport), RecordError> {
    let mut report = SalvageReport::default();
    let mut records = super::records_from(input, len);
    let header = match records.next() {
        Some(Ok(Record::Header(h))) => h,
        Some(Err(e)) => return Err(e.into()),
        _ => return Err(RecordError::NotMcap),
    };
    let o = super::RecordOptions::default();
    let mut w = McapOut::new(
        out,
        &header.profile,
        &header.library,
        o.chunk_size,
        o.level,
        false,
    )?;
    for rec in records {
        match rec {
            Ok(Record::Schema { header, data }) => {
                w.schema(header.id, &header.name, &header.encoding, &data)?;
            }
            Ok(Record::Channel(c)) => w.channel(c)?,
            Ok(Record::Message { header, data }) => {
                // The header as read: channel, sequence and times are kept.
                w.message(&header, &data)?;
                report.messages += 1;
                report.last_log_time = Some(report.last_log_time.unwrap_or(0).max(header.log_time));
            }
            Ok(Record::Metadata(m)) => w.metadata(&m)?,
            Ok(Record::Attachment { header, data, .. }) => w.attach(&Attachment {
                log_time: header.log_time,
                create_time: header.create_time,
                name: header.name,
                media_type: header.media_type,
                data: Cow::Borrowed(&data),
            })?,
            Ok(Record::DataEnd(_)) => {
                report.complete = true;
                break;
            }
            Ok(_) => {}
            Err(e) => {
                report.stopped_at = Some(RecordError::from(e).to_string());
                break;
            }
        }
    }
    Ok((w.finish()?, report))
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Cursor;

    fn recording(n: u64) -> Vec<u8> {
        crate::record::pose_recording(n, &[("k", "v")], &[])
    }

    #[test]
    fn a_file_cut_mid_chunk_keeps_every_closed_chunk() {
        let full = recording(1000);
        // Cut inside the data section, as a SIGKILL would: no summary, no footer.
        let cut = &full[..full.len() * 3 / 4];
        assert!(mcap::Summary::read(cut).is_err() || mcap::Summary::read(cut).unwrap().is_none());
        let (out, report) = salvage(cut, Cursor::new(Vec::new())).unwrap();
        assert!(!report.complete);
        assert!(
            report.messages >= 600 && report.messages < 1000,
            "{report:?}"
        );
        assert_eq!(report.messages % 100, 0, "whole chunks only: {report:?}");
        let bytes = out.into_inner();
        let summary = mcap::Summary::read(&bytes).unwrap().expect("finalized");
        assert_eq!(summary.stats.unwrap().message_count, report.messages);
        let metadata: Vec<_> = summary
            .metadata_indexes
            .iter()
            .map(|m| m.name.clone())
            .collect();
        assert_eq!(metadata, ["quadsim"]);
    }

    #[test]
    fn a_finalized_file_is_copied_whole() {
        let full = recording(250);
        let (_, report) = salvage(&full, Cursor::new(Vec::new())).unwrap();
        assert!(report.complete && report.stopped_at.is_none());
        assert_eq!(report.messages, 250);
        assert_eq!(report.last_log_time, Some(249_000_000));
    }

    #[test]
    fn sequences_are_kept_and_a_chunk_without_messages_is_dropped() {
        // An older recording: its schema and channel alone in a first chunk (closed by the
        // metadata record), then messages numbered as their publisher numbered them.
        let mut w = mcap::WriteOptions::new()
            .profile("ros2")
            .create(Cursor::new(Vec::new()))
            .unwrap();
        let schema = w.add_schema("p/msg/T", "ros2msg", b"int32 x\n").unwrap();
        let ch = w
            .add_channel(schema, "/t", "cdr", &Default::default())
            .unwrap();
        let meta = mcap::records::Metadata {
            name: "quadsim".into(),
            metadata: Default::default(),
        };
        w.write_metadata(&meta).unwrap();
        for (k, sequence) in [7u32, 8, 10].into_iter().enumerate() {
            let header = mcap::records::MessageHeader {
                channel_id: ch,
                sequence,
                log_time: k as u64,
                publish_time: k as u64,
            };
            w.write_to_known_channel(&header, &[0, 1, 0, 0, 1, 0, 0, 0])
                .unwrap();
        }
        w.finish().unwrap();
        let old = w.into_inner().into_inner();
        let first = &mcap::Summary::read(&old).unwrap().unwrap().chunk_indexes[0];
        assert_eq!(
            first.message_index_length, 0,
            "the fixture starts with an empty chunk"
        );

        let (out, report) = salvage(&old, Cursor::new(Vec::new())).unwrap();
        assert!(report.complete);
        let seqs = crate::record::sequences_checking_chunks(&out.into_inner());
        assert_eq!(seqs["/t"], [7, 8, 10]);
    }

    #[test]
    fn a_salvaged_recording_keeps_its_sequences() {
        let full = recording(1000);
        let cut = &full[..full.len() / 2];
        let (out, report) = salvage(cut, Cursor::new(Vec::new())).unwrap();
        let seqs = crate::record::sequences_checking_chunks(&out.into_inner());
        let n = report.messages as u32;
        assert!(n >= 100, "{report:?}");
        assert_eq!(seqs["/quad/pose"], (1..=n).collect::<Vec<u32>>());
    }

    #[test]
    fn garbage_is_refused() {
        assert!(salvage(b"not an mcap at all", Cursor::new(Vec::new())).is_err());
    }
}
