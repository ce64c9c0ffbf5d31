//! One tick's messages, each encoded to CDR once ([`Encoded::encode`]): the recorder writes
//! these bytes and the DDS thread publishes the same bytes. The buffers are reused from tick to
//! tick, so encoding allocates nothing once they have grown.

use super::msgs::{to_cdr, DiagnosticArray};
use super::topics::{ByTopic, Topic};
use crate::convert::StateMessages;
use crate::engine::TickOutput;

/// The CDR (encapsulation header included, as rmw writes and rosbag2 stores it) of one
/// vehicle's four state messages.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct StateCdr {
    pub pose: Vec<u8>,
    pub twist: Vec<u8>,
    pub odom: Vec<u8>,
    pub imu: Vec<u8>,
}

impl StateCdr {
    fn encode(&mut self, m: &StateMessages, due: [bool; 4]) {
        if due[0] {
            to_cdr(&m.pose, &mut self.pose);
        }
        if due[1] {
            to_cdr(&m.twist, &mut self.twist);
        }
        if due[2] {
            to_cdr(&m.odom, &mut self.odom);
        }
        if due[3] {
            to_cdr(&m.imu, &mut self.imu);
        }
    }

    /// The four in topic order (pose, twist, odom, imu).
    pub fn each(&self) -> [&[u8]; 4] {
        [&self.pose, &self.twist, &self.odom, &self.imu]
    }
}

/// A tick's encoded messages; the node's are empty on ticks without them.
#[derive(Clone, Debug, Default)]
pub struct Encoded {
    /// One per vehicle.
    pub states: Vec<StateCdr>,
    /// Which state topics are due (pose, twist, odom, imu): the others are not encoded, their
    /// buffers stale.
    pub due: [bool; 4],
    /// Which vehicles exist (a deleted one's buffers are stale).
    pub active: Vec<bool>,
    /// The node's messages of this tick, by topic (`Topic as usize`): /tf, markers, /clock,
    /// /diagnostics and /parameter_events as due; the rows of `super::outputs` say which.
    pub node: ByTopic<Vec<u8>>,
    /// Spare buffers of the node's messages, kept for their capacity (not part of the
    /// content: two frames with the same messages are equal whatever their spares).
    pub spare: Vec<Vec<u8>>,
}

/// Fills a node message's slot with `write` (a buffer from `spare` if it has none), or
/// empties it into `spare` when the message is absent.
fn fill(
    slot: &mut Option<Vec<u8>>,
    spare: &mut Vec<Vec<u8>>,
    write: Option<impl FnOnce(&mut Vec<u8>)>,
) {
    match write {
        Some(write) => write(slot.get_or_insert_with(|| spare.pop().unwrap_or_default())),
        None => spare.extend(slot.take()),
    }
}

fn copy(dst: &mut Vec<u8>, src: &[u8]) {
    dst.clear();
    dst.extend_from_slice(src);
}

impl PartialEq for Encoded {
    fn eq(&self, o: &Self) -> bool {
        self.due == o.due
            && self.active == o.active
            && self.states == o.states
            && self.node == o.node
    }
}

impl Encoded {
    /// The node's message of `topic` at this tick, if there is one.
    pub fn node(&self, topic: Topic) -> Option<&[u8]> {
        self.node[topic as usize].as_deref()
    }

    /// Encodes `m` as the node's message of `topic`, or empties its slot.
    fn put<T: serde::Serialize>(&mut self, topic: Topic, m: Option<&T>) {
        let write = m.map(|m| move |b: &mut Vec<u8>| to_cdr(m, b));
        fill(&mut self.node[topic as usize], &mut self.spare, write);
    }

    /// Encodes `out` (and the diagnostics, when given) in place: each message of the output
    /// as its topic's CDR.
    pub fn encode(&mut self, out: &TickOutput<'_>, diagnostics: Option<&DiagnosticArray>) {
        self.states.resize_with(out.states.len(), StateCdr::default);
        self.due = out.state_due;
        self.active.clear();
        self.active.extend_from_slice(out.active);
        for ((cdr, m), _) in self
            .states
            .iter_mut()
            .zip(out.states)
            .zip(&self.active)
            .filter(|(_, a)| **a)
        {
            cdr.encode(m, self.due);
        }
        self.put(Topic::Tf, out.tf);
        self.put(Topic::Markers, out.markers);
        self.put(Topic::Clock, out.clock.as_ref());
        self.put(Topic::Diagnostics, diagnostics);
        self.put(Topic::ParameterEvents, out.parameter_event);
    }

    /// Makes `self` a copy of `src`, reusing its buffers (no allocation once they have grown).
    pub fn copy_from(&mut self, src: &Encoded) {
        self.states.resize_with(src.states.len(), StateCdr::default);
        self.due = src.due;
        self.active.clone_from(&src.active);
        for (d, s) in self.states.iter_mut().zip(&src.states) {
            for (d, s) in [
                (&mut d.pose, &s.pose),
                (&mut d.twist, &s.twist),
                (&mut d.odom, &s.odom),
                (&mut d.imu, &s.imu),
            ] {
                copy(d, s);
            }
        }
        for (d, s) in self.node.iter_mut().zip(&src.node) {
            let write = s.as_deref().map(|s| move |b: &mut Vec<u8>| copy(b, s));
            fill(d, &mut self.spare, write);
        }
    }
}
