//! The live view as a sink of the loop: each tick's messages copied into a pooled batch and
//! handed over without waiting (no allocation once the batches have grown); the node's channels
//! ([`node_spec`]) and which channel each (topic, vehicle) goes to.

use std::sync::atomic::Ordering;
use std::sync::mpsc::{Receiver, Sender, SyncSender, TrySendError};
use std::sync::Arc;

use super::{Batch, LiveChannel, LiveCounters, LiveSpec};
use crate::ros::schema;
use crate::ros::topics::{Topic, Topics};
use crate::sink::{Frame, Sink};

/// The topics the view serves: each vehicle's, then the node's.
const VEHICLE: [Topic; 5] = [
    Topic::Pose,
    Topic::Twist,
    Topic::Odom,
    Topic::Imu,
    Topic::Cmd,
];
const GLOBAL: [Topic; 5] = [
    Topic::Tf,
    Topic::Markers,
    Topic::Diagnostics,
    Topic::Clock,
    Topic::RobotDescription,
];

/// Which channel each (topic, vehicle) of a node goes to.
#[derive(Clone, Debug, Default)]
pub struct ChannelMap {
    vehicles: Vec<[usize; 5]>,
    global: [usize; 5],
}

impl ChannelMap {
    pub fn of(&self, topic: Topic, vehicle: usize) -> Option<usize> {
        if let Some(i) = VEHICLE.iter().position(|t| *t == topic) {
            return self.vehicles.get(vehicle).map(|c| c[i]);
        }
        let i = GLOBAL.iter().position(|t| *t == topic)?;
        Some(self.global[i])
    }
}

/// The live view of a node with `fleet`'s topics: every vehicle's topics, the node's, the
/// scene (`<ns>/scene` beside `<ns>/markers`) and the URDF (`robot_description`, CDR), latched.
pub fn node_spec(fleet: &[Topics], robot_description: Vec<u8>) -> (LiveSpec, ChannelMap) {
    let mut spec = LiveSpec::default();
    let mut add = |topics: &Topics, topic: Topic| {
        spec.channels
            .push(LiveChannel::of(topics.name(topic), schema::of(topic)));
        spec.channels.len() - 1
    };
    let vehicles = fleet
        .iter()
        .map(|t| VEHICLE.map(|topic| add(t, topic)))
        .collect();
    let node = fleet.first().cloned().unwrap_or_default();
    let global = GLOBAL.map(|topic| add(&node, topic));
    let map = ChannelMap { vehicles, global };
    spec.markers = map.of(Topic::Markers, 0);
    spec.scene_topic = Some(super::scene_topic(&node.markers));
    spec.latched = map
        .of(Topic::RobotDescription, 0)
        .map(|c| (c, 0, robot_description));
    (spec, map)
}

/// The loop's end of the live view.
pub struct LiveSink {
    tx: SyncSender<Batch>,
    spare: Receiver<Batch>,
    /// Channels to add (a spawned vehicle's), made by the live thread before the next batch.
    added: Sender<Vec<LiveChannel>>,
    /// Channels the view has (the index of the next one).
    channels: usize,
    counters: Arc<LiveCounters>,
    map: ChannelMap,
    scratch: Vec<u8>,
}

impl LiveSink {
    pub(super) fn new(
        tx: SyncSender<Batch>,
        spare: Receiver<Batch>,
        added: Sender<Vec<LiveChannel>>,
        channels: usize,
        counters: Arc<LiveCounters>,
    ) -> Self {
        LiveSink {
            tx,
            spare,
            added,
            channels,
            counters,
            map: ChannelMap::default(),
            scratch: Vec::new(),
        }
    }

    /// Routes (topic, vehicle) as `map` says.
    pub fn with_map(mut self, map: ChannelMap) -> Self {
        self.map = map;
        self
    }

    /// A vehicle spawned mid-session: its topics become channels from its first tick on
    /// (allocates: a spawn is rare).
    pub fn add_vehicle(&mut self, topics: &Topics) {
        let list: Vec<LiveChannel> = VEHICLE
            .iter()
            .map(|t| LiveChannel::of(topics.name(*t), schema::of(*t)))
            .collect();
        let first = self.channels;
        self.channels += list.len();
        if self.added.send(list).is_ok() {
            self.map.vehicles.push(std::array::from_fn(|i| first + i));
        }
    }

    /// Hands `b` over, or counts its messages as dropped (a full queue, the view gone).
    pub fn send(&mut self, b: Batch) {
        let n = b.len() as u64;
        match self.tx.try_send(b) {
            Ok(()) => {}
            Err(TrySendError::Full(_) | TrySendError::Disconnected(_)) => {
                self.counters
                    .handoff_dropped
                    .fetch_add(n, Ordering::Relaxed);
            }
        }
    }

    /// An empty batch from the pool, if one is free.
    pub fn batch(&mut self) -> Option<Batch> {
        self.spare.try_recv().ok()
    }

    /// Counts `n` messages dropped (no free batch).
    pub fn drop_messages(&self, n: u64) {
        self.counters
            .handoff_dropped
            .fetch_add(n, Ordering::Relaxed);
    }
}

impl Sink for LiveSink {
    fn frame(&mut self, f: &Frame<'_>) {
        if !f.publish && f.stepped {
            return;
        }
        let map = &self.map;
        match self.spare.try_recv() {
            Ok(mut b) => {
                f.each(&mut self.scratch, |topic, v, t, data| {
                    if let Some(c) = map.of(topic, v) {
                        b.push(c, t.nanos(), data);
                    }
                });
                if b.is_empty() {
                    // Nothing for the view this tick: the empty batch goes round to the pool.
                    let _ = self.tx.try_send(b);
                } else {
                    self.send(b);
                }
            }
            Err(_) => {
                let mut n = 0;
                f.each(&mut self.scratch, |topic, v, _, _| {
                    n += map.of(topic, v).is_some() as u64;
                });
                self.drop_messages(n);
            }
        }
    }
}
