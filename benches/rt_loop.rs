//! The limit for `quadsim run`'s timing: a bare absolute-deadline loop at 1 kHz with the node's
//! real-time setup (timer slack 1 ns, SCHED_FIFO 80 where permitted, mlockall), doing no work.
//!
//! `cargo bench --bench rt_loop -- [seconds]` prints one line of lateness figures; the node's
//! bench (`benches/node_vs_bare.py`) runs it side by side with the node.

use quadsim::config::RealtimeParams;
use quadsim::os;
use quadsim::stats::Histogram;

fn main() {
    let secs: u64 = std::env::args()
        .skip(1)
        .find_map(|a| a.parse().ok())
        .unwrap_or(20);
    let period = 1_000_000u64;
    let rt = RealtimeParams::default();
    let mut notes = Vec::new();
    if os::set_timer_slack_ns(1).is_ok() {
        notes.push("timer slack 1 ns".to_string());
    }
    match os::set_fifo_priority(rt.priority) {
        Ok(()) => notes.push(format!("SCHED_FIFO {}", rt.priority)),
        Err(e) => notes.push(format!("no SCHED_FIFO ({e})")),
    }
    if os::lock_memory().is_ok() {
        notes.push("mlockall".to_string());
    }
    let mut h = Histogram::default();
    let mut late = 0u64;
    let start = os::monotonic_ns();
    let n = secs * 1_000_000_000 / period;
    for k in 1..=n {
        let deadline = start + k * period;
        os::sleep_until(deadline);
        let l = os::monotonic_ns().saturating_sub(deadline);
        h.record(l);
        late += (l > period) as u64;
    }
    let p = h.percentiles();
    let us = |ns: u64| ns as f64 / 1000.0;
    println!(
        "bare loop: {} ticks; lateness p50 {:.1} us, p99 {:.1} us, p99.9 {:.1} us, max {:.1} us; {} ticks late by more than one period; {}",
        p.count,
        us(p.p50_ns),
        us(p.p99_ns),
        us(p.p999_ns),
        us(p.max_ns),
        late,
        notes.join(", ")
    );
}
