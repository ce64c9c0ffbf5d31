//! The recorder's producer side allocates nothing in steady state: after a warm-up, pushing
//! pre-encoded CDR bytes (and typed messages) into a `SessionLog` and handing the batches over
//! allocates 0 times on the producer's thread, the emptied batches coming back from the writer,
//! and waiting for a writer that fell behind allocates nothing either (std's channel allocated
//! its waiter the first time a thread waited in it: 2 allocations in a tick, seen in CI).
//! Counted by a global allocator that counts, per thread, while a thread-local flag is set.

#![allow(clippy::unwrap_used)]
// a test (or bench) helper may unwrap

use std::collections::BTreeMap;
use std::io::{Cursor, Seek, SeekFrom, Write};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::time::Duration;

use quadsim::config::QosParams;
use quadsim::record::{Extras, RecordOptions, SessionLog};
use quadsim::ros::convert::StateMessages;
use quadsim::ros::msgs::{to_cdr, Command};
use quadsim::ros::topics::{Topic, Topics};
use quadsim::time::Stamp;

#[path = "common/counting_alloc.rs"]
mod counting_alloc;
use counting_alloc::allocations;

const EXTRAS: Extras = Extras {
    tf: false,
    clock: true,
    diagnostics: false,
    parameter_events: false,
    markers: false,
    robot_description: false,
    input_events: false,
};

fn session() -> SessionLog<Cursor<Vec<u8>>> {
    SessionLog::start(
        Cursor::new(Vec::new()),
        std::slice::from_ref(&Topics::default()),
        &QosParams::default(),
        EXTRAS,
        BTreeMap::new(),
        "a: 1\n",
    )
    .unwrap()
}

/// Four state messages, encoded once, as the loop thread will hold them.
fn encoded() -> Vec<(Topic, Vec<u8>)> {
    let m = StateMessages::new(1e-6, 1e-4);
    let mut out = Vec::new();
    let mut buf = Vec::new();
    to_cdr(&m.pose, &mut buf);
    out.push((Topic::Pose, buf.clone()));
    to_cdr(&m.twist, &mut buf);
    out.push((Topic::Twist, buf.clone()));
    to_cdr(&m.odom, &mut buf);
    out.push((Topic::Odom, buf.clone()));
    to_cdr(&m.imu, &mut buf);
    out.push((Topic::Imu, buf.clone()));
    out
}

const TICKS_PER_BATCH: u64 = 100;

/// `batches` batches of 100 ticks: four state messages (and a clock, and now and then a command)
/// per tick, handed over waiting (`hand_over`) or not (`hand_over_now`, as the node does).
fn run<W: Write + Seek + Send>(
    log: &mut SessionLog<W>,
    msgs: &[(Topic, Vec<u8>)],
    first_tick: u64,
    batches: u64,
    now: bool,
) {
    let cmd = Command::default();
    for b in 0..batches {
        for i in 0..TICKS_PER_BATCH {
            let k = first_tick + b * TICKS_PER_BATCH + i;
            let t = Stamp::from_nanos(k * 1_000_000);
            for (topic, bytes) in msgs {
                log.push_cdr(*topic, 0, t, bytes);
            }
            log.push_cdr(Topic::Clock, 0, t, &msgs[0].1[..12]);
            log.push_cdr(Topic::Diagnostics, 0, t, &msgs[0].1); // not recorded: ignored
            if k.is_multiple_of(10) {
                log.command(0, t, &cmd); // the typed path serializes into a kept scratch buffer
            }
        }
        if now {
            log.hand_over_now().unwrap();
        } else {
            log.hand_over().unwrap();
        }
    }
}

#[test]
fn pushing_and_handing_over_allocates_nothing_in_steady_state() {
    let msgs = encoded();
    for now in [false, true] {
        let mut log = session();
        // Warm-up: every batch of the pool (taken in turn by `hand_over`) grows to its size.
        run(&mut log, &msgs, 0, 50, false);
        let n = allocations(|| run(&mut log, &msgs, 5000, 200, now));
        assert_eq!(
            n, 0,
            "allocations on the producer thread (hand_over_now: {now})"
        );
        let handed = log.handed();
        let dropped = log.dropped().messages;
        let (w, stats) = log.finish(BTreeMap::new()).unwrap();
        // Every message handed over was written; the file reads back.
        assert_eq!(stats.messages, handed);
        assert_eq!(handed + dropped, 250 * TICKS_PER_BATCH * 5 + 2500);
        let bytes = w.into_inner();
        let count = mcap::MessageStream::new(&bytes).unwrap().count() as u64;
        assert_eq!(count, handed);
    }
}

/// A file whose writes wait while its gate is closed (counting the writes that waited).
struct Gated {
    inner: Cursor<Vec<u8>>,
    closed: Arc<AtomicBool>,
    held: Arc<AtomicU64>,
}

impl Write for Gated {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        if self.closed.load(Ordering::Acquire) {
            self.held.fetch_add(1, Ordering::Relaxed);
            while self.closed.load(Ordering::Acquire) {
                std::thread::sleep(Duration::from_millis(1));
            }
        }
        self.inner.write(buf)
    }
    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

impl Seek for Gated {
    fn seek(&mut self, pos: SeekFrom) -> std::io::Result<u64> {
        self.inner.seek(pos)
    }
}

#[test]
fn waiting_for_a_writer_that_fell_behind_allocates_nothing() {
    let msgs = encoded();
    let (closed, held) = (
        Arc::new(AtomicBool::new(false)),
        Arc::new(AtomicU64::new(0)),
    );
    let w = Gated {
        inner: Cursor::new(Vec::new()),
        closed: closed.clone(),
        held: held.clone(),
    };
    // Small uncompressed chunks, written on the writer's thread: every batch writes.
    let options = RecordOptions {
        chunk_size: 4096,
        level: None,
        compress_aside: false,
    };
    let mut log = SessionLog::start_with_options(
        w,
        options,
        std::slice::from_ref(&Topics::default()),
        &QosParams::default(),
        EXTRAS,
        BTreeMap::new(),
        "a: 1\n",
    )
    .unwrap();
    // Warm-up: every batch of the pool grows, and the writer keeps up (the producer pauses
    // after each batch), so that the first wait is most likely one counted below.
    for b in 0..50 {
        run(&mut log, &msgs, b * TICKS_PER_BATCH, 1, false);
        std::thread::sleep(Duration::from_millis(2));
    }
    // The writer stops at its next write; 30 batches cannot all fit in its queue of 8, so
    // `hand_over` waits until the gate opens, 300 ms on.
    closed.store(true, Ordering::Release);
    let opener = std::thread::spawn(move || {
        std::thread::sleep(Duration::from_millis(300));
        closed.store(false, Ordering::Release);
    });
    let n = allocations(|| run(&mut log, &msgs, 5000, 30, false));
    opener.join().unwrap();
    assert!(
        held.load(Ordering::Relaxed) > 0,
        "the writer was never held"
    );
    assert_eq!(n, 0, "allocations on the producer thread while it waited");
    // Waiting loses nothing.
    let handed = log.handed();
    assert_eq!(handed, 80 * (TICKS_PER_BATCH * 5 + TICKS_PER_BATCH / 10));
    let (_, stats) = log.finish(BTreeMap::new()).unwrap();
    assert_eq!(stats.messages, handed);
}

#[test]
fn the_counter_counts() {
    let n = allocations(|| {
        std::hint::black_box(Vec::<u8>::with_capacity(10));
    });
    assert_eq!(n, 1);
}
