//! The DDS thread as a [`Sink`] of the loop: each tick's CDR goes over to the DDS thread in a
//! recycled box (no allocation in steady state), and the thread is woken to publish it.

use std::sync::Arc;

use super::link::LoopEnd;
use crate::engine::Health;
use crate::os;
use crate::ros::outputs::{self, Scope};
use crate::sink::{Frame, Sink};

/// The loop's sending half of the link: the same queues and waker as the session's link, whose
/// requests and replies the session keeps (this copy's channels are connected to nothing).
pub struct DdsSink {
    link: LoopEnd,
}

impl DdsSink {
    /// A sink into the queues of `link`.
    pub fn of(link: &LoopEnd) -> Self {
        DdsSink {
            link: LoopEnd {
                outgoing: Arc::clone(&link.outgoing),
                spare: Arc::clone(&link.spare),
                commands: Arc::clone(&link.commands),
                requests: std::sync::mpsc::channel().1,
                replies: std::sync::mpsc::channel().0,
                dds: link.dds.clone(),
                undecodable: Arc::clone(&link.undecodable),
            },
        }
    }
}

impl Sink for DdsSink {
    fn frame(&mut self, f: &Frame<'_>) {
        let state = f.stepped && f.publish;
        // Without a published state, only what does not go with it (/diagnostics, parameter
        // changes).
        let alone = outputs::each(Scope::Node, |o| o.published && !o.with_state);
        if state || alone.into_iter().any(|o| f.cdr.node(o.topic).is_some()) {
            let stamp = f.out.stamp.nanos();
            self.link
                .push_frame(f.cdr, state, stamp, os::monotonic_ns());
        }
        self.link.wake_dds();
    }

    fn health<'s>(&'s self, h: &mut Health<'s>) {
        h.publish_dropped = self.link.outgoing.dropped();
        h.command_dropped = self.link.commands.dropped();
    }
}
