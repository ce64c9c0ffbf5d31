//! The recorder's producer side allocates nothing in steady state: after a warm-up, pushing
//! pre-encoded CDR bytes (and typed messages) into a `SessionLog` and handing the batches over
//! allocates 0 times on the producer's thread, the emptied batches coming back from the writer.
//! Counted by a global allocator that counts, per thread, while a thread-local flag is set.

#![allow(clippy::unwrap_used)]
// a test (or bench) helper may unwrap

use std::collections::BTreeMap;
use std::io::Cursor;

use quadsim::config::QosParams;
use quadsim::record::{Extras, SessionLog};
use quadsim::ros::convert::StateMessages;
use quadsim::ros::msgs::{to_cdr, Command};
use quadsim::ros::topics::{Topic, Topics};
use quadsim::time::Stamp;

#[path = "common/counting_alloc.rs"]
mod counting_alloc;
use counting_alloc::allocations;

fn session() -> SessionLog<Cursor<Vec<u8>>> {
    let extras = Extras {
        tf: false,
        clock: true,
        diagnostics: false,
    };
    SessionLog::start(
        Cursor::new(Vec::new()),
        &Topics::default(),
        &QosParams::default(),
        extras,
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
fn run(
    log: &mut SessionLog<Cursor<Vec<u8>>>,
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
                log.push_cdr(*topic, t, bytes);
            }
            log.push_cdr(Topic::Clock, t, &msgs[0].1[..12]);
            log.push_cdr(Topic::Diagnostics, t, &msgs[0].1); // not recorded: ignored
            if k.is_multiple_of(10) {
                log.command(t, &cmd); // the typed path serializes into a kept scratch buffer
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

#[test]
fn the_counter_counts() {
    let n = allocations(|| {
        std::hint::black_box(Vec::<u8>::with_capacity(10));
    });
    assert_eq!(n, 1);
}
