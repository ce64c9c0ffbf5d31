//! One node session's tick: commands in, watchdog, step, state out (to DDS and to the log),
//! with the counters and lateness statistics that /diagnostics and the exit summary report.
//! Clock-agnostic: the drivers in [`super::driver`] decide when a tick runs.

use std::fs::File;
use std::io::BufWriter;
use std::sync::atomic::Ordering;

use crate::command::{Command as CoreCommand, CommandLimits};
use crate::config::{ClockMode, Config};
use crate::failsafe::{FailsafeEvent, Watchdog};
use crate::record::{RecordError, RecordStats, SessionLog};
use crate::ros::convert::{StateMessages, BODY_FRAME, WORLD_FRAME};
use crate::ros::msgs::{
    Clock, DiagnosticArray, DiagnosticStatus, Header, KeyValue, TfMessage, Transform,
    TransformStamped,
};
use crate::runtime::link::{LoopEnd, Outgoing, Reply, Request};
use crate::runtime::os;
use crate::runtime::stats::{Histogram, Percentiles};
use crate::sensors::Imu;
use crate::sim::{Guarded, NonFinitePolicy, Simulator};
use crate::time::SimTime;

pub type FileLog = SessionLog<BufWriter<File>>;

/// What a session counted.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Counters {
    /// Steps taken.
    pub ticks: u64,
    pub accepted: u64,
    pub rejected: u64,
    /// Ticks that started more than one period after their deadline.
    pub late_ticks: u64,
    /// Ticks stepped but not published (beyond `realtime.max_catch_up`).
    pub skipped: u64,
    pub failsafe_engaged: u64,
    pub resets: u64,
    /// Steps that produced a non-finite state (never published; see `on_non_finite`).
    pub non_finite: u64,
    /// Messages the recorder could not take (its queue was full); filled in at the end.
    pub recorder_dropped: u64,
}

/// A failsafe transition, for the exit summary (and the log's /diagnostics).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct FailsafeChange {
    pub tick: u64,
    pub event: FailsafeEvent,
}

pub struct Session {
    sim: Simulator,
    watchdog: Watchdog,
    limits: CommandLimits,
    msgs: StateMessages,
    tf: TfMessage,
    period_ns: u64,
    dt: f64,
    /// The current state is at this tick.
    tick: u64,
    /// Node clock = `stamp_offset_ns` + sim time (wall-clock epoch in realtime, 0 otherwise).
    stamp_offset_ns: u64,
    tf_every: u64,
    clock_every: Option<u64>,
    diag_every: u64,
    flush_every: u64,
    blocking_log: bool,
    link: LoopEnd,
    log: Option<FileLog>,
    log_failed: bool,
    pub counters: Counters,
    pub lateness: Histogram,
    window: Histogram,
    window_late: u64,
    pub failsafe_changes: Vec<FailsafeChange>,
    /// Ticks at which the vehicle was reset (by `~/reset` or after a non-finite state), for
    /// the log: re-simulation needs them.
    pub reset_ticks: Vec<u64>,
    last_reject_warning: Option<u64>,
    /// `link.undecodable` as last counted into `counters.rejected`.
    undecodable_seen: u64,
    on_non_finite: NonFinitePolicy,
    /// `counters.non_finite` at the last /diagnostics (a new one since then is a warning).
    non_finite_reported: u64,
    /// Set when a non-finite state stopped the run (`on_non_finite: stop`): the tick it would
    /// have been. The session publishes nothing more; the drivers end the run.
    pub halted_at: Option<u64>,
    node_name: String,
    clock_mode: ClockMode,
}

fn every(rate_hz: f64, tick_rate: f64) -> u64 {
    ((tick_rate / rate_hz).round() as u64).max(1)
}

impl Session {
    pub fn new(
        config: &Config,
        link: LoopEnd,
        log: Option<FileLog>,
        stamp_offset_ns: u64,
        node_name: String,
    ) -> Self {
        let dt = config.dt();
        let (gs, as_) = Imu::new(config.imu.clone()).noise_std(dt);
        let sim_time_modes = config.clock != ClockMode::Realtime;
        let c = &config.command;
        let mut s = Session {
            sim: Simulator::new(config.sim_params(), config.initial_state.body()),
            watchdog: Watchdog::new(
                SimTime::from_secs_f64(c.timeout).unwrap_or(SimTime::ZERO),
                c.failsafe,
                c.initial,
                config.gravity,
            ),
            limits: c.limits.clone(),
            msgs: StateMessages::new(gs * gs, as_ * as_),
            tf: TfMessage {
                transforms: vec![TransformStamped {
                    header: Header {
                        stamp: Default::default(),
                        frame_id: WORLD_FRAME.into(),
                    },
                    child_frame_id: BODY_FRAME.into(),
                    transform: Transform::default(),
                }],
            },
            period_ns: config.period_ns(),
            dt,
            tick: 0,
            stamp_offset_ns,
            tf_every: every(config.publish.tf_rate_hz, config.rate_hz),
            clock_every: sim_time_modes
                .then(|| every(config.publish.clock_rate_hz, config.rate_hz)),
            diag_every: every(config.publish.diagnostics_rate_hz, config.rate_hz),
            flush_every: ((config.record.flush_interval / dt).floor() as u64).max(1),
            // In sim-time modes time waits for the recorder instead of losing messages.
            blocking_log: sim_time_modes,
            link,
            log,
            log_failed: false,
            counters: Counters::default(),
            lateness: Histogram::default(),
            window: Histogram::default(),
            window_late: 0,
            failsafe_changes: Vec::new(),
            reset_ticks: Vec::new(),
            last_reject_warning: None,
            undecodable_seen: 0,
            on_non_finite: config.on_non_finite,
            non_finite_reported: 0,
            halted_at: None,
            node_name,
            clock_mode: config.clock,
        };
        let cmd = s.watchdog.initial();
        // Motors start at the initial command's thrust (hover in the air stays in the air).
        s.sim.spin_up(&cmd);
        let out = s.sim.observe(&cmd, dt);
        s.msgs.update(s.stamp(0), &out);
        s.publish_state(true);
        s.link.wake_dds();
        s
    }

    pub fn tick(&self) -> u64 {
        self.tick
    }

    /// The state messages of the current tick (what was published and recorded).
    pub fn state_messages(&self) -> &StateMessages {
        &self.msgs
    }

    pub fn period_ns(&self) -> u64 {
        self.period_ns
    }

    fn stamp(&self, tick: u64) -> SimTime {
        SimTime::from_nanos(self.stamp_offset_ns + tick * self.period_ns)
    }

    fn publish_state(&mut self, publish: bool) {
        let t = self.stamp(self.tick);
        let has_tf = self.tick.is_multiple_of(self.tf_every);
        if has_tf {
            let tf = &mut self.tf.transforms[0];
            tf.header.stamp = t.into();
            tf.transform = Transform {
                translation: self.msgs.pose.pose.position,
                rotation: self.msgs.pose.pose.orientation,
            };
        }
        if publish {
            self.link
                .push_state(&self.msgs, has_tf.then_some(&self.tf), os::monotonic_ns());
        }
        if let Some(log) = &mut self.log {
            log.state(t, &self.msgs);
            if has_tf {
                log.tf(t, &self.tf);
            }
        }
        if let Some(n) = self.clock_every {
            if self.tick.is_multiple_of(n) {
                let c = Clock { clock: t.into() };
                self.link.outgoing.push(Outgoing::Clock(c));
                if let Some(log) = &mut self.log {
                    log.clock(t, &c);
                }
            }
        }
    }

    fn failsafe(&mut self, ev: Option<FailsafeEvent>) {
        if let Some(event) = ev {
            if event == FailsafeEvent::Engaged {
                self.counters.failsafe_engaged += 1;
                log::warn!(
                    "failsafe engaged at tick {}: no valid command for the timeout",
                    self.tick
                );
            } else {
                log::info!("failsafe cleared at tick {}", self.tick);
            }
            self.failsafe_changes.push(FailsafeChange {
                tick: self.tick,
                event,
            });
        }
    }

    fn take_commands(&mut self) {
        // Commands that failed to decode on the DDS thread count as rejected too.
        let undecodable = self.link.undecodable.load(Ordering::Relaxed);
        let new = undecodable.saturating_sub(self.undecodable_seen);
        if new > 0 {
            self.undecodable_seen = undecodable;
            self.reject(format_args!("{new} failed to decode"), new);
        }
        let t = SimTime::from_tick(self.tick, self.period_ns);
        let stamp = self.stamp(self.tick);
        while let Some(c) = self.link.commands.pop() {
            if let Some(log) = &mut self.log {
                log.command(stamp, &c);
            }
            match CoreCommand::from_wire(c.mode, c.u, &self.limits) {
                Ok(cmd) => {
                    self.counters.accepted += 1;
                    let ev = self.watchdog.command(t, cmd);
                    self.failsafe(ev);
                }
                Err(why) => self.reject(format_args!("{why}"), 1),
            }
        }
    }

    /// Counts `n` rejected commands; warns at most once a second.
    fn reject(&mut self, why: std::fmt::Arguments<'_>, n: u64) {
        self.counters.rejected += n;
        let quiet = self
            .last_reject_warning
            .is_some_and(|w| (self.tick - w) * self.period_ns < 1_000_000_000);
        if !quiet {
            log::warn!(
                "rejected command ({why}); {} rejected so far",
                self.counters.rejected
            );
            self.last_reject_warning = Some(self.tick);
        }
    }

    /// Serves `~/reset` (and answers `~/step` outside lockstep); returns step requests.
    pub fn handle_requests(&mut self) -> Vec<(u64, u32)> {
        let mut steps = Vec::new();
        while let Ok(r) = self.link.requests.try_recv() {
            steps.extend(self.serve(r));
        }
        steps
    }

    fn serve(&mut self, r: Request) -> Option<(u64, u32)> {
        match r {
            Request::Reset { token } => {
                self.sim.reset();
                // As at start-up: motors at the initial command's thrust.
                self.sim.spin_up(&self.watchdog.initial());
                self.counters.resets += 1;
                self.reset_ticks.push(self.tick);
                log::info!("reset to the initial state at tick {}", self.tick);
                let _ = self.link.replies.send(Reply::Reset { token });
                self.link.wake_dds();
                None
            }
            Request::Step { token, ticks } if self.clock_mode == ClockMode::Lockstep => {
                Some((token, ticks))
            }
            Request::Step { token, .. } => {
                self.reply_step(token, false);
                None
            }
        }
    }

    /// Waits up to `timeout` for a service request, then serves what arrived.
    pub fn wait_requests(&mut self, timeout: std::time::Duration) -> Vec<(u64, u32)> {
        match self.link.requests.recv_timeout(timeout) {
            Ok(r) => {
                let mut steps: Vec<_> = self.serve(r).into_iter().collect();
                steps.extend(self.handle_requests());
                steps
            }
            Err(_) => Vec::new(),
        }
    }

    /// In sim-time modes the loop waits for the DDS thread instead of dropping messages: time
    /// does not run away while it waits.
    pub fn wait_for_dds(&self, stop: &std::sync::atomic::AtomicBool) {
        while !self.link.outgoing.has_room(8) && !stop.load(std::sync::atomic::Ordering::Relaxed) {
            self.link.wake_dds();
            std::thread::sleep(std::time::Duration::from_micros(50));
        }
    }

    pub fn reply_step(&self, token: u64, success: bool) {
        let _ = self.link.replies.send(Reply::Step {
            token,
            success,
            tick: self.tick,
        });
        self.link.wake_dds();
    }

    /// Runs one tick: commands due, watchdog, one step, outputs. `lateness_ns` is how late the
    /// tick started (realtime only); `publish` false steps and records without publishing.
    pub fn step(&mut self, lateness_ns: Option<u64>, publish: bool) {
        self.take_commands();
        let t = SimTime::from_tick(self.tick, self.period_ns);
        let (cmd, ev) = self.watchdog.active(t);
        self.failsafe(ev);
        // A non-finite step is caught on the step that made it: neither published nor recorded.
        let at = self.tick + 1;
        let out = match self.sim.step_guarded(&cmd, self.dt, self.on_non_finite) {
            Guarded::Finite(out) => out,
            Guarded::Reset(out) => {
                self.counters.non_finite += 1;
                log::error!("non-finite state at tick {at}: resetting the vehicle");
                self.reset_ticks.push(at);
                out
            }
            Guarded::Stopped => {
                self.counters.non_finite += 1;
                log::error!(
                    "non-finite state at tick {at}: stopping the run (on_non_finite: stop)"
                );
                self.halted_at = Some(at);
                self.diagnostics();
                self.link.wake_dds();
                return;
            }
        };
        self.tick += 1;
        self.counters.ticks += 1;
        if let Some(l) = lateness_ns {
            self.lateness.record(l);
            self.window.record(l);
            if l > self.period_ns {
                self.counters.late_ticks += 1;
                self.window_late += 1;
            }
        }
        if !publish {
            self.counters.skipped += 1;
        }
        self.msgs.update(self.stamp(self.tick), &out);
        self.publish_state(publish);
        if self.tick.is_multiple_of(self.diag_every) {
            self.diagnostics();
        }
        if self.tick.is_multiple_of(self.flush_every) {
            self.hand_over_log();
        }
        self.link.wake_dds();
    }

    fn hand_over_log(&mut self) {
        let Some(log) = &mut self.log else { return };
        if self.log_failed {
            return;
        }
        let r = if self.blocking_log {
            log.hand_over()
        } else {
            log.hand_over_now()
        };
        if r.is_err() {
            self.log_failed = true;
            log::error!(
                "the recorder failed at tick {}; the loop keeps running without recording",
                self.tick
            );
        }
    }

    fn diagnostics(&mut self) {
        let w = self.window.percentiles();
        let s = self.lateness.percentiles();
        let us = |ns: u64| format!("{:.1}", ns as f64 / 1000.0);
        let (written, bytes) = self.log.as_ref().map_or((0, 0), |l| l.written());
        let dropped = self.log.as_ref().map_or(0, |l| l.dropped().messages);
        let engaged = self.watchdog.engaged();
        let kv = |k: &str, v: String| KeyValue {
            key: k.into(),
            value: v,
        };
        let values = vec![
            kv("clock", format!("{:?}", self.clock_mode).to_lowercase()),
            kv("ticks", self.counters.ticks.to_string()),
            kv("lateness p50 us", us(w.p50_ns)),
            kv("lateness p99 us", us(w.p99_ns)),
            kv("lateness max us", us(w.max_ns)),
            kv("late ticks (window)", self.window_late.to_string()),
            kv("late ticks (session)", self.counters.late_ticks.to_string()),
            kv("lateness p99 us (session)", us(s.p99_ns)),
            kv("skipped publications", self.counters.skipped.to_string()),
            kv("commands accepted", self.counters.accepted.to_string()),
            kv("commands rejected", self.counters.rejected.to_string()),
            kv("failsafe", if engaged { "engaged" } else { "ok" }.into()),
            kv(
                "failsafe engagements",
                self.counters.failsafe_engaged.to_string(),
            ),
            kv(
                "publish queue dropped",
                self.link.outgoing.dropped().to_string(),
            ),
            kv(
                "command queue dropped",
                self.link.commands.dropped().to_string(),
            ),
            kv("recorder messages written", written.to_string()),
            kv("recorder messages dropped", dropped.to_string()),
            kv("recorder bytes", bytes.to_string()),
            kv("recorder failed", self.log_failed.to_string()),
            kv("recorder error", self.recorder_error().unwrap_or_default()),
            kv("non-finite states", self.counters.non_finite.to_string()),
        ];
        let new_non_finite = self.counters.non_finite > self.non_finite_reported;
        self.non_finite_reported = self.counters.non_finite;
        let (level, message) = if self.halted_at.is_some() {
            (DiagnosticStatus::ERROR, "stopped: non-finite state")
        } else if self.log_failed {
            (
                DiagnosticStatus::ERROR,
                "recorder failed (see recorder error)",
            )
        } else if new_non_finite {
            (DiagnosticStatus::ERROR, "non-finite state: vehicle reset")
        } else if engaged {
            (DiagnosticStatus::WARN, "failsafe engaged")
        } else if dropped > 0 || self.window_late > 0 {
            (DiagnosticStatus::WARN, "late ticks or dropped messages")
        } else {
            (DiagnosticStatus::OK, "running")
        };
        let t = self.stamp(self.tick);
        let msg = DiagnosticArray {
            header: Header {
                stamp: t.into(),
                frame_id: String::new(),
            },
            status: vec![DiagnosticStatus {
                level,
                name: format!("{}: simulation", self.node_name),
                message: message.into(),
                hardware_id: "quadsim".into(),
                values,
            }],
        };
        if let Some(log) = &mut self.log {
            log.diagnostics(t, &msg);
        }
        self.link.outgoing.push(Outgoing::Diagnostics(msg));
        self.window.clear();
        self.window_late = 0;
    }

    /// Why the recorder failed, once it has.
    pub fn recorder_error(&self) -> Option<String> {
        let w = self.log.as_ref()?.watch();
        w.error().map(str::to_string)
    }

    /// For other threads: whether and why the recorder failed.
    pub fn recorder_watch(&self) -> Option<crate::record::RecorderWatch> {
        self.log.as_ref().map(|l| l.watch())
    }

    pub fn session_lateness(&self) -> Percentiles {
        self.lateness.percentiles()
    }

    pub fn publish_dropped(&self) -> u64 {
        self.link.outgoing.dropped()
    }

    /// Ends the session: finishes the recording with the closing statistics.
    pub fn finish(mut self) -> (Counters, Option<Result<RecordStats, RecordError>>) {
        let p = self.lateness.percentiles();
        self.counters.recorder_dropped = self.log.as_ref().map_or(0, |l| l.dropped().messages);
        let c = self.counters.clone();
        let stats = std::collections::BTreeMap::from([
            ("ticks".into(), c.ticks.to_string()),
            ("sim_time_ns".into(), (c.ticks * self.period_ns).to_string()),
            ("commands_accepted".into(), c.accepted.to_string()),
            ("commands_rejected".into(), c.rejected.to_string()),
            ("late_ticks".into(), c.late_ticks.to_string()),
            ("skipped".into(), c.skipped.to_string()),
            ("lateness_p50_ns".into(), p.p50_ns.to_string()),
            ("lateness_p99_ns".into(), p.p99_ns.to_string()),
            ("lateness_p999_ns".into(), p.p999_ns.to_string()),
            ("lateness_max_ns".into(), p.max_ns.to_string()),
            ("failsafe_engaged".into(), c.failsafe_engaged.to_string()),
            (
                "failsafe_changes".into(),
                self.failsafe_changes
                    .iter()
                    .map(|f| format!("{}:{:?}", f.tick, f.event))
                    .collect::<Vec<_>>()
                    .join(","),
            ),
            ("recorder_dropped".into(), c.recorder_dropped.to_string()),
            ("non_finite".into(), c.non_finite.to_string()),
            (
                "halted_at".into(),
                self.halted_at.map_or(String::new(), |t| t.to_string()),
            ),
            (
                "reset_ticks".into(),
                self.reset_ticks
                    .iter()
                    .map(u64::to_string)
                    .collect::<Vec<_>>()
                    .join(","),
            ),
        ]);
        let rec = self.log.take().map(|l| l.finish(stats).map(|(_, s)| s));
        (c, rec)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ros::msgs::Command;
    use crate::runtime::link::link;

    #[test]
    fn commands_that_failed_to_decode_count_as_rejected() {
        let (loop_end, dds_end) = link(16, 16);
        let mut s = Session::new(&Config::default(), loop_end, None, 0, "quadsim".into());
        dds_end.commands.push(Command {
            mode: 99,
            ..Command::default()
        });
        dds_end.undecodable.fetch_add(3, Ordering::Relaxed);
        s.step(None, false);
        assert_eq!((s.counters.accepted, s.counters.rejected), (0, 4));
        // Counted once: a later tick adds only what is new.
        s.step(None, false);
        assert_eq!(s.counters.rejected, 4);
        dds_end.undecodable.fetch_add(1, Ordering::Relaxed);
        s.step(None, false);
        let (c, rec) = s.finish();
        assert_eq!(c.rejected, 5);
        assert!(rec.is_none());
    }
}
