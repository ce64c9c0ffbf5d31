//! The node's loop thread allocates nothing per tick in steady state: a counting global
//! allocator counts the allocations made on this thread while a [`Session`] runs thousands of
//! ticks, commands arriving, /tf, /diagnostics and the DDS handoff included (the test plays the
//! DDS thread: it takes each tick's frame and hands the box back, as `dds::node` does), with and
//! without the recorder (whose batches come back from its writer thread for reuse). Recording is
//! shown in lockstep, where the loop waits for the writer: these ticks run far faster than real
//! time, which a real-time loop's writer is not asked to keep up with (`recorder_allocs.rs` shows
//! the real-time hand-over, `hand_over_now`, recycling its batches in steady state).

#![allow(clippy::unwrap_used)] // a test (or bench) helper may unwrap

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::sync::atomic::Ordering;

use quadsim::config::{ClockMode, Config};
use quadsim::dds::link::link;
use quadsim::engine::VehicleCommand;
use quadsim::record::{Extras, SessionLog};
use quadsim::ros::msgs::Command;
use quadsim::ros::topics::Topics;
use quadsim::runtime::session::Session;

#[path = "common/counting_alloc.rs"]
mod counting_alloc;
use counting_alloc::allocations;

fn command(k: u64) -> Command {
    Command {
        mode: Command::MODE_RATES,
        u: [9.81 + 0.01 * (k % 7) as f64, 0.1, -0.1, 0.2],
        ..Command::default()
    }
}

fn steady_state(clock: ClockMode, record: bool) {
    let mut config = Config {
        clock,
        ..Config::default()
    };
    config.initial_state.position = [0.0, 0.0, 2.0];
    // /diagnostics in every recorder batch, so that each of the recorder's recycled batches
    // has grown to its steady size within the warm-up (a batch is handed over every 100 ticks).
    config.publish.diagnostics_rate_hz = 50.0;
    let (loop_end, dds_end) = link(64, 64);
    let path = std::env::temp_dir().join(format!(
        "quadsim-loop-allocations-{}-{clock:?}.mcap",
        std::process::id()
    ));
    let log = record.then(|| {
        let extras = Extras {
            tf: true,
            clock: clock != ClockMode::Realtime,
            diagnostics: true,
            parameter_events: true,
            markers: true,
            robot_description: true,
            input_events: true,
        };
        let w = BufWriter::new(File::create(&path).unwrap());
        let meta = BTreeMap::from([("mode".to_string(), "run".to_string())]);
        SessionLog::start(
            w,
            std::slice::from_ref(&Topics::default()),
            &config.qos,
            extras,
            meta,
            "",
        )
        .unwrap()
    });
    let naming = quadsim::ros::topics::Naming::plain("/");
    let mut s = Session::new(&config, loop_end, log, 0, "/quadsim".into(), naming);
    // One tick as the node runs it: a command (made by "the DDS thread"), a bad one now and
    // then, the step, and the frame published and handed back.
    let run = |s: &mut Session, k: u64, count: bool| {
        let (c, bad) = (
            command(k),
            k.is_multiple_of(97).then(|| Command {
                mode: 9,
                ..command(k)
            }),
        );
        let go = |s: &mut Session| {
            s.handle_requests();
            s.step(Some(1000), true);
        };
        dds_end.commands.push(VehicleCommand { vehicle: 0, msg: c });
        if let Some(b) = bad {
            dds_end.commands.push(VehicleCommand { vehicle: 0, msg: b });
        }
        if count {
            assert_eq!(allocations(|| go(s)), 0, "tick {k} allocated");
        } else {
            go(s);
        }
        while let Some(f) = dds_end.outgoing.pop() {
            dds_end.spare.push(f);
        }
    };
    // Warm-up: the diagnostics' strings and every recycled buffer reach their size.
    for k in 0..4000 {
        run(&mut s, k, false);
    }
    for k in 4000..8000 {
        run(&mut s, k, true);
    }
    let c = s.counters();
    assert!(c.accepted >= 7900 && c.rejected >= 80, "{c:?}");
    assert_eq!(dds_end.undecodable.load(Ordering::Relaxed), 0);
    let (c, rec) = s.finish();
    if record {
        // Lockstep waits for the writer: everything is recorded.
        let stats = rec.unwrap().unwrap();
        assert!(stats.messages > 4 * 8000, "{stats:?}");
        assert_eq!(c.recorder_dropped, 0);
        std::fs::remove_file(&path).unwrap();
    }
}

#[test]
fn a_realtime_session_allocates_nothing_per_tick() {
    steady_state(ClockMode::Realtime, false);
}

#[test]
fn a_lockstep_session_allocates_nothing_per_tick() {
    steady_state(ClockMode::Lockstep, false);
}

#[test]
fn a_recording_lockstep_session_allocates_nothing_per_tick() {
    steady_state(ClockMode::Lockstep, true);
}

#[test]
fn the_counter_sees_an_allocation() {
    assert_eq!(allocations(|| drop(std::hint::black_box(vec![1u8; 10]))), 1);
}
