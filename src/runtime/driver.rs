//! The three clock modes of `quadsim run`, driving a [`Session`] tick by tick:
//! `realtime` (absolute deadlines on a dedicated thread), `lockstep` (ticks on request), `fast`.

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use super::os;
use super::pacing::{Schedule, TickAction};
use super::session::Session;
use crate::config::{ClockMode, RealtimeParams};

/// How the real-time setup went (each privileged step can fail without root).
#[derive(Clone, Debug, Default)]
pub struct RealtimeSetup {
    pub notes: Vec<String>,
    /// Wall time the real-time loop ran [ns] and the ticks due in it: `ticks − due` is the
    /// drift (0 or 1 for an exact loop).
    pub elapsed_ns: u64,
    pub due_ticks: u64,
}

fn setup_realtime(p: &RealtimeParams) -> RealtimeSetup {
    let mut notes = Vec::new();
    match os::set_timer_slack_ns(1) {
        Ok(()) => notes.push("timer slack 1 ns".to_string()),
        Err(e) => notes.push(format!("timer slack unchanged ({e})")),
    }
    if p.priority > 0 {
        match os::set_fifo_priority(p.priority) {
            Ok(()) => notes.push(format!("SCHED_FIFO priority {}", p.priority)),
            Err(e) => notes.push(format!("SCHED_FIFO not permitted ({e}); normal scheduling")),
        }
    }
    if p.lock_memory {
        match os::lock_memory() {
            Ok(()) => notes.push("memory locked (mlockall)".to_string()),
            Err(e) => notes.push(format!("mlockall not permitted ({e})")),
        }
    }
    RealtimeSetup {
        notes,
        ..RealtimeSetup::default()
    }
}

/// Prepares the calling thread for `mode` (real-time scheduling, timer slack, locked memory in
/// `realtime`; nothing otherwise). Call it on the loop thread before the session starts.
pub fn prepare(mode: ClockMode, rt: &RealtimeParams) -> RealtimeSetup {
    match mode {
        ClockMode::Realtime => setup_realtime(rt),
        ClockMode::Lockstep | ClockMode::Fast => RealtimeSetup::default(),
    }
}

/// Runs `session` until `stop` is set or `max_ticks` steps are done. In `realtime` the schedule
/// starts now: tick k is due k periods from this call.
pub fn run(
    mode: ClockMode,
    session: &mut Session,
    stop: &AtomicBool,
    max_ticks: Option<u64>,
    rt: &RealtimeParams,
    mut setup: RealtimeSetup,
) -> RealtimeSetup {
    let done = |s: &Session| {
        stop.load(Ordering::Relaxed)
            || s.halted_at.is_some()
            || max_ticks.is_some_and(|m| s.tick() >= m)
    };
    match mode {
        ClockMode::Realtime => {
            let sched = Schedule {
                start_ns: os::monotonic_ns(),
                period_ns: session.period_ns(),
                max_catch_up: rt.max_catch_up,
            };
            while !done(session) {
                os::sleep_until(sched.deadline(session.tick() + 1));
                session.handle_requests();
                let now = os::monotonic_ns();
                let due = sched.due_tick(now);
                while session.tick() < due && !done(session) {
                    let j = session.tick() + 1;
                    let publish = sched.action(j, now) == TickAction::Publish;
                    session.step(Some(sched.lateness(j, now)), publish);
                }
            }
            let end = os::monotonic_ns();
            setup.elapsed_ns = end - sched.start_ns;
            setup.due_ticks = sched.due_tick(end);
            setup
        }
        ClockMode::Lockstep => {
            while !done(session) {
                for (token, ticks) in session.wait_requests(Duration::from_millis(20)) {
                    for _ in 0..ticks {
                        if done(session) {
                            break;
                        }
                        session.wait_for_dds(stop);
                        session.step(None, true);
                    }
                    session.reply_step(token, session.halted_at.is_none());
                }
            }
            setup
        }
        ClockMode::Fast => {
            while !done(session) {
                session.handle_requests();
                session.wait_for_dds(stop);
                session.step(None, true);
            }
            setup
        }
    }
}
