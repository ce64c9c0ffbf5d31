//! [`Recorder`]: an MCAP writer over any `Write + Seek`, with typed channels. Errors are
//! returned, never swallowed: call [`Recorder::finish`].

use mcap::records::{MessageHeader, Metadata};
use mcap::{Attachment, Compression, WriteOptions, Writer};
use serde::Serialize;
use std::borrow::Cow;
use std::collections::BTreeMap;
use std::io::{Seek, Write};

use crate::ros::msgs::to_cdr;
use crate::ros::qos::Qos;
use crate::ros::schema::MsgType;
use crate::time::SimTime;

/// A channel added with [`Recorder::add_topic`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ChannelId {
    mcap: u16,
    slot: usize,
}

#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    /// An MCAP error with its whole cause chain (the mcap crate hides I/O errors such as a full
    /// disk behind "Record parse failed").
    #[error("recording: {0}")]
    Mcap(String),
    #[error("recording: {0}")]
    Io(#[from] std::io::Error),
}

impl From<mcap::McapError> for RecordError {
    fn from(e: mcap::McapError) -> Self {
        let mut msg = e.to_string();
        let mut cause = std::error::Error::source(&e);
        while let Some(c) = cause {
            msg.push_str(": ");
            msg.push_str(&c.to_string());
            cause = c.source();
        }
        RecordError::Mcap(msg)
    }
}

impl From<super::reader::ReadError> for RecordError {
    fn from(e: super::reader::ReadError) -> Self {
        match e {
            super::reader::ReadError::Mcap(m) => m.into(),
            other => RecordError::Mcap(other.to_string()),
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

pub struct Recorder<W: Write + Seek> {
    writer: Writer<W>,
    buf: Vec<u8>,
    stats: RecordStats,
}

impl<W: Write + Seek> Recorder<W> {
    /// Starts an MCAP with the `ros2` profile and zstd chunks.
    pub fn new(w: W) -> Result<Self, RecordError> {
        let options = WriteOptions::new()
            .profile("ros2")
            .library(concat!("quadsim ", env!("CARGO_PKG_VERSION")))
            .compression(Some(Compression::Zstd))
            .compression_level(1)
            .compression_threads(0);
        Ok(Recorder {
            writer: options.create(w)?,
            buf: Vec::with_capacity(1024),
            stats: RecordStats::default(),
        })
    }

    /// Adds a topic of type `ty` with the QoS its publisher offers.
    pub fn add_topic(
        &mut self,
        topic: &str,
        ty: &MsgType,
        qos: &Qos,
    ) -> Result<ChannelId, RecordError> {
        let schema = self
            .writer
            .add_schema(ty.name, "ros2msg", ty.schema_text().as_bytes())?;
        let metadata = BTreeMap::from([
            ("offered_qos_profiles".to_string(), qos.rosbag2_yaml()),
            ("topic_type_hash".to_string(), ty.hash.to_string()),
        ]);
        let mcap = self.writer.add_channel(schema, topic, "cdr", &metadata)?;
        self.stats.per_topic.push((topic.to_string(), 0));
        Ok(ChannelId {
            mcap,
            slot: self.stats.per_topic.len() - 1,
        })
    }

    /// Writes `msg` as CDR, logged and published at `t`.
    pub fn write<T: Serialize>(
        &mut self,
        ch: ChannelId,
        t: SimTime,
        msg: &T,
    ) -> Result<(), RecordError> {
        let mut buf = std::mem::take(&mut self.buf);
        to_cdr(msg, &mut buf);
        let r = self.write_raw(ch, t, t, &buf);
        self.buf = buf;
        r
    }

    /// Writes an already serialized message (CDR with its encapsulation header).
    pub fn write_raw(
        &mut self,
        ch: ChannelId,
        log_time: SimTime,
        publish_time: SimTime,
        data: &[u8],
    ) -> Result<(), RecordError> {
        let header = MessageHeader {
            channel_id: ch.mcap,
            sequence: 0,
            log_time: log_time.nanos(),
            publish_time: publish_time.nanos(),
        };
        self.writer.write_to_known_channel(&header, data)?;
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
        self.writer.write_metadata(&Metadata {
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
        t: SimTime,
        data: &[u8],
    ) -> Result<(), RecordError> {
        self.writer.attach(&Attachment {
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
        self.writer.flush()?;
        Ok(())
    }

    pub fn stats(&self) -> &RecordStats {
        &self.stats
    }

    /// Writes the summary (statistics, indexes) and the footer; returns the inner writer.
    pub fn finish(mut self) -> Result<(W, RecordStats), RecordError> {
        self.writer.finish()?;
        let stats = std::mem::take(&mut self.stats);
        Ok((self.writer.into_inner(), stats))
    }
}
