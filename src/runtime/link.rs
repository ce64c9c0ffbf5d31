//! The handoffs between the loop thread and the DDS thread: bounded lock-free queues that drop
//! their oldest entry when full (the loop never blocks), and a channel for service requests.
//!
//! A tick's state travels in a [`TickState`] box that the DDS thread hands back once it has
//! published it ([`LoopEnd::spare`]): after the first few ticks the loop refills a returned box
//! in place and allocates nothing per tick (a free on another thread's arena, or a malloc that
//! waits for one, is a lock the loop would otherwise share with the DDS thread).

use crossbeam_queue::ArrayQueue;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{channel, Receiver, Sender};
use std::sync::Arc;

use crate::ros::convert::StateMessages;
use crate::ros::msgs::{
    Clock, Command, DiagnosticArray, Header, Imu, Odometry, PoseStamped, TfMessage,
    TransformStamped, TwistStamped,
};

/// A message for the DDS thread to publish.
#[derive(Clone, Debug)]
pub enum Outgoing {
    /// A tick's state (and its /tf, when the tick has one); the box goes back to the loop.
    State(Box<TickState>),
    Clock(Clock),
    Diagnostics(DiagnosticArray),
}

/// One published tick: its state messages, its /tf when `has_tf`, and when the loop queued it
/// (CLOCK_MONOTONIC [ns], for the DDS thread's handoff statistics).
#[derive(Clone, Debug, PartialEq)]
pub struct TickState {
    pub msgs: StateMessages,
    pub tf: TfMessage,
    pub has_tf: bool,
    pub queued_ns: u64,
}

impl TickState {
    pub fn new(msgs: &StateMessages, tf: Option<&TfMessage>, queued_ns: u64) -> Self {
        TickState {
            msgs: msgs.clone(),
            tf: tf.cloned().unwrap_or_default(),
            has_tf: tf.is_some(),
            queued_ns,
        }
    }

    /// Makes `self` equal to `TickState::new(msgs, tf, queued_ns)`, reusing its strings and
    /// vectors (no allocation once they have the capacity, as they do from the second use).
    pub fn refill(&mut self, msgs: &StateMessages, tf: Option<&TfMessage>, queued_ns: u64) {
        copy_state(&mut self.msgs, msgs);
        self.has_tf = tf.is_some();
        if let Some(tf) = tf {
            copy_tf(&mut self.tf, tf);
        }
        self.queued_ns = queued_ns;
    }
}

fn copy_header(dst: &mut Header, src: &Header) {
    let Header { stamp, frame_id } = src;
    dst.stamp = *stamp;
    dst.frame_id.clone_from(frame_id);
}

/// `*dst = src.clone()` without allocating (the derived `clone_from` allocates). Destructures
/// every message, so a new field is a compile error here rather than a field left stale.
fn copy_state(dst: &mut StateMessages, src: &StateMessages) {
    let StateMessages {
        pose,
        twist,
        odom,
        imu,
    } = src;
    let PoseStamped { header, pose } = pose;
    copy_header(&mut dst.pose.header, header);
    dst.pose.pose = *pose;
    let TwistStamped { header, twist } = twist;
    copy_header(&mut dst.twist.header, header);
    dst.twist.twist = *twist;
    let Odometry {
        header,
        child_frame_id,
        pose,
        twist,
    } = odom;
    copy_header(&mut dst.odom.header, header);
    dst.odom.child_frame_id.clone_from(child_frame_id);
    dst.odom.pose.clone_from(pose);
    dst.odom.twist.clone_from(twist);
    let Imu {
        header,
        orientation,
        orientation_covariance,
        angular_velocity,
        angular_velocity_covariance,
        linear_acceleration,
        linear_acceleration_covariance,
    } = imu;
    let d = &mut dst.imu;
    copy_header(&mut d.header, header);
    d.orientation = *orientation;
    d.orientation_covariance = *orientation_covariance;
    d.angular_velocity = *angular_velocity;
    d.angular_velocity_covariance = *angular_velocity_covariance;
    d.linear_acceleration = *linear_acceleration;
    d.linear_acceleration_covariance = *linear_acceleration_covariance;
}

fn copy_tf(dst: &mut TfMessage, src: &TfMessage) {
    let TfMessage { transforms } = src;
    dst.transforms.truncate(transforms.len());
    for (i, s) in transforms.iter().enumerate() {
        let TransformStamped {
            header,
            child_frame_id,
            transform,
        } = s;
        match dst.transforms.get_mut(i) {
            Some(d) => {
                copy_header(&mut d.header, header);
                d.child_frame_id.clone_from(child_frame_id);
                d.transform = *transform;
            }
            None => dst.transforms.push(s.clone()),
        }
    }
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
        drop(self.push_evicting(item));
    }

    /// [`push`](Self::push), handing back the oldest item when it had to be dropped.
    pub fn push_evicting(&self, item: T) -> Option<T> {
        let evicted = self.q.force_push(item);
        if evicted.is_some() {
            self.dropped.fetch_add(1, Ordering::Relaxed);
        }
        evicted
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

/// Published [`TickState`] boxes on their way back to the loop (at most as many as can wait in
/// the outgoing queue, plus one).
pub type Spare = ArrayQueue<Box<TickState>>;

/// The loop thread's side.
pub struct LoopEnd {
    pub outgoing: Arc<DropOldest<Outgoing>>,
    pub spare: Arc<Spare>,
    pub commands: Arc<DropOldest<Command>>,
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
    pub outgoing: Arc<DropOldest<Outgoing>>,
    /// Where each published [`TickState`] box goes back (drop it if this is full).
    pub spare: Arc<Spare>,
    pub commands: Arc<DropOldest<Command>>,
    pub requests: Sender<Request>,
    pub replies: Receiver<Reply>,
    /// Counts the commands that failed to decode, for the loop's [`LoopEnd::undecodable`].
    pub undecodable: Arc<AtomicU64>,
}

/// Both ends; `out_capacity` messages may wait for DDS, `cmd_capacity` commands for the loop.
pub fn link(out_capacity: usize, cmd_capacity: usize) -> (LoopEnd, DdsEnd) {
    let outgoing = Arc::new(DropOldest::new(out_capacity));
    let spare = Arc::new(ArrayQueue::new(out_capacity.max(1) + 1));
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
    /// Queues one tick's state (and /tf) for the DDS thread in a returned box where one is
    /// waiting (no allocation), a new one otherwise; a box the full queue evicts is kept.
    pub fn push_state(&self, msgs: &StateMessages, tf: Option<&TfMessage>, queued_ns: u64) {
        let b = match self.spare.pop() {
            Some(mut b) => {
                b.refill(msgs, tf, queued_ns);
                b
            }
            None => Box::new(TickState::new(msgs, tf, queued_ns)),
        };
        if let Some(Outgoing::State(old)) = self.outgoing.push_evicting(Outgoing::State(b)) {
            let _ = self.spare.push(old);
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
    use crate::ros::msgs::{Time, Transform};

    fn state(stamp: i32, frame: &str) -> (StateMessages, TfMessage) {
        let mut m = StateMessages::new(0.25, 0.5);
        let t = Time {
            sec: stamp,
            nanosec: 7,
        };
        m.pose.header.stamp = t;
        m.pose.pose.position.x = stamp as f64;
        m.twist.twist.angular.z = -1.0;
        m.odom.header.frame_id = frame.into();
        m.odom.pose.covariance.0[35] = 3.0;
        m.imu.header.stamp = t;
        m.imu.linear_acceleration.z = 9.81;
        let tf = TfMessage {
            transforms: vec![TransformStamped {
                header: Header {
                    stamp: t,
                    frame_id: frame.into(),
                },
                child_frame_id: "base_link".into(),
                transform: Transform::default(),
            }],
        };
        (m, tf)
    }

    #[test]
    fn a_refilled_box_equals_a_new_one_and_reuses_its_buffers() {
        let (m1, tf1) = state(1, "world");
        let (m2, tf2) = state(2, "map");
        let mut b = TickState::new(&m1, Some(&tf1), 10);
        let ptrs = |b: &TickState| {
            (
                b.msgs.pose.header.frame_id.as_ptr(),
                b.msgs.odom.child_frame_id.as_ptr(),
                b.msgs.imu.header.frame_id.as_ptr(),
                b.tf.transforms.as_ptr(),
                b.tf.transforms[0].header.frame_id.as_ptr(),
            )
        };
        let before = ptrs(&b);
        b.refill(&m2, Some(&tf2), 20);
        assert_eq!(b, TickState::new(&m2, Some(&tf2), 20));
        assert_eq!(ptrs(&b), before, "refill reallocated");
        b.refill(&m1, None, 30);
        assert_eq!((&b.msgs, b.has_tf, b.queued_ns), (&m1, false, 30));
    }

    #[test]
    fn state_boxes_go_round_without_new_allocations() {
        let (loop_end, dds_end) = link(4, 1);
        let (m, tf) = state(1, "world");
        let mut seen = std::collections::HashSet::new();
        for tick in 0..100u64 {
            loop_end.push_state(&m, (tick % 10 == 0).then_some(&tf), tick);
            let Some(Outgoing::State(b)) = dds_end.outgoing.pop() else {
                panic!("no state queued");
            };
            assert_eq!((b.queued_ns, b.has_tf), (tick, tick % 10 == 0));
            seen.insert(&*b as *const TickState as usize);
            dds_end.spare.push(b).unwrap();
        }
        // One box, allocated at the first tick, refilled ever since.
        assert_eq!(seen.len(), 1);
    }

    #[test]
    fn a_box_evicted_from_the_full_queue_is_kept_for_reuse() {
        let (loop_end, dds_end) = link(2, 1);
        let (m, _) = state(1, "world");
        for tick in 0..3 {
            loop_end.push_state(&m, None, tick);
        }
        assert_eq!(loop_end.outgoing.dropped(), 1);
        assert_eq!(loop_end.spare.len(), 1);
        loop_end.push_state(&m, None, 3);
        assert_eq!((loop_end.spare.len(), loop_end.outgoing.dropped()), (1, 2));
        let queued: Vec<u64> = std::iter::from_fn(|| dds_end.outgoing.pop())
            .map(|o| match o {
                Outgoing::State(b) => b.queued_ns,
                _ => unreachable!(),
            })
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
