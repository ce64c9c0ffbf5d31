//! One node session: the [`Engine`] with its inputs taken from the DDS link, its output encoded
//! once and handed to the sinks (the recorder, then the DDS thread), and what only the driver
//! knows (lateness, skipped publications) counted for /diagnostics and the exit summary.
//! Clock-agnostic: the drivers in [`super::driver`] decide when a tick runs.

use std::fs::File;
use std::io::BufWriter;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use super::sim_service::{self, Answer, Control, Entity};
use super::sink::{DdsSink, Flush, Frame, McapSink, Sink};
use crate::config::{ClockMode, Config};
use crate::dds::link::{LoopEnd, Reply, Request, VehicleEndpoints};
use crate::engine::{Engine, EngineSpec, Event, Health, Inputs, RecorderHealth, Tick, VehicleSpec};
use crate::failsafe::FailsafeEvent;
use crate::record::{RecordError, RecordStats, RecorderWatch, SessionLog};
use crate::ros::encoded::Encoded;
use crate::ros::sim_interfaces::{SimResponse, SimResult};
use crate::ros::topics::{Topic, Topics};
use crate::stats::{Histogram, Percentiles};

pub use crate::engine::FailsafeChange;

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

/// Warnings for the log, at most one a second for rejected commands.
#[derive(Default)]
struct Warnings {
    last_reject: Option<u64>,
}

/// Vehicle `vehicle`'s name at the start of its log lines (`quad3: `); nothing for the one
/// vehicle of a node without a fleet (`named` false), whose lines never named it.
struct Who<'a> {
    entities: &'a [Entity],
    named: bool,
    vehicle: usize,
}

impl std::fmt::Display for Who<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self.entities.get(self.vehicle) {
            Some(e) if self.named || self.vehicle > 0 => write!(f, "{}: ", e.name),
            _ => Ok(()),
        }
    }
}

impl Warnings {
    /// Logs `ev`; `entities` name the vehicles (see [`Who`]).
    fn event(
        &mut self,
        ev: &Event,
        tick: u64,
        period_ns: u64,
        rejected: u64,
        entities: &[Entity],
        named: bool,
    ) {
        let who = |v: &usize| Who {
            entities,
            named,
            vehicle: *v,
        };
        let mut reject = |why: std::fmt::Arguments<'_>| {
            let quiet = self
                .last_reject
                .is_some_and(|w| (tick - w) * period_ns < 1_000_000_000);
            if !quiet {
                log::warn!("rejected command ({why}); {rejected} rejected so far");
                self.last_reject = Some(tick);
            }
        };
        match ev {
            Event::Rejected { why, vehicle } => reject(format_args!("{}{why}", who(vehicle))),
            Event::Undecodable { n } => reject(format_args!("{n} failed to decode")),
            Event::Failsafe {
                event: FailsafeEvent::Engaged,
                vehicle,
            } => log::warn!(
                "{}failsafe engaged at tick {tick}: no valid command for the timeout",
                who(vehicle)
            ),
            Event::Failsafe { vehicle, .. } => {
                log::info!("{}failsafe cleared at tick {tick}", who(vehicle))
            }
            Event::Reset { vehicle } => {
                log::info!("{}reset to the initial state at tick {tick}", who(vehicle))
            }
            Event::NonFinite {
                reset: true,
                vehicle,
            } => log::error!(
                "{}non-finite state at tick {}: resetting the vehicle",
                who(vehicle),
                tick + 1
            ),
            Event::NonFinite {
                reset: false,
                vehicle,
            } => log::error!(
                "{}non-finite state at tick {}: stopping the run (on_non_finite: stop)",
                who(vehicle),
                tick + 1
            ),
            Event::Parameters { n } => {
                log::info!("{n} parameter change(s) in effect at tick {tick}")
            }
            Event::ParametersRefused => {
                log::warn!("parameter changes due at tick {tick} refused: nothing changed")
            }
        }
    }
}

pub struct Session {
    engine: Engine,
    inputs: Inputs,
    cdr: Encoded,
    dds: DdsSink,
    log: Option<McapSink<BufWriter<File>>>,
    #[cfg(feature = "live")]
    live: Option<crate::live::LiveSink>,
    pub lateness: Histogram,
    window: Histogram,
    window_late: u64,
    late_ticks: u64,
    skipped: u64,
    /// `link.undecodable` as last handed to the engine.
    undecodable_seen: u64,
    warnings: Warnings,
    /// The vehicles as Simulation Interfaces entities (index = vehicle).
    entities: Vec<Entity>,
}

impl Session {
    pub fn new(
        config: &Config,
        link: LoopEnd,
        log: Option<FileLog>,
        stamp_offset_ns: u64,
        node_name: String,
    ) -> Self {
        let vehicles = VehicleSpec::fleet(config);
        let entities = vehicles
            .iter()
            .map(|v| Entity {
                name: match config.fleet.named() {
                    true => v.name.clone(),
                    false => sim_service::entity_name(&node_name),
                },
                radius: v.airframe.arm_length,
            })
            .collect();
        let engine = Engine::new(
            EngineSpec::node(config, stamp_offset_ns, &node_name),
            &vehicles,
            &Inputs::default(),
        );
        let flush_ticks = ((config.record.flush_interval / config.dt()).floor() as u64).max(1);
        // In sim-time modes time waits for the recorder instead of losing messages.
        let flush = match config.clock {
            ClockMode::Realtime => Flush::EveryNow { ticks: flush_ticks },
            ClockMode::Lockstep | ClockMode::Fast => Flush::Every { ticks: flush_ticks },
        };
        let mut s = Session {
            engine,
            inputs: Inputs::default(),
            cdr: Encoded::default(),
            dds: DdsSink { link },
            log: log.map(|l| McapSink::new(l, flush)),
            #[cfg(feature = "live")]
            live: None,
            lateness: Histogram::default(),
            window: Histogram::default(),
            window_late: 0,
            late_ticks: 0,
            skipped: 0,
            undecodable_seen: 0,
            warnings: Warnings::default(),
            entities,
        };
        if let Some(log) = &mut s.log {
            let urdf = crate::ros::urdf::description_cdr(config);
            let t = s.engine.stamp(0);
            log.log.push_cdr(Topic::RobotDescription, 0, t, &urdf);
        }
        s.emit(true, true, s.engine.stamp(0));
        s
    }

    pub fn tick(&self) -> u64 {
        self.engine.tick_index()
    }

    pub fn engine(&self) -> &Engine {
        &self.engine
    }

    pub fn period_ns(&self) -> u64 {
        self.engine.period_ns()
    }

    pub fn halted_at(&self) -> Option<u64> {
        self.engine.halted_at()
    }

    pub fn failsafe_changes(&self) -> &[FailsafeChange] {
        self.engine.failsafe_changes()
    }

    /// Serves what arrived from the service clients (resets and teleports take effect at once,
    /// before the next tick; parameter changes at the next tick); returns what is the
    /// driver's to serve.
    pub fn handle_requests(&mut self) -> Vec<Control> {
        let mut controls = Vec::new();
        while let Ok(r) = self.dds.link.requests.try_recv() {
            controls.extend(self.serve(r));
        }
        controls
    }

    fn serve(&mut self, r: Request) -> Option<Control> {
        match r {
            Request::Reset { token, vehicle } => {
                match vehicle {
                    None => self.reset(),
                    Some(v) => {
                        self.engine.reset_now(v);
                        log::info!(
                            "{} reset to its initial state at tick {}",
                            self.entities.get(v).map_or("?", |e| e.name.as_str()),
                            self.tick()
                        );
                    }
                }
                self.reply(Reply::Reset { token });
                None
            }
            Request::Step { token, ticks } => Some(Control::Step {
                token,
                ticks: ticks.into(),
                standard: false,
            }),
            Request::Parameters(changes) => {
                self.inputs.parameters.extend(changes);
                None
            }
            Request::Sim { token, req } => {
                match sim_service::answer(&mut self.engine, &self.entities, token, req) {
                    Answer::Now { resp, reset } => {
                        if reset {
                            self.reset();
                        }
                        self.reply_sim(token, resp);
                        None
                    }
                    Answer::Driver(c) => Some(c),
                    Answer::Spawn(spec) => {
                        self.spawn(token, &spec);
                        None
                    }
                    Answer::Delete(v) => {
                        self.engine.delete(v);
                        log::info!("{} deleted at tick {}", self.entities[v].name, self.tick());
                        self.reply(Reply::Sim {
                            token,
                            resp: Box::new(SimResponse::Result(SimResult::ok())),
                            change: Some(VehicleEndpoints::Deleted { vehicle: v }),
                        });
                        None
                    }
                }
            }
        }
    }

    /// Starts a vehicle now (`SpawnEntity`): in the engine, as an entity, in the recording
    /// (its channels), then at the DDS thread (its endpoints, before it publishes the vehicle's
    /// first state), which answers the request.
    fn spawn(&mut self, token: u64, spec: &VehicleSpec) {
        let v = self.engine.spawn(spec);
        self.entities.push(Entity {
            name: spec.name.clone(),
            radius: spec.airframe.arm_length,
        });
        let fq = &self.engine.spec().node_name;
        let ns = fq.rsplit_once('/').map_or("", |(ns, _)| ns);
        let topics = Topics::vehicle(ns, &spec.name);
        let qos = &self.engine.spec().config.qos;
        let recorded = match self.log.as_mut().map(|l| l.log.add_vehicle(&topics, qos)) {
            Some(Err(e)) => format!("; not recorded ({e})"),
            _ => String::new(),
        };
        #[cfg(feature = "live")]
        if let Some(live) = &mut self.live {
            live.add_vehicle(&topics);
        }
        let p = spec.initial.p;
        log::info!(
            "{} spawned at tick {} at [{}, {}, {}], topics {}/...{recorded}",
            spec.name,
            self.tick(),
            p.x,
            p.y,
            p.z,
            topics.pose.trim_end_matches("/pose"),
        );
        self.reply(Reply::Sim {
            token,
            resp: Box::new(SimResponse::Spawned {
                result: SimResult::ok(),
                entity_name: spec.name.clone(),
            }),
            change: Some(VehicleEndpoints::Spawned {
                vehicle: v,
                topics: Box::new(topics),
            }),
        });
    }

    /// Every vehicle back at its initial state, now.
    pub fn reset(&mut self) {
        for v in 0..self.entities.len() {
            if self.engine.is_active(v) {
                self.engine.reset_now(v);
            }
        }
        log::info!("reset to the initial state at tick {}", self.tick());
    }

    /// Sends a reply to the DDS thread and wakes it.
    pub fn reply(&self, reply: Reply) {
        let _ = self.dds.link.replies.send(reply);
        self.dds.link.wake_dds();
    }

    /// Answers a Simulation Interfaces request.
    pub fn reply_sim(&self, token: u64, resp: SimResponse) {
        self.reply(Reply::Sim {
            token,
            resp: Box::new(resp),
            change: None,
        });
    }

    /// Waits up to `timeout` for a service request, then serves what arrived.
    pub fn wait_requests(&mut self, timeout: Duration) -> Vec<Control> {
        match self.dds.link.requests.recv_timeout(timeout) {
            Ok(r) => {
                let mut controls: Vec<_> = self.serve(r).into_iter().collect();
                controls.extend(self.handle_requests());
                controls
            }
            Err(_) => Vec::new(),
        }
    }

    /// In sim-time modes the loop waits for the DDS thread instead of dropping messages: time
    /// does not run away while it waits.
    pub fn wait_for_dds(&self, stop: &AtomicBool) {
        let link = &self.dds.link;
        while !link.outgoing.has_room(8) && !stop.load(Ordering::Relaxed) {
            link.wake_dds();
            std::thread::sleep(Duration::from_micros(50));
        }
    }

    pub fn reply_step(&self, token: u64, success: bool) {
        self.reply(Reply::Step {
            token,
            success,
            tick: self.tick(),
        });
    }

    /// Runs one tick: requests and commands due, the engine's step, outputs. `lateness_ns` is
    /// how late the tick started (realtime only); `publish` false steps and records without
    /// publishing.
    pub fn step(&mut self, lateness_ns: Option<u64>, publish: bool) {
        let link = &self.dds.link;
        let undecodable = link.undecodable.load(Ordering::Relaxed);
        self.inputs.undecodable = undecodable.saturating_sub(self.undecodable_seen);
        self.undecodable_seen = undecodable;
        while let Some(c) = link.commands.pop() {
            self.inputs.commands.push(c);
        }
        let before = self.engine.tick_index();
        let period = self.engine.period_ns();
        let stepped = matches!(self.engine.tick(&self.inputs), Tick::Stepped(_));
        let rejected = self.engine.counters().rejected;
        for ev in self.engine.output().events {
            let named = self.engine.spec().config.fleet.named();
            let entities = &self.entities;
            self.warnings
                .event(ev, before, period, rejected, entities, named);
        }
        if stepped {
            if let Some(l) = lateness_ns {
                self.lateness.record(l);
                self.window.record(l);
                if l > period {
                    self.late_ticks += 1;
                    self.window_late += 1;
                }
            }
            if !publish {
                self.skipped += 1;
            }
        }
        self.emit(stepped, publish, self.engine.stamp(before));
        self.inputs.clear();
    }

    /// /diagnostics when due (or at a halt), then the tick's frame to the sinks.
    /// `commands_at`: the log time of the commands the tick took (the stamp of the tick before).
    fn emit(&mut self, stepped: bool, publish: bool, commands_at: crate::time::Stamp) {
        if !stepped || self.engine.output().diagnostics_due {
            let watch = self.log.as_ref().map(McapSink::watch);
            let (written, bytes) = self.log.as_ref().map_or((0, 0), |l| l.log.written());
            let w = self.window.percentiles();
            let link = &self.dds.link;
            let health = Health {
                lateness_p50_ns: w.p50_ns,
                lateness_p99_ns: w.p99_ns,
                lateness_max_ns: w.max_ns,
                late_window: self.window_late,
                late_session: self.late_ticks,
                lateness_p99_session_ns: self.lateness.percentiles().p99_ns,
                skipped: self.skipped,
                publish_dropped: link.outgoing.dropped(),
                command_dropped: link.commands.dropped(),
                recorder: RecorderHealth {
                    written,
                    dropped: self.log.as_ref().map_or(0, |l| l.log.dropped().messages),
                    bytes,
                    failed: self.log.as_ref().is_some_and(McapSink::failed),
                    error: watch.as_ref().and_then(|w| w.error()).unwrap_or_default(),
                },
            };
            self.engine.report(&health);
            self.window.clear();
            self.window_late = 0;
        }
        let out = self.engine.output();
        self.cdr.encode(&out, out.diagnostics);
        let frame = Frame {
            out: &out,
            stepped,
            publish,
            commands: &self.inputs.commands,
            commands_at,
            cdr: &self.cdr,
        };
        if let Some(log) = &mut self.log {
            log.frame(&frame);
        }
        self.dds.frame(&frame);
        #[cfg(feature = "live")]
        if let Some(live) = &mut self.live {
            live.frame(&frame);
        }
    }

    /// Feeds the live view from now on.
    #[cfg(feature = "live")]
    pub fn set_live(&mut self, live: Option<crate::live::LiveSink>) {
        self.live = live;
    }

    /// For other threads: whether and why the recorder failed.
    pub fn recorder_watch(&self) -> Option<RecorderWatch> {
        self.log.as_ref().map(McapSink::watch)
    }

    pub fn session_lateness(&self) -> Percentiles {
        self.lateness.percentiles()
    }

    pub fn publish_dropped(&self) -> u64 {
        self.dds.link.outgoing.dropped()
    }

    /// What the session counted so far.
    pub fn counters(&self) -> Counters {
        let c = self.engine.counters();
        Counters {
            ticks: c.ticks,
            accepted: c.accepted,
            rejected: c.rejected,
            late_ticks: self.late_ticks,
            skipped: self.skipped,
            failsafe_engaged: c.failsafe_engaged,
            resets: c.resets,
            non_finite: c.non_finite,
            recorder_dropped: self.log.as_ref().map_or(0, |l| l.log.dropped().messages),
        }
    }

    /// Ends the session: finishes the recording with the closing statistics.
    pub fn finish(mut self) -> (Counters, Option<Result<RecordStats, RecordError>>) {
        let p = self.lateness.percentiles();
        let c = self.counters();
        let e = &self.engine;
        let join = |xs: &mut dyn Iterator<Item = String>| xs.collect::<Vec<_>>().join(",");
        let stats = std::collections::BTreeMap::from([
            ("ticks".into(), c.ticks.to_string()),
            ("sim_time_ns".into(), (c.ticks * e.period_ns()).to_string()),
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
                join(&mut e.failsafe_changes().iter().map(|f| match f.vehicle {
                    0 => format!("{}:{:?}", f.tick, f.event),
                    v => format!("{}:{:?}:{v}", f.tick, f.event),
                })),
            ),
            ("recorder_dropped".into(), c.recorder_dropped.to_string()),
            ("non_finite".into(), c.non_finite.to_string()),
            (
                "halted_at".into(),
                e.halted_at().map_or(String::new(), |t| t.to_string()),
            ),
            (
                "reset_ticks".into(),
                crate::engine::format_resets(e.reset_ticks()),
            ),
            (
                "entity_states".into(),
                crate::engine::format_entity_states(e.entity_states_set()),
            ),
            (
                "fleet_changes".into(),
                crate::engine::format_fleet_changes(e.fleet_changes()),
            ),
        ]);
        let rec = self.log.take().map(|l| l.log.finish(stats).map(|(_, s)| s));
        (c, rec)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dds::link::link;
    use crate::ros::msgs::Command;

    #[test]
    fn commands_that_failed_to_decode_count_as_rejected() {
        let (loop_end, dds_end) = link(16, 16);
        let mut s = Session::new(&Config::default(), loop_end, None, 0, "quadsim".into());
        dds_end.commands.push(crate::engine::VehicleCommand {
            vehicle: 0,
            msg: Command {
                mode: 99,
                ..Command::default()
            },
        });
        dds_end.undecodable.fetch_add(3, Ordering::Relaxed);
        s.step(None, false);
        let c = s.counters();
        assert_eq!((c.accepted, c.rejected), (0, 4));
        // Counted once: a later tick adds only what is new.
        s.step(None, false);
        assert_eq!(s.counters().rejected, 4);
        dds_end.undecodable.fetch_add(1, Ordering::Relaxed);
        s.step(None, false);
        let (c, rec) = s.finish();
        assert_eq!(c.rejected, 5);
        assert!(rec.is_none());
    }
}
