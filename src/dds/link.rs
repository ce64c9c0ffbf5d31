//! The handoffs between the loop thread and the DDS thread: bounded queues that drop their
//! oldest entry when full (the loop never waits for room; a lock held for a few instructions at
//! most), and a channel for service requests.
//!
//! A tick's messages travel as CDR in a [`TickFrame`] box that the DDS thread hands back once it
//! has published it ([`LoopEnd::spare`]): after the first few ticks the loop refills a returned
//! box in place and allocates nothing per tick (a free on another thread's arena, or a malloc
//! that waits for one, is a lock the loop would otherwise share with the DDS thread).

use std::collections::VecDeque;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{channel, Receiver, Sender};
use std::sync::{Arc, Mutex, PoisonError};

use crate::config::ParamValue;
use crate::engine::VehicleCommand;
use crate::ros::encoded::Encoded;
use crate::ros::sim_interfaces::{SimRequest, SimResponse};
use crate::ros::topics::Topics;

/// One tick's messages for the DDS thread, encoded once on the loop thread (the recorder wrote
/// the same bytes); the box goes back to the loop once published.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TickFrame {
    pub cdr: Encoded,
    /// Whether to publish the state and /tf (false on ticks skipped to catch up, which still
    /// carry their /clock and /diagnostics).
    pub state: bool,
    /// The state's header stamp [ns] and when the loop queued the frame (CLOCK_MONOTONIC [ns]),
    /// for the DDS thread's handoff statistics.
    pub stamp_ns: u64,
    pub queued_ns: u64,
}

/// A request from a service client, answered through [`Reply`] with the same `token`.
#[derive(Clone, Debug, PartialEq)]
pub enum Request {
    /// `~/reset` (`vehicle` None: every vehicle) or a fleet vehicle's `/<name>/reset`: back to
    /// the initial state.
    Reset { token: u64, vehicle: Option<usize> },
    /// `~/step` (when paused, as lockstep starts): advance `ticks` ticks.
    Step { token: u64, ticks: u32 },
    /// Parameter changes already accepted (and answered) by the parameter services: applied
    /// at the next tick.
    Parameters(Vec<(String, ParamValue)>),
    /// A Simulation Interfaces request, answered with [`Reply::Sim`] (`GetSimulatorFeatures`
    /// never comes here: the DDS thread answers it).
    Sim { token: u64, req: SimRequest },
}

#[derive(Clone, Debug, PartialEq)]
pub enum Reply {
    Reset {
        token: u64,
    },
    /// `tick`: the tick reached; `success` false when the simulation was not paused.
    Step {
        token: u64,
        success: bool,
        tick: u64,
    },
    Sim {
        token: u64,
        resp: Box<SimResponse>,
        /// A vehicle spawned or deleted with this reply: the DDS thread makes (or drops) its
        /// endpoints before it publishes anything more.
        change: Option<VehicleEndpoints>,
    },
}

/// A change to the node's per-vehicle endpoints.
#[derive(Clone, Debug, PartialEq)]
pub enum VehicleEndpoints {
    /// Vehicle `vehicle` (the next slot) is new, its topics these (and its `/<name>/reset`).
    Spawned {
        vehicle: usize,
        topics: Box<Topics>,
    },
    Deleted {
        vehicle: usize,
    },
}

impl Reply {
    pub fn token(&self) -> u64 {
        match self {
            Reply::Reset { token } | Reply::Step { token, .. } | Reply::Sim { token, .. } => *token,
        }
    }
}

/// A queue that keeps the newest `capacity` items, counting what it had to drop.
///
/// A mutex around a preallocated ring, not a lock-free queue: under SCHED_FIFO the loop and the
/// DDS thread share one CPU, the loop above, and a lock-free queue's consumer spins while a
/// producer it preempted mid-push finishes, which that producer then never can (crossbeam's
/// `ArrayQueue::pop` spinning in the loop thread was a node that never stopped after a network
/// cut). A contended lock sleeps instead, the holder runs its few instructions and wakes it.
#[derive(Debug)]
pub struct DropOldest<T> {
    q: Mutex<VecDeque<T>>,
    capacity: usize,
    dropped: AtomicU64,
}

impl<T> DropOldest<T> {
    pub fn new(capacity: usize) -> Self {
        let capacity = capacity.max(1);
        DropOldest {
            q: Mutex::new(VecDeque::with_capacity(capacity)),
            capacity,
            dropped: AtomicU64::new(0),
        }
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, VecDeque<T>> {
        // A panic while holding it cannot leave the ring inconsistent: take it as it is.
        self.q.lock().unwrap_or_else(PoisonError::into_inner)
    }

    pub fn push(&self, item: T) {
        drop(self.push_evicting(item));
    }

    /// [`push`](Self::push), handing back the oldest item when it had to be dropped.
    pub fn push_evicting(&self, item: T) -> Option<T> {
        let evicted = {
            let mut q = self.lock();
            let evicted = if q.len() >= self.capacity {
                q.pop_front()
            } else {
                None
            };
            q.push_back(item);
            evicted
        };
        if evicted.is_some() {
            self.dropped.fetch_add(1, Ordering::Relaxed);
        }
        evicted
    }

    pub fn pop(&self) -> Option<T> {
        self.lock().pop_front()
    }

    pub fn dropped(&self) -> u64 {
        self.dropped.load(Ordering::Relaxed)
    }

    /// How many items wait.
    pub fn len(&self) -> usize {
        self.lock().len()
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Room for at least `n` more items.
    pub fn has_room(&self, n: usize) -> bool {
        self.lock().len() + n <= self.capacity
    }
}

/// Published [`TickFrame`] boxes on their way back to the loop (at most as many as can wait in
/// the outgoing queue, plus one; a box beyond that is freed).
pub type Spare = DropOldest<Box<TickFrame>>;

/// The loop thread's side.
pub struct LoopEnd {
    pub outgoing: Arc<DropOldest<Box<TickFrame>>>,
    pub spare: Arc<Spare>,
    pub commands: Arc<DropOldest<VehicleCommand>>,
    pub requests: Receiver<Request>,
    pub replies: Sender<Reply>,
    /// Woken after each tick's messages are queued.
    pub dds: Option<Arc<mio::Waker>>,
    /// Commands the DDS thread received but could not decode, so far: the session counts
    /// them as rejected.
    pub undecodable: Arc<AtomicU64>,
}

/// The DDS thread's side.
pub struct DdsEnd {
    pub outgoing: Arc<DropOldest<Box<TickFrame>>>,
    /// Where each published [`TickFrame`] box goes back (drop it if this is full).
    pub spare: Arc<Spare>,
    pub commands: Arc<DropOldest<VehicleCommand>>,
    pub requests: Sender<Request>,
    pub replies: Receiver<Reply>,
    /// Counts the commands that failed to decode, for the loop's [`LoopEnd::undecodable`].
    pub undecodable: Arc<AtomicU64>,
}

/// Both ends; `out_capacity` messages may wait for DDS, `cmd_capacity` commands for the loop.
pub fn link(out_capacity: usize, cmd_capacity: usize) -> (LoopEnd, DdsEnd) {
    let outgoing = Arc::new(DropOldest::new(out_capacity));
    let spare = Arc::new(DropOldest::new(out_capacity.max(1) + 1));
    let commands = Arc::new(DropOldest::new(cmd_capacity));
    let (req_tx, req_rx) = channel();
    let (rep_tx, rep_rx) = channel();
    let undecodable = Arc::new(AtomicU64::new(0));
    (
        LoopEnd {
            outgoing: outgoing.clone(),
            spare: spare.clone(),
            commands: commands.clone(),
            requests: req_rx,
            replies: rep_tx,
            dds: None,
            undecodable: undecodable.clone(),
        },
        DdsEnd {
            outgoing,
            spare,
            commands,
            requests: req_tx,
            replies: rep_rx,
            undecodable,
        },
    )
}

impl LoopEnd {
    /// Queues one tick's encoded messages for the DDS thread in a returned box where one is
    /// waiting (no allocation), a new one otherwise; a box the full queue evicts is kept.
    pub fn push_frame(&self, cdr: &Encoded, state: bool, stamp_ns: u64, queued_ns: u64) {
        let mut b = self.spare.pop().unwrap_or_default();
        b.cdr.copy_from(cdr);
        b.state = state;
        b.stamp_ns = stamp_ns;
        b.queued_ns = queued_ns;
        if let Some(old) = self.outgoing.push_evicting(b) {
            self.spare.push(old);
        }
    }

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
    use crate::ros::encoded::StateCdr;
    use crate::ros::topics::Topic;

    fn encoded(tick: u8, tf: bool) -> Encoded {
        Encoded {
            states: vec![StateCdr {
                pose: vec![tick; 60],
                twist: vec![tick; 70],
                odom: vec![tick; 700],
                imu: vec![tick; 300],
            }],
            node: std::array::from_fn(|t| (tf && t == Topic::Tf as usize).then(|| vec![tick; 90])),
            ..Encoded::default()
        }
    }

    #[test]
    fn a_refilled_frame_equals_its_source_and_reuses_its_buffers() {
        let (loop_end, dds_end) = link(4, 1);
        loop_end.push_frame(&encoded(1, true), true, 1, 10);
        let b = dds_end.outgoing.pop().unwrap();
        let ptr = b.cdr.states[0].odom.as_ptr();
        dds_end.spare.push(b);
        loop_end.push_frame(&encoded(2, false), false, 2, 20);
        let b = dds_end.outgoing.pop().unwrap();
        assert_eq!(b.cdr, encoded(2, false));
        assert_eq!((b.state, b.stamp_ns, b.queued_ns), (false, 2, 20));
        assert_eq!(b.cdr.states[0].odom.as_ptr(), ptr, "refill reallocated");
    }

    #[test]
    fn frames_go_round_without_new_allocations() {
        let (loop_end, dds_end) = link(4, 1);
        let mut seen = std::collections::HashSet::new();
        for tick in 0..100u64 {
            loop_end.push_frame(&encoded(tick as u8, tick % 10 == 0), true, tick, tick);
            let b = dds_end.outgoing.pop().expect("a frame queued");
            assert_eq!(
                (b.queued_ns, b.cdr.node(Topic::Tf).is_some()),
                (tick, tick % 10 == 0)
            );
            seen.insert(&*b as *const TickFrame as usize);
            dds_end.spare.push(b);
        }
        // One box, allocated at the first tick, refilled ever since.
        assert_eq!(seen.len(), 1);
    }

    #[test]
    fn a_frame_evicted_from_the_full_queue_is_kept_for_reuse() {
        let (loop_end, dds_end) = link(2, 1);
        let e = encoded(1, false);
        for tick in 0..3 {
            loop_end.push_frame(&e, true, tick, tick);
        }
        assert_eq!(loop_end.outgoing.dropped(), 1);
        assert_eq!(loop_end.spare.len(), 1);
        loop_end.push_frame(&e, true, 3, 3);
        assert_eq!((loop_end.spare.len(), loop_end.outgoing.dropped()), (1, 2));
        let queued: Vec<u64> = std::iter::from_fn(|| dds_end.outgoing.pop())
            .map(|b| b.queued_ns)
            .collect();
        assert_eq!(queued, [2, 3]);
    }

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
