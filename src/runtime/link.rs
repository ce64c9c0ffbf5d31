//! The handoffs between the loop thread and the DDS thread: bounded lock-free queues that drop
//! their oldest entry when full (the loop never blocks), and a channel for service requests.

use crossbeam_queue::ArrayQueue;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{channel, Receiver, Sender};
use std::sync::Arc;

use crate::ros::convert::StateMessages;
use crate::ros::msgs::{Clock, Command, DiagnosticArray, TfMessage};

/// A message for the DDS thread to publish.
#[derive(Clone, Debug)]
pub enum Outgoing {
    State(Box<StateMessages>),
    Tf(TfMessage),
    Clock(Clock),
    Diagnostics(DiagnosticArray),
}

/// A request from a service client, answered through [`Reply`] with the same `token`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Request {
    /// `~/reset`: back to the initial state.
    Reset { token: u64 },
    /// `~/step` (lockstep): advance `ticks` ticks.
    Step { token: u64, ticks: u32 },
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Reply {
    Reset {
        token: u64,
    },
    /// `tick`: the tick reached; `success` false when not in lockstep mode.
    Step {
        token: u64,
        success: bool,
        tick: u64,
    },
}

/// A queue that keeps the newest `capacity` items, counting what it had to drop.
#[derive(Debug)]
pub struct DropOldest<T> {
    q: ArrayQueue<T>,
    dropped: AtomicU64,
}

impl<T> DropOldest<T> {
    pub fn new(capacity: usize) -> Self {
        DropOldest {
            q: ArrayQueue::new(capacity.max(1)),
            dropped: AtomicU64::new(0),
        }
    }

    pub fn push(&self, item: T) {
        if self.q.force_push(item).is_some() {
            self.dropped.fetch_add(1, Ordering::Relaxed);
        }
    }

    pub fn pop(&self) -> Option<T> {
        self.q.pop()
    }

    pub fn dropped(&self) -> u64 {
        self.dropped.load(Ordering::Relaxed)
    }

    /// Room for at least `n` more items.
    pub fn has_room(&self, n: usize) -> bool {
        self.q.len() + n <= self.q.capacity()
    }
}

/// The loop thread's side.
pub struct LoopEnd {
    pub outgoing: Arc<DropOldest<Outgoing>>,
    pub commands: Arc<DropOldest<Command>>,
    pub requests: Receiver<Request>,
    pub replies: Sender<Reply>,
    /// Woken after each tick's messages are queued.
    pub dds: Option<Arc<mio::Waker>>,
}

/// The DDS thread's side.
pub struct DdsEnd {
    pub outgoing: Arc<DropOldest<Outgoing>>,
    pub commands: Arc<DropOldest<Command>>,
    pub requests: Sender<Request>,
    pub replies: Receiver<Reply>,
}

/// Both ends; `out_capacity` messages may wait for DDS, `cmd_capacity` commands for the loop.
pub fn link(out_capacity: usize, cmd_capacity: usize) -> (LoopEnd, DdsEnd) {
    let outgoing = Arc::new(DropOldest::new(out_capacity));
    let commands = Arc::new(DropOldest::new(cmd_capacity));
    let (req_tx, req_rx) = channel();
    let (rep_tx, rep_rx) = channel();
    (
        LoopEnd {
            outgoing: outgoing.clone(),
            commands: commands.clone(),
            requests: req_rx,
            replies: rep_tx,
            dds: None,
        },
        DdsEnd {
            outgoing,
            commands,
            requests: req_tx,
            replies: rep_rx,
        },
    )
}

impl LoopEnd {
    pub fn wake_dds(&self) {
        if let Some(w) = &self.dds {
            // Fails only if the DDS thread is gone, which the launcher handles.
            let _ = w.wake();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_full_queue_drops_the_oldest_and_counts_it() {
        let q = DropOldest::new(3);
        for i in 0..5 {
            q.push(i);
        }
        assert_eq!(q.dropped(), 2);
        assert_eq!(
            (q.pop(), q.pop(), q.pop(), q.pop()),
            (Some(2), Some(3), Some(4), None)
        );
    }
}
