//! One tick's messages, each encoded to CDR once ([`Encoded::encode`]): the recorder writes
//! these bytes and the DDS thread publishes the same bytes. The buffers are reused from tick to
//! tick, so encoding allocates nothing once they have grown.

use super::msgs::{to_cdr, DiagnosticArray};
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

/// A tick's encoded messages; the optional ones are empty on ticks without them.
#[derive(Clone, Debug, Default)]
pub struct Encoded {
    /// One per vehicle.
    pub states: Vec<StateCdr>,
    /// Which state topics are due (pose, twist, odom, imu): the others are not encoded, their
    /// buffers stale.
    pub due: [bool; 4],
    /// Which vehicles exist (a deleted one's buffers are stale).
    pub active: Vec<bool>,
    pub tf: Option<Vec<u8>>,
    /// `markers`, on the ticks they are due.
    pub markers: Option<Vec<u8>>,
    pub clock: Option<Vec<u8>>,
    pub diagnostics: Option<Vec<u8>>,
    /// `/parameter_events`, on a tick that applied parameter changes.
    pub parameter_event: Option<Vec<u8>>,
    /// Spare buffers of the optional messages, kept for their capacity (not part of the
    /// content: two frames with the same messages are equal whatever their spares).
    pub spare: Vec<Vec<u8>>,
}

/// Fills an optional message's slot with `write` (a buffer from `spare` if it has none), or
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

fn put<T: serde::Serialize>(slot: &mut Option<Vec<u8>>, spare: &mut Vec<Vec<u8>>, m: Option<&T>) {
    fill(slot, spare, m.map(|m| move |b: &mut Vec<u8>| to_cdr(m, b)));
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
            && (
                &self.tf,
                &self.markers,
                &self.clock,
                &self.diagnostics,
                &self.parameter_event,
            ) == (
                &o.tf,
                &o.markers,
                &o.clock,
                &o.diagnostics,
                &o.parameter_event,
            )
    }
}

impl Encoded {
    /// Encodes `out` (and the diagnostics, when given) in place.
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
        put(&mut self.tf, &mut self.spare, out.tf);
        put(&mut self.markers, &mut self.spare, out.markers);
        put(&mut self.clock, &mut self.spare, out.clock.as_ref());
        put(&mut self.diagnostics, &mut self.spare, diagnostics);
        put(
            &mut self.parameter_event,
            &mut self.spare,
            out.parameter_event,
        );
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
        for (d, s) in [
            (&mut self.tf, &src.tf),
            (&mut self.markers, &src.markers),
            (&mut self.clock, &src.clock),
            (&mut self.diagnostics, &src.diagnostics),
            (&mut self.parameter_event, &src.parameter_event),
        ] {
            let write = s.as_deref().map(|s| move |b: &mut Vec<u8>| copy(b, s));
            fill(d, &mut self.spare, write);
        }
    }
}
