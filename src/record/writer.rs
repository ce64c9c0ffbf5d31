//! [`Recorder`]: an MCAP writer over any `Write + Seek`, with typed channels. Errors are
//! returned, never swallowed: call [`Recorder::finish`].
//!
//! Each channel numbers its messages 1, 2, 3, … in the order written (the MCAP `sequence`, as
//! rosbag2 fills it from the publisher). No chunk is ever closed without a message in it:
//! [`McapOut`] (the file format) holds schema and channel records back until a message follows
//! them.

use mcap::records::{Channel, MessageHeader, Metadata};
use mcap::Attachment;
use serde::Serialize;
use std::borrow::Cow;
use std::collections::BTreeMap;
use std::io::{Seek, Write};

use super::mcap_out::McapOut;
use crate::ros::msgs::to_cdr;
use crate::ros::qos::{Qos, Rosbag2Qos};
use crate::ros::schema::MsgType;
use crate::time::Stamp;

/// A channel added with [`Recorder::add_topic`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ChannelId {
    mcap: u16,
    slot: usize,
}

impl ChannelId {
    /// The id that the `slot`-th [`Recorder::add_topic`] returns (channels are numbered in
    /// order from 1): a producer names the channels it asks the writer thread to add.
    pub(crate) fn nth(slot: usize) -> Result<ChannelId, RecordError> {
        let mcap = u16::try_from(slot + 1).map_err(|_| RecordError::TooManyChannels)?;
        Ok(ChannelId { mcap, slot })
    }
}

#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    /// An MCAP error, shown with its whole cause chain (the mcap crate hides I/O errors such
    /// as a full disk behind "Record parse failed").
    #[error("recording: {}", with_causes(.0))]
    Mcap(mcap::McapError),
    /// A record that the MCAP reader would accept but that does not fit its own lengths.
    #[error("recording: {0}")]
    Read(super::reader::ReadError),
    #[error("recording: not an MCAP file: it does not start with a header")]
    NotMcap,
    #[error("recording: too many channels")]
    TooManyChannels,
    #[error("recording: a session needs at least one vehicle")]
    NoVehicle,
    #[error("recording: a message on channel {0}, which was never added")]
    UnknownChannel(u16),
    #[error("recording: {0}")]
    Io(#[from] std::io::Error),
}

/// `e` and its sources, joined by `: `.
fn with_causes(e: &dyn std::error::Error) -> String {
    let mut msg = e.to_string();
    let mut cause = e.source();
    while let Some(c) = cause {
        msg.push_str(": ");
        msg.push_str(&c.to_string());
        cause = c.source();
    }
    msg
}

impl From<mcap::McapError> for RecordError {
    fn from(e: mcap::McapError) -> Self {
        RecordError::Mcap(e)
    }
}

impl From<super::reader::ReadError> for RecordError {
    fn from(e: super::reader::ReadError) -> Self {
        match e {
            super::reader::ReadError::Mcap(m) => m.into(),
            other => RecordError::Read(other),
        }
    }
}

/// What a recorder has written so far.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RecordStats {
    pub messages: u64,
    /// Message payload bytes (before compression).
    pub payload_bytes: u64,
    /// Messages per topic, in the order the topics were added.
    pub per_topic: Vec<(String, u64)>,
}

/// How a [`Recorder`] cuts and compresses its chunks. [`RecordOptions::default`] holds the
/// values chosen by measurement (`cargo bench --bench sim_split -- --sweep`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct RecordOptions {
    /// Target uncompressed chunk size [bytes]: a chunk closes at the first message that reaches
    /// it (and at every flush, metadata record and attachment).
    pub chunk_size: u64,
    /// The zstd level chunks are compressed at (negative: zstd's fast modes); `None` writes
    /// them uncompressed.
    pub level: Option<i32>,
    /// Compress each chunk on a thread of its own while the next one fills, rather than on the
    /// writer's thread.
    pub compress_aside: bool,
}

/// Chosen by `cargo bench --bench sim_split -- --sweep --reps 5` (60 s scenario, 240 k messages,
/// 72.5 MB of CDR; this 2-core machine, shared with other jobs; configurations interleaved;
/// wall medians and mean CPU of all threads): (c) the pre-encoded bytes through the recorder
/// thread, (e) encode once and record, as a whole run does.
///
/// | chunk | level | aside | (c) wall, CPU | (e) wall, CPU | file |
/// |---|---|---|---|---|---|
/// | 1 MiB | -3 | no  |  81 ms,  76 ms | 120 ms, 110 ms | 15.6 MB |
/// | 1 MiB | -3 | yes | 112 ms,  90 ms | 126 ms, 118 ms | 15.6 MB |
/// | 1 MiB | -1 | no  |  89 ms,  84 ms | 118 ms, 122 ms | 14.9 MB |
/// | 1 MiB |  1 | no  | 102 ms, 100 ms | 168 ms, 136 ms | 14.8 MB |
/// | 1 MiB |  3 | no  | 159 ms, 126 ms | 169 ms, 168 ms | 14.4 MB |
/// | 256 KiB | -3 | no | 111 ms, 86 ms | 137 ms, 122 ms | 15.8 MB |
/// | 4 MiB | -3 | no  |  90 ms,  80 ms | 123 ms, 110 ms | 15.6 MB |
/// | 4 MiB | -3 | yes |  83 ms,  74 ms | 113 ms, 112 ms | 15.6 MB |
/// | 16 MiB | -3 | no | 120 ms, 102 ms | 148 ms, 142 ms | 15.6 MB |
///
/// zstd level -3 costs the least CPU, ≈ 25 % less than level 1, for a file 5 % larger; chunks of
/// 1 to 4 MiB cost about the same (256 KiB compresses less well per call, 16 MiB falls out of the
/// cache), and 1 MiB keeps the buffers small (the node closes a chunk every
/// `record.flush_interval` anyway, ≈ 120 kB at 1 kHz). A compressor thread beside the writer
/// gains nothing consistent on two cores already busy with the producer and the writer: off.
impl Default for RecordOptions {
    fn default() -> Self {
        RecordOptions {
            chunk_size: 1 << 20,
            level: Some(-3),
            compress_aside: false,
        }
    }
}

pub struct Recorder<W: Write + Seek> {
    out: McapOut<W>,
    buf: Vec<u8>,
    stats: RecordStats,
    /// Schema ids by type name (ids from 1, as the mcap writer gives them).
    schemas: BTreeMap<String, u16>,
    /// The last sequence number written on each channel, by slot.
    sequences: Vec<u32>,
}

impl<W: Write + Seek> Recorder<W> {
    /// Starts an MCAP with the `ros2` profile and zstd chunks.
    pub fn new(w: W) -> Result<Self, RecordError> {
        Self::with_options(w, RecordOptions::default())
    }

    /// Starts an MCAP with the `ros2` profile and chunks cut and compressed as `o` says.
    pub fn with_options(w: W, o: RecordOptions) -> Result<Self, RecordError> {
        let library = concat!("quadsim ", env!("CARGO_PKG_VERSION"));
        Ok(Recorder {
            out: McapOut::new(w, "ros2", library, o.chunk_size, o.level, o.compress_aside)?,
            buf: Vec::with_capacity(1024),
            stats: RecordStats::default(),
            schemas: BTreeMap::new(),
            sequences: Vec::new(),
        })
    }

    /// Adds a topic of type `ty` with the QoS its publisher offers.
    /// Channels so far.
    pub fn channels(&self) -> usize {
        self.stats.per_topic.len()
    }

    pub fn add_topic(
        &mut self,
        topic: &str,
        ty: &MsgType,
        qos: &Qos,
    ) -> Result<ChannelId, RecordError> {
        let schema_id = match self.schemas.get(ty.name) {
            Some(&id) => id,
            None => {
                let id = self.schemas.len() as u16 + 1;
                self.out
                    .schema(id, ty.name, "ros2msg", ty.schema_text().as_bytes())?;
                self.schemas.insert(ty.name.to_string(), id);
                id
            }
        };
        let id = ChannelId::nth(self.stats.per_topic.len())?;
        self.out.channel(Channel {
            id: id.mcap,
            schema_id,
            topic: topic.to_string(),
            message_encoding: "cdr".to_string(),
            metadata: BTreeMap::from([
                ("offered_qos_profiles".to_string(), qos.rosbag2_yaml()),
                ("topic_type_hash".to_string(), ty.hash.to_string()),
            ]),
        })?;
        self.stats.per_topic.push((topic.to_string(), 0));
        self.sequences.push(0);
        Ok(id)
    }

    /// Writes `msg` as CDR, logged and published at `t`.
    pub fn write<T: Serialize>(
        &mut self,
        ch: ChannelId,
        t: Stamp,
        msg: &T,
    ) -> Result<(), RecordError> {
        let mut buf = std::mem::take(&mut self.buf);
        to_cdr(msg, &mut buf);
        let r = self.write_raw(ch, t, t, &buf);
        self.buf = buf;
        r
    }

    /// Writes an already serialized message (CDR with its encapsulation header), the channel's
    /// next in sequence.
    pub fn write_raw(
        &mut self,
        ch: ChannelId,
        log_time: Stamp,
        publish_time: Stamp,
        data: &[u8],
    ) -> Result<(), RecordError> {
        let sequence = self.sequences[ch.slot].wrapping_add(1);
        let header = MessageHeader {
            channel_id: ch.mcap,
            sequence,
            log_time: log_time.nanos(),
            publish_time: publish_time.nanos(),
        };
        self.out.message(&header, data)?;
        self.sequences[ch.slot] = sequence;
        self.stats.messages += 1;
        self.stats.payload_bytes += data.len() as u64;
        self.stats.per_topic[ch.slot].1 += 1;
        Ok(())
    }

    /// A named metadata record (string keys and values).
    pub fn metadata(
        &mut self,
        name: &str,
        entries: BTreeMap<String, String>,
    ) -> Result<(), RecordError> {
        self.out.metadata(&Metadata {
            name: name.to_string(),
            metadata: entries,
        })?;
        Ok(())
    }

    /// A file attached to the recording (e.g. the config).
    pub fn attach(
        &mut self,
        name: &str,
        media_type: &str,
        t: Stamp,
        data: &[u8],
    ) -> Result<(), RecordError> {
        self.out.attach(&Attachment {
            log_time: t.nanos(),
            create_time: t.nanos(),
            name: name.to_string(),
            media_type: media_type.to_string(),
            data: Cow::Borrowed(data),
        })?;
        Ok(())
    }

    /// Closes the open chunk so that everything written so far survives a crash.
    pub fn flush(&mut self) -> Result<(), RecordError> {
        self.out.flush()?;
        Ok(())
    }

    pub fn stats(&self) -> &RecordStats {
        &self.stats
    }

    /// Writes the summary (statistics, indexes) and the footer; returns the inner writer.
    /// Topics that no message followed (in a recording without messages, all of them) are left
    /// out rather than written into a chunk of their own.
    pub fn finish(self) -> Result<(W, RecordStats), RecordError> {
        Ok((self.out.finish()?, self.stats))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ros::msgs::{Command, PoseStamped};
    use crate::ros::schema;
    use std::io::Cursor;

    #[test]
    fn mcap_errors_show_their_causes() {
        let e = RecordError::from(mcap::McapError::Io(std::io::Error::other("disk full")));
        assert!(matches!(e, RecordError::Mcap(_)));
        assert!(e.to_string().contains("disk full"), "{e}");
        assert_eq!(
            RecordError::NotMcap.to_string(),
            "recording: not an MCAP file: it does not start with a header"
        );
    }

    fn recorder() -> (Recorder<Cursor<Vec<u8>>>, ChannelId, ChannelId) {
        let mut rec = Recorder::new(Cursor::new(Vec::new())).unwrap();
        let pose = rec
            .add_topic("/quad/pose", &schema::POSE_STAMPED, &Qos::STATE)
            .unwrap();
        let cmd = rec
            .add_topic("/quad/cmd", &schema::COMMAND, &Qos::STATE)
            .unwrap();
        (rec, pose, cmd)
    }

    fn ms(k: u64) -> Stamp {
        Stamp::from_nanos(k * 1_000_000)
    }

    #[test]
    fn no_chunk_is_closed_without_a_message_and_each_channel_counts_from_one() {
        let (mut rec, pose, cmd) = recorder();
        // As a session starts: topics, then the config as metadata and attachment, then a flush
        // at the first tick boundary before anything was recorded.
        rec.metadata("quadsim", BTreeMap::from([("k".into(), "v".into())]))
            .unwrap();
        rec.attach("config.yaml", "application/yaml", Stamp::ZERO, b"a: 1\n")
            .unwrap();
        rec.flush().unwrap();
        let mut cmds = 0;
        for k in 0..1000u64 {
            rec.write(pose, ms(k), &PoseStamped::default()).unwrap();
            if k % 7 == 3 {
                rec.write(cmd, ms(k), &Command::default()).unwrap();
                cmds += 1;
            }
            if k % 100 == 99 {
                rec.flush().unwrap();
                rec.flush().unwrap(); // twice: nothing new in between
            }
            if k == 500 {
                rec.metadata("mid", BTreeMap::new()).unwrap();
            }
        }
        rec.metadata("quadsim.stats", BTreeMap::new()).unwrap();
        let (w, stats) = rec.finish().unwrap();
        assert_eq!(stats.messages, 1000 + cmds);
        let bytes = w.into_inner();
        let seqs = crate::record::sequences_checking_chunks(&bytes);
        assert_eq!(seqs["/quad/pose"], (1..=1000).collect::<Vec<u32>>());
        assert_eq!(seqs["/quad/cmd"], (1..=cmds as u32).collect::<Vec<u32>>());
        let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
        assert_eq!(summary.chunk_indexes.len(), 11); // 10 flushes with news, and the metadata
        let names: Vec<_> = summary.metadata_indexes.iter().map(|m| &m.name).collect();
        assert_eq!(names, ["quadsim", "mid", "quadsim.stats"]);
        assert_eq!(summary.attachment_indexes.len(), 1);
        // The channels carry rosbag2's metadata, the type hash included.
        let cmd_ch = summary
            .channels
            .values()
            .find(|c| c.topic == "/quad/cmd")
            .unwrap();
        assert_eq!(
            cmd_ch.metadata["topic_type_hash"],
            "RIHS01_cbd615bf61118ec517c59c9d6c7ffd960315240e63073227d31f1839bb8c81fc"
        );
        assert_eq!(
            cmd_ch.schema.as_ref().unwrap().name,
            "quadsim_msgs/msg/Command"
        );
        assert!(cmd_ch.metadata["offered_qos_profiles"].contains("reliability:"));
    }

    #[test]
    fn a_topic_added_between_chunks_waits_for_the_next_message() {
        let (mut rec, pose, _) = recorder();
        rec.write(pose, ms(0), &PoseStamped::default()).unwrap();
        // While a chunk is open the channel goes into it; after a flush it waits.
        let twist = rec
            .add_topic("/quad/twist", &schema::TWIST_STAMPED, &Qos::STATE)
            .unwrap();
        rec.flush().unwrap();
        let imu = rec
            .add_topic("/quad/imu", &schema::IMU, &Qos::STATE)
            .unwrap();
        rec.metadata("m", BTreeMap::new()).unwrap();
        rec.flush().unwrap();
        rec.write(imu, ms(1), &crate::ros::msgs::Imu::default())
            .unwrap();
        rec.write(twist, ms(1), &crate::ros::msgs::TwistStamped::default())
            .unwrap();
        rec.write(pose, ms(1), &PoseStamped::default()).unwrap();
        let bytes = rec.finish().unwrap().0.into_inner();
        let seqs = crate::record::sequences_checking_chunks(&bytes);
        assert_eq!(seqs["/quad/pose"], [1, 2]);
        assert_eq!(seqs["/quad/twist"], [1]);
        assert_eq!(seqs["/quad/imu"], [1]);
    }

    #[test]
    fn a_recording_without_messages_has_no_chunk() {
        let (mut rec, _, _) = recorder();
        rec.metadata("quadsim", BTreeMap::new()).unwrap();
        rec.flush().unwrap();
        let bytes = rec.finish().unwrap().0.into_inner();
        let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
        assert!(summary.chunk_indexes.is_empty());
        assert_eq!(summary.stats.unwrap().message_count, 0);
        assert_eq!(summary.metadata_indexes.len(), 1);
    }
}
