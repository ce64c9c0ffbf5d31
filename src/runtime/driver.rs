//! The three clock modes of `quadsim run`, driving a [`Session`] tick by tick:
//! `realtime` (absolute deadlines on a dedicated thread), `lockstep` (ticks on request), `fast`.

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use super::pacing::{Schedule, TickAction};
use super::session::Session;
use super::sim_service::{Control, RunState};
use crate::config::{ClockMode, RealtimeParams};
use crate::os;
use crate::ros::sim_interfaces::{result, SimResponse, SimResult};

/// How the real-time setup went (each privileged step can fail without root).
#[derive(Clone, Debug, Default)]
pub struct RealtimeSetup {
    pub notes: Vec<String>,
    /// Wall time the real-time loop ran [ns] and the ticks due in it: `ticks − due` is the
    /// drift (0 or 1 for an exact loop).
    pub elapsed_ns: u64,
    pub due_ticks: u64,
    /// When tick 0 is due (CLOCK_MONOTONIC [ns]); `None`: when [`run`] starts.
    pub start_ns: Option<u64>,
}

/// Where the node's threads run in `realtime` when the loop asks for SCHED_FIFO `p`: the loop
/// at `p` and the DDS thread at `p − 1`, both on `cpu`, so that the DDS thread, woken by the
/// loop after a tick, runs as soon as the loop sleeps instead of waiting for an idle CPU to wake
/// up (measured here: queued → DDS thread 7 µs p50 / 26 µs p99 on one CPU, 27 / 60–120 µs
/// across two); RustDDS's event loop (which sends what the DDS thread publishes) at `p − 2` on
/// the same CPU, so that it sends a tick's samples in one wake-up once the DDS thread has
/// published them all (node CPU 19.2 → 13.9 %, `benches/node_vs_bare.py`, medians of 3
/// interleaved); the recorder at `p − 3`, on any CPU. Nothing on that CPU may spin waiting for
/// a thread below it, which would never run: the queues between them take a lock that sleeps
/// (`dds::link`). Below the loop, never beside it: a thread at the
/// loop's priority is not preempted by it (the recorder used to inherit the loop's 80, and its
/// chunk compression held back the DDS thread). Priorities that would reach 0 are left out
/// (normal scheduling).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ThreadPlan {
    pub loop_priority: u32,
    pub dds_priority: Option<u32>,
    pub event_loop_priority: Option<u32>,
    pub recorder_priority: Option<u32>,
    /// The loop's CPU: the highest this process may run on; `None` if that cannot be read.
    pub cpu: Option<usize>,
    /// Where the DDS thread and RustDDS's event loop run: the other CPUs this process may use
    /// (`dds::node::realtime`); empty (any) when there is no other.
    pub other_cpus: Vec<usize>,
}

/// The plan in `realtime` with `rt.priority` > 0; `None` otherwise (nothing is changed).
pub fn thread_plan(mode: ClockMode, rt: &RealtimeParams) -> Option<ThreadPlan> {
    (mode == ClockMode::Realtime && rt.priority > 0).then(|| {
        let below = |n: u32| rt.priority.checked_sub(n).filter(|p| *p > 0);
        let allowed = os::allowed_cpus();
        ThreadPlan {
            loop_priority: rt.priority,
            dds_priority: below(1),
            event_loop_priority: below(2),
            recorder_priority: below(3),
            cpu: allowed.last().copied(),
            other_cpus: allowed[..allowed.len().saturating_sub(1)].to_vec(),
        }
    })
}

/// Gives the calling thread the recorder's priority, so that the recorder thread it starts next
/// inherits it; call it on the loop thread before starting the recording (and [`prepare`] after).
pub fn prepare_recorder(plan: Option<&ThreadPlan>) -> Option<String> {
    let p = plan?.recorder_priority?;

    Some(match os::set_fifo_priority(p) {
        Ok(()) => format!("recorder SCHED_FIFO priority {p}"),
        Err(e) => format!("recorder SCHED_FIFO not permitted ({e})"),
    })
}

fn setup_realtime(p: &RealtimeParams, plan: Option<&ThreadPlan>) -> RealtimeSetup {
    let mut notes = Vec::new();
    match os::set_timer_slack_ns(1) {
        Ok(()) => notes.push("timer slack 1 ns".to_string()),
        Err(e) => notes.push(format!("timer slack unchanged ({e})")),
    }
    if p.priority > 0 {
        match os::set_fifo_priority(p.priority) {
            Ok(()) => {
                notes.push(format!("SCHED_FIFO priority {}", p.priority));
                // Only under SCHED_FIFO: two normal threads on one CPU would take turns.
                if let Some(cpu) = plan.and_then(|t| t.cpu) {
                    match os::pin_to_cpu(cpu) {
                        Ok(()) => notes.push(format!("on CPU {cpu}")),
                        Err(e) => notes.push(format!("not pinned to CPU {cpu} ({e})")),
                    }
                }
            }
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

/// Prepares the calling thread for `mode` (real-time scheduling on the plan's CPU, timer slack,
/// locked memory in `realtime`; nothing otherwise). Call it on the loop thread before the
/// session starts.
pub fn prepare(mode: ClockMode, rt: &RealtimeParams, plan: Option<&ThreadPlan>) -> RealtimeSetup {
    match mode {
        ClockMode::Realtime => setup_realtime(rt, plan),
        ClockMode::Lockstep | ClockMode::Fast => RealtimeSetup::default(),
    }
}

/// Runs `session` until `stop` is set or `max_ticks` steps are done. Time runs (playing) from
/// the start in `realtime` (tick k due k periods after `setup.start_ns`, or after this call when
/// that is `None`) and `fast`; `lockstep` starts paused. Paused, ticks run only on step
/// requests, as fast as the sinks take them; `SetSimulationState` plays, pauses or stops any
/// mode, and playing after a pause is paced in real time again from where the clock stopped
/// (in `lockstep` too; `fast` plays unpaced).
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
            || s.halted_at().is_some()
            || max_ticks.is_some_and(|m| s.tick() >= m)
    };
    let mut state = match mode {
        ClockMode::Lockstep => RunState::Paused,
        ClockMode::Realtime | ClockMode::Fast => RunState::Playing,
    };
    let mut sched = Schedule {
        start_ns: setup.start_ns.unwrap_or_else(os::monotonic_ns),
        period_ns: session.period_ns(),
        max_catch_up: rt.max_catch_up,
    };
    while !done(session) {
        if state == RunState::Playing {
            if mode != ClockMode::Fast {
                os::sleep_until(sched.deadline(session.tick() + 1));
            }
            let controls = session.handle_requests();
            state = control(session, state, controls, stop, &done);
            if state != RunState::Playing {
                continue;
            }
            match mode {
                ClockMode::Realtime => {
                    let now = os::monotonic_ns();
                    let due = sched.due_tick(now);
                    while session.tick() < due && !done(session) {
                        let j = session.tick() + 1;
                        let publish = sched.action(j, now) == TickAction::Publish;
                        session.step(Some(sched.lateness(j, now)), publish);
                    }
                }
                // Sim time, played at real-time pace: every tick published, time waits for
                // the sinks rather than losing messages.
                ClockMode::Lockstep => {
                    let due = sched.due_tick(os::monotonic_ns());
                    while session.tick() < due && !done(session) {
                        session.wait_for_dds(stop);
                        session.step(None, true);
                    }
                }
                ClockMode::Fast => {
                    session.wait_for_dds(stop);
                    session.step(None, true);
                }
            }
        } else {
            let controls = session.wait_requests(Duration::from_millis(20));
            state = control(session, state, controls, stop, &done);
            if state == RunState::Playing {
                // The clock resumes where it stopped: tick k + 1 is due one period from now.
                let now = os::monotonic_ns();
                sched.start_ns = now.saturating_sub(session.tick() * sched.period_ns);
            }
        }
    }
    if mode == ClockMode::Realtime {
        let end = os::monotonic_ns();
        setup.elapsed_ns = end.saturating_sub(sched.start_ns);
        setup.due_ticks = sched.due_tick(end);
    }
    setup
}

/// Serves the driver's requests in `state`; returns the state after them. Steps run only when
/// paused, each to its end (or the run's), before their reply.
fn control(
    session: &mut Session,
    mut state: RunState,
    controls: Vec<Control>,
    stop: &AtomicBool,
    done: &dyn Fn(&Session) -> bool,
) -> RunState {
    for c in controls {
        match c {
            Control::Step {
                token,
                ticks,
                standard,
            } => {
                let paused = state == RunState::Paused;
                if paused {
                    for _ in 0..ticks {
                        if done(session) {
                            break;
                        }
                        session.wait_for_dds(stop);
                        session.step(None, true);
                    }
                }
                let ok = paused && session.halted_at().is_none();
                if !standard {
                    session.reply_step(token, ok);
                    continue;
                }
                let result = if ok {
                    SimResult::ok()
                } else if paused {
                    SimResult::err(
                        result::OPERATION_FAILED,
                        "the run halted (on_non_finite: stop)",
                    )
                } else {
                    let why = "the simulation is not paused: pause it first (SetSimulationState \
                               STATE_PAUSED)";
                    SimResult::err(result::INCORRECT_STATE, why)
                };
                session.reply_sim(token, SimResponse::Result(result));
            }
            Control::GetState { token } => session.reply_sim(
                token,
                SimResponse::State {
                    state: state.wire(),
                    result: SimResult::ok(),
                },
            ),
            Control::SetState {
                token,
                state: target,
            } => {
                let (next, reset, result) = state.set(target);
                if reset {
                    session.reset();
                }
                if next != state {
                    log::info!("simulation {next:?} at tick {}", session.tick());
                }
                state = next;
                session.reply_sim(token, SimResponse::Result(result));
            }
        }
    }
    state
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Config;
    use crate::dds::link::{link, Reply, Request};

    #[test]
    fn lockstep_runs_the_ticks_each_step_request_asks_for_and_replies_with_the_tick() {
        let config = Config {
            clock: ClockMode::Lockstep,
            ..Config::default()
        };
        let (loop_end, dds) = link(64, 16);
        let stop = std::sync::Arc::new(AtomicBool::new(false));
        let looper = {
            let (stop, config) = (stop.clone(), config.clone());
            std::thread::spawn(move || {
                let mut s = Session::new(
                    &config,
                    loop_end,
                    None,
                    0,
                    "/quadsim".into(),
                    crate::ros::topics::Naming::plain("/"),
                );
                let rt = config.realtime.clone();
                let setup = prepare(ClockMode::Lockstep, &rt, None);
                run(ClockMode::Lockstep, &mut s, &stop, None, &rt, setup);
                s.tick()
            })
        };
        // Plays the DDS thread: frames taken (and their boxes handed back) as they come.
        let mut frames = Vec::new();
        let mut step = |token: u64, ticks: u32| {
            dds.requests.send(Request::Step { token, ticks }).unwrap();
            let reply = dds.replies.recv_timeout(Duration::from_secs(5)).unwrap();
            while let Some(f) = dds.outgoing.pop() {
                frames.push(f.cdr.node(crate::ros::topics::Topic::Clock).is_some());
                dds.spare.push(f);
            }
            reply
        };
        let done = |token, tick| Reply::Step {
            token,
            success: true,
            tick,
        };
        assert_eq!(step(1, 5), done(1, 5));
        assert_eq!(step(2, 3), done(2, 8));
        // Nothing runs between requests.
        std::thread::sleep(Duration::from_millis(50));
        assert_eq!(step(3, 0), done(3, 8));
        stop.store(true, Ordering::Relaxed);
        assert_eq!(looper.join().unwrap(), 8);
        // Tick 0 and the 8 stepped, each with its /clock.
        assert_eq!(frames.len(), 9);
        assert!(frames.iter().all(|c| *c));
    }

    fn rt(priority: u32) -> RealtimeParams {
        RealtimeParams {
            priority,
            ..RealtimeParams::default()
        }
    }

    #[test]
    fn the_other_threads_run_below_the_loop() {
        let p = thread_plan(ClockMode::Realtime, &rt(80)).unwrap();
        assert_eq!(
            (
                p.loop_priority,
                p.dds_priority,
                p.event_loop_priority,
                p.recorder_priority
            ),
            (80, Some(79), Some(78), Some(77))
        );
        let cpus = os::allowed_cpus();
        assert_eq!(p.cpu, cpus.last().copied());
        // The DDS thread and RustDDS's event loop: every other CPU, never the loop's.
        assert_eq!(p.other_cpus.len(), cpus.len().saturating_sub(1));
        assert!(p.cpu.is_none_or(|c| !p.other_cpus.contains(&c)));
        // Never at or above the loop: what would reach 0 stays under normal scheduling.
        let p = thread_plan(ClockMode::Realtime, &rt(2)).unwrap();
        assert_eq!(
            (p.dds_priority, p.event_loop_priority, p.recorder_priority),
            (Some(1), None, None)
        );
        assert_eq!(thread_plan(ClockMode::Realtime, &rt(0)), None);
        assert_eq!(thread_plan(ClockMode::Lockstep, &rt(80)), None);
        assert_eq!(thread_plan(ClockMode::Fast, &rt(80)), None);
    }
}
