//! The node's loop thread allocates nothing per tick in steady state: a counting global
//! allocator counts the allocations made on this thread while a [`Session`] runs thousands of
//! ticks, commands arriving, /tf, /diagnostics and the DDS handoff included (the test plays the
//! DDS thread: it takes each tick's frame and hands the box back, as `dds::node` does).

#![allow(clippy::unwrap_used)] // a test (or bench) helper may unwrap
#![allow(unsafe_code)] // a global allocator is an unsafe trait: the one here only counts

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::Ordering;

use quadsim::config::{ClockMode, Config};
use quadsim::dds::link::link;
use quadsim::ros::msgs::Command;
use quadsim::runtime::session::Session;

struct Counting;

thread_local! {
    static COUNTING: Cell<bool> = const { Cell::new(false) };
    static COUNT: Cell<u64> = const { Cell::new(0) };
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        if COUNTING.with(Cell::get) {
            COUNT.with(|c| c.set(c.get() + 1));
        }
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, n: usize) -> *mut u8 {
        if COUNTING.with(Cell::get) {
            COUNT.with(|c| c.set(c.get() + 1));
        }
        unsafe { System.realloc(p, l, n) }
    }
}

#[global_allocator]
static A: Counting = Counting;

/// Allocations on this thread while `f` runs.
fn allocations(f: impl FnOnce()) -> u64 {
    COUNT.with(|c| c.set(0));
    COUNTING.with(|c| c.set(true));
    f();
    COUNTING.with(|c| c.set(false));
    COUNT.with(Cell::get)
}

fn command(k: u64) -> Command {
    Command {
        mode: Command::MODE_RATES,
        u: [9.81 + 0.01 * (k % 7) as f64, 0.1, -0.1, 0.2],
        ..Command::default()
    }
}

fn steady_state(clock: ClockMode) {
    let mut config = Config {
        clock,
        ..Config::default()
    };
    config.initial_state.position = [0.0, 0.0, 2.0];
    let (loop_end, dds_end) = link(64, 64);
    let mut s = Session::new(&config, loop_end, None, 0, "/quadsim".into());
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
        dds_end.commands.push(c);
        if let Some(b) = bad {
            dds_end.commands.push(b);
        }
        if count {
            assert_eq!(allocations(|| go(s)), 0, "tick {k} allocated");
        } else {
            go(s);
        }
        while let Some(f) = dds_end.outgoing.pop() {
            dds_end.spare.push(f).unwrap();
        }
    };
    // Warm-up: two diagnostics periods (their strings reach their size).
    for k in 0..2500 {
        run(&mut s, k, false);
    }
    for k in 2500..6000 {
        run(&mut s, k, true);
    }
    let c = s.counters();
    assert!(c.accepted >= 5900 && c.rejected >= 60, "{c:?}");
    assert_eq!(dds_end.undecodable.load(Ordering::Relaxed), 0);
}

#[test]
fn a_realtime_session_allocates_nothing_per_tick() {
    steady_state(ClockMode::Realtime);
}

#[test]
fn a_lockstep_session_allocates_nothing_per_tick() {
    steady_state(ClockMode::Lockstep);
}

#[test]
fn the_counter_sees_an_allocation() {
    assert_eq!(allocations(|| drop(std::hint::black_box(vec![1u8; 10]))), 1);
}
