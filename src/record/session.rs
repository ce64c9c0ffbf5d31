//! [`SessionLog`]: what a run records (docs/recordings.md), shared by offline runs and the node. Messages
//! are serialized into a batch on the caller's thread (or copied in, already serialized, with
//! [`SessionLog::push_cdr`]) and handed to the recorder thread, which compresses and writes them
//! and hands the emptied batch back for reuse: no allocation on the caller's thread in steady
//! state.

use std::collections::BTreeMap;
use std::io::{Seek, Write};

use super::thread::NewTopic;
use super::{
    Batch, ChannelId, RecordError, RecordOptions, RecordStats, Recorder, RecorderThread,
    RecorderWatch, WriterGone,
};
use crate::config::QosParams;
use crate::ros::msgs::Command;
use crate::ros::outputs::{self, Scope};
use crate::ros::topics::{ByTopic, PerTopic, Topic, Topics};
use crate::time::Stamp;

/// Which of the optional topics a run records besides state and commands.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Extras {
    pub tf: bool,
    pub clock: bool,
    pub diagnostics: bool,
    /// `/parameter_events` (the node's parameter changes).
    pub parameter_events: bool,
    /// `markers` (the rotor thrust arrows and paths).
    pub markers: bool,
    /// `robot_description` (the URDF, once).
    pub robot_description: bool,
    /// `input_events`: the input stream (every input event but the commands, in-stream at its
    /// tick): a node session's. An offline run's only inputs are its commands.
    pub input_events: bool,
}

impl Extras {
    /// Whether the run records the node's topic `t` (a vehicle's are always recorded).
    fn records(&self, t: Topic) -> bool {
        match t {
            Topic::Tf => self.tf,
            Topic::Clock => self.clock,
            Topic::Diagnostics => self.diagnostics,
            Topic::ParameterEvents => self.parameter_events,
            Topic::Markers => self.markers,
            Topic::RobotDescription => self.robot_description,
            Topic::InputEvents => self.input_events,
            Topic::Pose | Topic::Twist | Topic::Odom | Topic::Imu | Topic::Cmd => true,
        }
    }
}

/// The channel of each (topic, vehicle) the run records.
type Channels = PerTopic<ChannelId>;

/// The recorded topics of `scope` (as the table of [`outputs`] declares them) that `extras`
/// keeps, named as in `t`: (topic, name, type, QoS).
fn recorded(scope: Scope, t: &Topics, qos: &QosParams, extras: &Extras) -> Vec<(Topic, NewTopic)> {
    outputs::each(scope, |o| o.recorded)
        .filter(|o| extras.records(o.topic))
        .map(|o| (o.topic, (t.name(o.topic).to_string(), o.ty, (o.qos)(qos))))
        .collect()
}

/// Adds `list`'s channels to `rec`, by topic.
fn add_all<W: Write + Seek>(
    rec: &mut Recorder<W>,
    list: Vec<(Topic, NewTopic)>,
) -> Result<ByTopic<ChannelId>, RecordError> {
    let mut by = ByTopic::default();
    for (topic, (name, ty, q)) in list {
        by[topic as usize] = Some(rec.add_topic(&name, ty, &q)?);
    }
    Ok(by)
}

/// Queued jobs (batches, flushes, metadata) the recorder thread accepts before a producer waits
/// (or, with [`SessionLog::hand_over_now`], drops).
const QUEUE_DEPTH: usize = 8;

/// Batches a producer could not hand over (the writer fell behind) and what they held.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Dropped {
    pub batches: u64,
    pub messages: u64,
}

pub struct SessionLog<W: Write + Seek + Send + 'static> {
    th: RecorderThread<W>,
    batch: Batch,
    ch: Channels,
    /// Channels in the file so far.
    channels: usize,
    handed: u64,
    dropped: Dropped,
}

impl<W: Write + Seek + Send + 'static> SessionLog<W> {
    /// Starts the recording: channels (the optional topics', then each vehicle's of `topics`),
    /// the `quadsim` metadata record and the config attachment are written before the recorder
    /// thread takes over.
    pub fn start(
        w: W,
        topics: &[Topics],
        qos: &QosParams,
        extras: Extras,
        metadata: BTreeMap<String, String>,
        config_yaml: &str,
    ) -> Result<Self, RecordError> {
        let o = RecordOptions::default();
        Self::start_with_options(w, o, topics, qos, extras, metadata, config_yaml)
    }

    /// [`SessionLog::start`] with chunks cut and compressed as `options` say (benches).
    pub fn start_with_options(
        w: W,
        options: RecordOptions,
        fleet: &[Topics],
        qos: &QosParams,
        extras: Extras,
        metadata: BTreeMap<String, String>,
        config_yaml: &str,
    ) -> Result<Self, RecordError> {
        let mut rec = Recorder::with_options(w, options)?;
        let topics = fleet.first().ok_or(RecordError::NoVehicle)?;
        let node = add_all(&mut rec, recorded(Scope::Node, topics, qos, &extras))?;
        let vehicles = fleet
            .iter()
            .map(|t| add_all(&mut rec, recorded(Scope::Vehicle, t, qos, &extras)))
            .collect::<Result<_, RecordError>>()?;
        let ch = Channels { node, vehicles };
        rec.metadata("quadsim", metadata)?;
        rec.attach(
            "config.yaml",
            "application/yaml",
            Stamp::ZERO,
            config_yaml.as_bytes(),
        )?;
        let channels = rec.channels();
        let th = RecorderThread::spawn(rec, QUEUE_DEPTH)?;
        Ok(SessionLog {
            batch: th.spare().unwrap_or_default(),
            th,
            ch,
            channels,
            handed: 0,
            dropped: Dropped::default(),
        })
    }

    /// A message of `topic` (of vehicle `vehicle`; 0 for the global topics) already
    /// serialized as CDR (encapsulation header included: exactly what `ros::msgs::to_cdr`
    /// writes), logged and published at `t`. Ignored for an optional topic this session does
    /// not record. Copies the bytes into the batch: no allocation once the batches have grown
    /// to their steady size.
    pub fn push_cdr(&mut self, topic: Topic, vehicle: usize, t: Stamp, cdr: &[u8]) {
        if let Some(ch) = self.ch.of(topic, vehicle) {
            self.batch.push_cdr(ch, t, cdr);
        }
    }

    /// A command for `vehicle` as received, logged at `t` (the tick it was applied at).
    pub fn command(&mut self, vehicle: usize, t: Stamp, c: &Command) {
        if let Some(ch) = self.ch.of(Topic::Cmd, vehicle) {
            self.batch.push(ch, t, c);
        }
    }

    /// A vehicle spawned mid-session: its channels (`topics`' pose, twist, odom, imu, cmd),
    /// recorded from now on as vehicle `ch.vehicles.len()`. Hands over the batch first and
    /// waits for room (a spawn is rare; the loop may wait for the writer once).
    pub fn add_vehicle(&mut self, topics: &Topics, qos: &QosParams) -> Result<(), RecordError> {
        let list = recorded(Scope::Vehicle, topics, qos, &Extras::default());
        let mut ids = ByTopic::default();
        for (i, (topic, _)) in list.iter().enumerate() {
            ids[*topic as usize] = Some(ChannelId::nth(self.channels + i)?);
        }
        let gone = |_| RecordError::Io(std::io::Error::other("the recorder stopped"));
        self.hand_over().map_err(gone)?;
        let n = list.len();
        self.th
            .add_topics(list.into_iter().map(|(_, t)| t).collect())
            .map_err(gone)?;
        self.channels += n;
        self.ch.vehicles.push(ids);
        Ok(())
    }

    /// Messages in the batch not yet handed over.
    pub fn pending(&self) -> usize {
        self.batch.len()
    }

    /// The next batch to fill: one of the pool, emptied by the writer (a new one only if the pool
    /// were ever empty, which its size rules out).
    fn next_batch(&mut self) {
        self.batch = self.th.spare().unwrap_or_default();
    }

    /// Hands the batch to the writer, waiting while its queue is full (nothing is lost).
    pub fn hand_over(&mut self) -> Result<(), WriterGone> {
        self.handed += self.batch.len() as u64;
        let r = self.th.send(std::mem::take(&mut self.batch));
        self.next_batch();
        r
    }

    /// Hands the batch to the writer without waiting, then asks it to close its chunk (so that a
    /// crash loses at most what came after). A full queue drops the batch and counts it.
    pub fn hand_over_now(&mut self) -> Result<(), WriterGone> {
        let n = self.batch.len() as u64;
        match self.th.try_send(std::mem::take(&mut self.batch)) {
            Ok(()) => {
                self.handed += n;
                self.next_batch();
                self.th.try_flush()
            }
            Err(Ok(mut lost)) => {
                self.dropped.batches += 1;
                self.dropped.messages += n;
                lost.clear();
                self.batch = lost;
                Ok(())
            }
            Err(Err(gone)) => Err(gone),
        }
    }

    /// Messages handed to the writer so far.
    pub fn handed(&self) -> u64 {
        self.handed
    }

    pub fn dropped(&self) -> Dropped {
        self.dropped
    }

    /// A handle other threads can use to see whether (and why) the writer failed.
    pub fn watch(&self) -> RecorderWatch {
        self.th.watch()
    }

    /// What the writer thread has written so far: (messages, compressed bytes).
    pub fn written(&self) -> (u64, u64) {
        self.th.progress()
    }

    /// Hands over what is left, adds the closing `quadsim.stats` metadata, finishes the file.
    pub fn finish(self, stats: BTreeMap<String, String>) -> Result<(W, RecordStats), RecordError> {
        // A failed send means the writer stopped; finish() then reports its error.
        let _ = self
            .th
            .send(self.batch)
            .and_then(|()| self.th.metadata("quadsim.stats", stats));
        self.th.finish()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::convert::StateMessages;
    use crate::ros::msgs::{to_cdr, Clock, DiagnosticArray, TfMessage};
    use std::io::Cursor;

    #[test]
    fn a_session_numbers_each_topic_from_one_and_writes_no_chunk_without_messages() {
        let topics = Topics::default();
        let extras = Extras {
            tf: true,
            clock: true,
            diagnostics: true,
            parameter_events: false,
            ..Extras::default()
        };
        let mut log = SessionLog::start(
            Cursor::new(Vec::new()),
            std::slice::from_ref(&topics),
            &QosParams::default(),
            extras,
            BTreeMap::from([("mode".into(), "sim".into())]),
            "a: 1\n",
        )
        .unwrap();
        log.hand_over_now().unwrap(); // a tick boundary before anything was recorded
        let cdr = |m: &dyn Fn(&mut Vec<u8>)| {
            let mut b = Vec::new();
            m(&mut b);
            b
        };
        let state = StateMessages::new(0.0, 0.0);
        let each = [
            (Topic::Pose, cdr(&|b| to_cdr(&state.pose, b))),
            (Topic::Twist, cdr(&|b| to_cdr(&state.twist, b))),
            (Topic::Odom, cdr(&|b| to_cdr(&state.odom, b))),
            (Topic::Imu, cdr(&|b| to_cdr(&state.imu, b))),
            (Topic::Tf, cdr(&|b| to_cdr(&TfMessage::default(), b))),
            (Topic::Clock, cdr(&|b| to_cdr(&Clock::default(), b))),
        ];
        let diagnostics = cdr(&|b| to_cdr(&DiagnosticArray::default(), b));
        for k in 0..300u64 {
            let t = Stamp::from_nanos(k * 1_000_000);
            for (topic, data) in &each {
                log.push_cdr(*topic, 0, t, data);
            }
            if k % 100 == 0 {
                log.push_cdr(Topic::Diagnostics, 0, t, &diagnostics);
            }
            if k % 30 == 0 {
                log.command(0, t, &Command::default());
            }
            log.hand_over().unwrap();
            if k % 100 == 99 {
                log.th.flush().unwrap();
            }
        }
        let (w, _) = log.finish(BTreeMap::new()).unwrap();
        let bytes = w.into_inner();
        let seqs = crate::record::sequences_checking_chunks(&bytes);
        let counts = |n: u32| (1..=n).collect::<Vec<u32>>();
        for topic in [
            &topics.pose,
            &topics.twist,
            &topics.odom,
            &topics.imu,
            &topics.tf,
            &topics.clock,
        ] {
            assert_eq!(seqs[topic], counts(300), "{topic}");
        }
        assert_eq!(seqs[&topics.diagnostics], counts(3));
        assert_eq!(seqs[&topics.cmd], counts(10));
        // Every channel carries its type's Jazzy hash; /quad/cmd the one rosidl gives Command.
        let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
        for ch in summary.channels.values() {
            let hash = &ch.metadata["topic_type_hash"];
            assert!(
                hash.starts_with("RIHS01_") && hash.len() == 71,
                "{}: {hash:?}",
                ch.topic
            );
        }
        let cmd = summary
            .channels
            .values()
            .find(|c| c.topic == topics.cmd)
            .unwrap();
        assert_eq!(
            cmd.metadata["topic_type_hash"],
            "RIHS01_cbd615bf61118ec517c59c9d6c7ffd960315240e63073227d31f1839bb8c81fc"
        );
    }
}
