//! The live view as a sink of the loop: each tick's messages copied into a pooled batch and
//! handed over without waiting (no allocation once the batches have grown); the node's channels
//! ([`node_spec`]) and which channel each (topic, vehicle) goes to.

use std::sync::atomic::Ordering;
use std::sync::mpsc::{Receiver, Sender, SyncSender, TrySendError};
use std::sync::Arc;

use super::{Batch, LiveChannel, LiveCounters, LiveSpec};
use crate::ros::outputs::{self, Scope};
use crate::ros::schema;
use crate::ros::topics::{ByTopic, PerTopic, Topic, Topics};
use crate::sink::{Frame, Sink};

/// Which channel each (topic, vehicle) of a node goes to.
pub type ChannelMap = PerTopic<usize>;

/// The topics of `scope` the view serves (as the table of [`outputs`] declares them).
fn served(scope: Scope) -> impl Iterator<Item = Topic> {
    outputs::each(scope, |o| o.live).map(|o| o.topic)
}

/// Appends `topics`' channels of `scope` that `keep` keeps to `channels`: which channel each
/// topic is.
fn add(
    channels: &mut Vec<LiveChannel>,
    topics: &Topics,
    scope: Scope,
    keep: impl Fn(Topic) -> bool,
) -> ByTopic<usize> {
    let mut by = ByTopic::default();
    for topic in served(scope).filter(|t| keep(*t)) {
        by[topic as usize] = Some(channels.len());
        channels.push(LiveChannel::of(topics.name(topic), schema::of(topic)));
    }
    by
}

/// The live view of a node with `fleet`'s topics: every vehicle's topics, the node's, the
/// scene (`<ns>/scene` beside `<ns>/markers`) and the URDF (`robot_description`, CDR), latched.
/// `/clock` only with `sim_clock` (the lockstep and fast clocks: in real time there is none).
pub fn node_spec(
    fleet: &[Topics],
    robot_description: Vec<u8>,
    sim_clock: bool,
) -> (LiveSpec, ChannelMap) {
    let mut spec = LiveSpec::default();
    let vehicles = fleet
        .iter()
        .map(|t| add(&mut spec.channels, t, Scope::Vehicle, |_| true))
        .collect();
    let node = fleet.first().cloned().unwrap_or_default();
    let global = add(&mut spec.channels, &node, Scope::Node, |t| {
        sim_clock || t != Topic::Clock
    });
    let map = ChannelMap {
        vehicles,
        node: global,
    };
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
    /// A vehicle spawned mid-session: its topics become channels from its first tick on
    /// (allocates: a spawn is rare).
    fn add_vehicle(&mut self, topics: &Topics) -> Result<(), String> {
        let mut list = Vec::new();
        let mut by = add(&mut list, topics, Scope::Vehicle, |_| true);
        for c in by.iter_mut().flatten() {
            *c += self.channels;
        }
        self.channels += list.len();
        self.added
            .send(list)
            .map_err(|_| "the live view has stopped".to_string())?;
        self.map.vehicles.push(by);
        Ok(())
    }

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

#[cfg(test)]
mod tests {
    use super::*;

    fn topics_of(spec: &LiveSpec) -> Vec<&str> {
        spec.channels.iter().map(|c| c.topic.as_str()).collect()
    }

    #[test]
    fn clock_is_served_only_with_a_sim_clock() {
        let fleet = [Topics::default()];
        let (realtime, map) = node_spec(&fleet, Vec::new(), false);
        assert!(!topics_of(&realtime).contains(&"/clock"));
        assert_eq!(map.of(Topic::Clock, 0), None);
        assert!(topics_of(&realtime).contains(&"/diagnostics"));
        let (sim, map) = node_spec(&fleet, Vec::new(), true);
        let c = map.of(Topic::Clock, 0).expect("a /clock channel");
        assert_eq!(sim.channels[c].topic, "/clock");
        assert_eq!(sim.channels.len(), realtime.channels.len() + 1);
        // The latched URDF's and the markers' channels are where they are said to be.
        for spec in [&realtime, &sim] {
            let (urdf, _, _) = spec.latched.as_ref().expect("latched");
            assert_eq!(spec.channels[*urdf].topic, "/quad/robot_description");
            assert_eq!(
                spec.channels[spec.markers.expect("markers")].topic,
                "/quad/markers"
            );
        }
    }
}
