//! The frame publisher: takes each tick's encoded frame from the loop link, publishes its
//! bytes on the node's writers (each live vehicle's state topics that are due, /tf and markers
//! on state ticks; /clock, /diagnostics and /parameter_events whenever they come), times the
//! handoff, and hands the box back to the loop to be refilled.

use ros2_client::dds::rustdds::Timestamp;
use ros2_client::Publisher;

use crate::dds::link::{DdsEnd, TickFrame};
use crate::dds::raw::RawCdr;
use crate::os;
use crate::ros::outputs::{self, Scope};
use crate::ros::topics::Topic;

use super::entities::Entities;
use super::report::DdsReport;

/// Publishes the frames the loop queued.
pub(super) struct FramePublisher {
    /// The state's header stamps are wall-clock times (realtime), which say when a tick was
    /// due: only then is the stamp-to-queued time measured.
    pub wall_stamps: bool,
}

impl FramePublisher {
    /// Publishes every frame waiting in `link`, oldest first, returning each box to the loop.
    pub fn publish_queued(&self, e: &Entities, link: &DdsEnd, r: &mut DdsReport) {
        while let Some(b) = link.outgoing.pop() {
            self.publish(e, &b, r);
            link.spare.push(b);
        }
    }

    /// Publishes one frame (`publish()` takes its message: the copies of the bytes are made
    /// here, and the box goes back to the loop to be refilled). The frame's writes wake
    /// RustDDS's event loop once, when the frame is written (vendor/rustdds patch 8), so the
    /// loop sends the whole frame in one pass: one datagram per destination, not one per
    /// message. Each writer writes at most one sample of a frame, so a write that waits for a
    /// reliable window waits only for earlier frames' samples, which are already on their way.
    ///
    /// Every message of the frame carries one source timestamp, taken here (vendor/ros2-client
    /// patch 3), so a datagram holding the frame holds one INFO_TS (vendor/rustdds patch 8
    /// writes a repeated one once), not one per message, and the clock is read once a frame.
    fn publish(&self, e: &Entities, b: &TickFrame, r: &mut DdsReport) {
        let _one_wake = e.dp.hold_writer_wakes();
        let at = Timestamp::now();
        let taken = os::monotonic_ns();
        if b.state {
            self.time_handoff(b, taken, r);
            let live = b.cdr.states.iter().zip(&e.vehicles);
            for (s, v) in live.filter_map(|(s, v)| Some((s, v.as_ref()?))) {
                let writers = Topic::STATE.map(|t| v.writers.get(t));
                for ((w, cdr), due) in writers.into_iter().zip(s.each()).zip(b.cdr.due) {
                    if due {
                        raw(w, cdr, at, r);
                    }
                }
            }
            Self::node_messages(e, b, true, at, r);
            r.handoff
                .publish
                .record(os::monotonic_ns().saturating_sub(taken));
        }
        Self::node_messages(e, b, false, at, r);
    }

    /// The node's messages of `b` that go with its state (`with_state`: /tf, markers, /clock)
    /// or those that do not (/diagnostics, /parameter_events), in the outputs table's order.
    fn node_messages(
        e: &Entities,
        b: &TickFrame,
        with_state: bool,
        at: Timestamp,
        r: &mut DdsReport,
    ) {
        for o in outputs::each(Scope::Node, |o| o.published) {
            if o.with_state == with_state {
                if let Some(cdr) = b.cdr.node(o.topic) {
                    raw(e.node.get(o.topic), cdr, at, r);
                }
            }
        }
    }

    /// Records how long the state of `b`, taken at `taken`, waited to be queued and taken.
    fn time_handoff(&self, b: &TickFrame, taken: u64, r: &mut DdsReport) {
        let wall = os::realtime_ns();
        let waited = taken.saturating_sub(b.queued_ns);
        let h = &mut r.handoff;
        h.queued_to_taken.record(waited);
        // Only wall-clock stamps (realtime) say when the tick was due.
        if self.wall_stamps {
            let lag = wall as i64 - b.stamp_ns as i64 - waited as i64;
            h.stamp_to_queued.record(lag.max(0) as u64);
        }
    }
}

/// Publishes `cdr` (a whole message) on `p` with source timestamp `at`, counting it (a topic
/// the node has no writer of is not published).
fn raw(p: Option<&Publisher<RawCdr>>, cdr: &[u8], at: Timestamp, r: &mut DdsReport) {
    if let Some(p) = p {
        r.count(p.publish_at(RawCdr::of(cdr), at).is_ok());
    }
}
