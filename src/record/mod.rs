//! Session recording: rosbag2-compatible MCAP (profile `ros2`, `ros2msg` schemas, CDR messages,
//! `offered_qos_profiles`, statistics, chunk and message indexes) that `ros2 bag`, Foxglove and
//! the Python readers open as it is.

mod mcap_out;
mod reader;
mod salvage;
mod session;
mod sink;
mod stream;
mod summary;
mod thread;
mod writer;

pub use reader::{records, records_from, ReadError, Records, MAX_RECORD_LEN};
pub use salvage::{salvage, salvage_from, SalvageReport};
pub use session::{Dropped, Extras, SessionLog};
pub use sink::{Closed, Flush, McapSink};
pub use stream::{ChannelInfo, Message, Messages, Recording};
pub use summary::{read_summary, Summary};
pub use thread::{Batch, RecorderThread, RecorderWatch, WriterGone};
pub use writer::{ChannelId, RecordError, RecordOptions, RecordStats, Recorder};

/// Test fixture: `n` PoseStamped on `/quad/pose` at 1 kHz, a chunk closed every 100 messages (as
/// the node flushes), the `quadsim` metadata first and `quadsim.stats` (when given) last.
#[cfg(test)]
pub(crate) fn pose_recording(n: u64, metadata: &[(&str, &str)], stats: &[(&str, &str)]) -> Vec<u8> {
    use crate::ros::msgs::PoseStamped;
    use crate::ros::qos::Qos;
    use crate::ros::schema;
    use crate::time::Stamp;
    let map = |kv: &[(&str, &str)]| {
        kv.iter()
            .map(|(k, v)| (k.to_string(), v.to_string()))
            .collect()
    };
    let mut rec = Recorder::new(std::io::Cursor::new(Vec::new())).unwrap();
    let ch = rec
        .add_topic("/quad/pose", &schema::POSE_STAMPED, &Qos::STATE)
        .unwrap();
    rec.metadata("quadsim", map(metadata)).unwrap();
    for k in 0..n {
        rec.write(
            ch,
            Stamp::from_nanos(k * 1_000_000),
            &PoseStamped::default(),
        )
        .unwrap();
        if k % 100 == 99 {
            rec.flush().unwrap();
        }
    }
    if !stats.is_empty() {
        rec.metadata("quadsim.stats", map(stats)).unwrap();
    }
    rec.finish().unwrap().0.into_inner()
}

/// Test check of a finalized recording: the summary's statistics count its chunks, and every
/// chunk holds at least one message. Returns each topic's sequence numbers in file order.
#[cfg(test)]
pub(crate) fn sequences_checking_chunks(
    bytes: &[u8],
) -> std::collections::BTreeMap<String, Vec<u32>> {
    let summary = mcap::Summary::read(bytes).unwrap().expect("finalized");
    let stats = summary.stats.as_ref().expect("statistics");
    assert_eq!(stats.chunk_count as usize, summary.chunk_indexes.len());
    for (i, index) in summary.chunk_indexes.iter().enumerate() {
        let n = summary.stream_chunk(bytes, index).unwrap().count();
        assert!(
            n > 0,
            "chunk {i} of {} holds no message",
            summary.chunk_indexes.len()
        );
    }
    let mut seqs = std::collections::BTreeMap::<String, Vec<u32>>::new();
    for m in mcap::MessageStream::new(bytes).unwrap() {
        let m = m.unwrap();
        seqs.entry(m.channel.topic.clone())
            .or_default()
            .push(m.sequence);
    }
    seqs
}
