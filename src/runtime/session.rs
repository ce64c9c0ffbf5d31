//! One node session: the [`Engine`] with its input events taken from the DDS link (commands,
//! and what service requests ask for: resets, teleports, spawns, deletions, parameter changes)
//! in the order they came, its output encoded once and handed with those events to the sinks
//! (the recorder, the DDS thread, the live view, in that order), and what only the driver knows
//! (lateness, skipped publications) counted for /diagnostics and the exit summary.
//! Clock-agnostic: the drivers in [`super::driver`] decide when a tick runs.

use std::fs::File;
use std::io::BufWriter;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use super::sim_service::{self, Answer, Control, Entity};
use super::summary::Summary;
use crate::config::{ClockMode, Config};
use crate::dds::link::{LoopEnd, Reply, Request, VehicleEndpoints};
use crate::dds::sink::DdsSink;
use crate::dynamics::RigidBody;
use crate::engine::{Engine, EngineSpec, Event, Health, Input, Inputs, Tick, VehicleSpec};
use crate::failsafe::FailsafeEvent;
use crate::record::{Closed, Flush, McapSink, RecordError, RecordStats, RecorderWatch, SessionLog};
use crate::ros::encoded::Encoded;
use crate::ros::sim_interfaces::{SimResponse, SimResult};
use crate::ros::topics::{Naming, Topic};
use crate::sink::{Frame, Sink};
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
            Event::Reset { vehicle: None } => {
                log::info!("reset to the initial state at tick {tick}")
            }
            Event::Reset { vehicle: Some(v) } => {
                log::info!("{}reset to its initial state at tick {tick}", who(v))
            }
            Event::Teleported { vehicle, body } => {
                let p = body.p;
                log::info!(
                    "{}state set at tick {tick}: at [{}, {}, {}]",
                    who(vehicle),
                    p.x,
                    p.y,
                    p.z
                )
            }
            Event::Spawned { vehicle } => log::info!("{}spawned at tick {tick}", who(vehicle)),
            Event::Deleted { vehicle } => log::info!("{}deleted at tick {tick}", who(vehicle)),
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

/// `health` with what each of `sinks` reports.
fn with_sinks<'s>(sinks: &'s [Box<dyn Sink + Send>], mut health: Health<'s>) -> Health<'s> {
    for s in sinks {
        s.health(&mut health);
    }
    health
}

/// The recorder of a session: its progress for other threads, and where its closing result goes.
struct Recorder {
    watch: RecorderWatch,
    closed: Closed,
}

pub struct Session {
    engine: Engine,
    /// The input events due at the next tick, in the order they came.
    inputs: Inputs,
    cdr: Encoded,
    /// Requests, replies and commands from the DDS thread.
    link: LoopEnd,
    /// The recorder (if any), the DDS thread, the live view (if any), in that order.
    sinks: Vec<Box<dyn Sink + Send>>,
    recorder: Option<Recorder>,
    summary: Summary,
    pub lateness: Histogram,
    window: Histogram,
    window_late: u64,
    late_ticks: u64,
    skipped: u64,
    /// `link.undecodable` as last handed to the engine.
    undecodable_seen: u64,
    warnings: Warnings,
    /// The vehicles as Simulation Interfaces entities (index = vehicle, spawns queued for the
    /// next tick included).
    entities: Vec<Entity>,
    /// The node's names: a spawned vehicle's topics.
    naming: Naming,
}

impl Session {
    pub fn new(
        config: &Config,
        link: LoopEnd,
        log: Option<FileLog>,
        stamp_offset_ns: u64,
        node_name: String,
        naming: Naming,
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
        let mut sinks: Vec<Box<dyn Sink + Send>> = Vec::new();
        let mut recorder = None;
        if let Some(mut log) = log {
            let urdf = crate::ros::urdf::description_cdr(config);
            log.push_cdr(Topic::RobotDescription, 0, engine.stamp(0), &urdf);
            let sink = McapSink::new(log, Self::flush(config), config.qos.clone());
            recorder = Some(Recorder {
                watch: sink.watch(),
                closed: sink.closed(),
            });
            sinks.push(Box::new(sink));
        }
        sinks.push(Box::new(DdsSink::of(&link)));
        let mut s = Session {
            engine,
            inputs: Inputs::default(),
            cdr: Encoded::default(),
            link,
            sinks,
            recorder,
            summary: Summary::default(),
            lateness: Histogram::default(),
            window: Histogram::default(),
            window_late: 0,
            late_ticks: 0,
            skipped: 0,
            undecodable_seen: 0,
            warnings: Warnings::default(),
            entities,
            naming,
        };
        s.emit(true, true, 0);
        s
    }

    /// When the recorder hands its batch over: in sim-time modes time waits for the recorder
    /// instead of losing messages.
    fn flush(config: &Config) -> Flush {
        let ticks = ((config.record.flush_interval / config.dt()).floor() as u64).max(1);
        match config.clock {
            ClockMode::Realtime => Flush::EveryNow { ticks },
            ClockMode::Lockstep | ClockMode::Fast => Flush::Every { ticks },
        }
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
        self.summary.failsafe_changes()
    }

    /// Serves what arrived from the service clients: what changes the world is queued as an
    /// input event of the next tick; returns what is the driver's to serve.
    pub fn handle_requests(&mut self) -> Vec<Control> {
        let mut controls = Vec::new();
        while let Ok(r) = self.link.requests.try_recv() {
            controls.extend(self.serve(r));
        }
        controls
    }

    fn serve(&mut self, r: Request) -> Option<Control> {
        match r {
            Request::Reset { token, vehicle } => {
                self.inputs.push(Input::Reset(vehicle));
                self.reply(Reply::Reset { token });
                None
            }
            Request::Step { token, ticks } => Some(Control::Step {
                token,
                ticks: ticks.into(),
                standard: false,
            }),
            Request::Parameters(changes) => {
                self.inputs.push(Input::Parameters(changes));
                None
            }
            Request::Sim { token, req } => {
                let (engine, pending) = (&self.engine, &self.inputs);
                match sim_service::answer(engine, pending, &self.entities, token, req) {
                    Answer::Now { resp, input } => {
                        self.inputs.events.extend(input);
                        self.reply(Reply::Sim {
                            token,
                            resp,
                            change: None,
                        });
                        None
                    }
                    Answer::Driver(c) => Some(c),
                    Answer::Spawn { name, initial } => {
                        self.spawn(token, name, initial);
                        None
                    }
                    Answer::Delete(v) => {
                        self.inputs.push(Input::Delete(v));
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

    /// Queues a vehicle's start (`SpawnEntity`) for the next tick: as an entity, in every sink
    /// (its channels, before the frame that holds it), then at the DDS thread (its endpoints,
    /// before it publishes the vehicle's first state), which answers the request.
    fn spawn(&mut self, token: u64, name: String, initial: RigidBody) {
        let v = self.entities.len();
        let topics = self.naming.vehicle(&name);
        let mut recorded = String::new();
        for sink in &mut self.sinks {
            if let Err(e) = sink.add_vehicle(&topics) {
                recorded = format!("; {e}");
            }
        }
        let p = initial.p;
        log::info!(
            "{name} spawned for tick {} at [{}, {}, {}], topics {}/...{recorded}",
            self.tick(),
            p.x,
            p.y,
            p.z,
            topics.pose.trim_end_matches("/pose"),
        );
        self.entities.push(Entity {
            name: name.clone(),
            radius: self.engine.spec().config.airframe.arm_length,
        });
        self.inputs.push(Input::Spawn {
            name: name.clone(),
            initial,
        });
        self.reply(Reply::Sim {
            token,
            resp: Box::new(SimResponse::Spawned {
                result: SimResult::ok(),
                entity_name: name,
            }),
            change: Some(VehicleEndpoints::Spawned {
                vehicle: v,
                topics: Box::new(topics),
            }),
        });
    }

    /// Every vehicle back at its initial state at the next tick.
    pub fn reset(&mut self) {
        self.inputs.push(Input::Reset(None));
    }

    /// Sends a reply to the DDS thread and wakes it.
    pub fn reply(&self, reply: Reply) {
        let _ = self.link.replies.send(reply);
        self.link.wake_dds();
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
        match self.link.requests.recv_timeout(timeout) {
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
        let link = &self.link;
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

    /// The commands that arrived (and the count of those that did not decode) since the last
    /// tick, after the events the requests queued.
    fn take_commands(&mut self) {
        let undecodable = self.link.undecodable.load(Ordering::Relaxed);
        let new = undecodable.saturating_sub(self.undecodable_seen);
        self.undecodable_seen = undecodable;
        if new > 0 {
            self.inputs.push(Input::Undecodable(new));
        }
        while let Some(c) = self.link.commands.pop() {
            self.inputs.push(Input::Command(c));
        }
    }

    /// Runs one tick: the input events due, the engine's step, outputs. `lateness_ns` is how
    /// late the tick started (realtime only); `publish` false steps and records without
    /// publishing.
    pub fn step(&mut self, lateness_ns: Option<u64>, publish: bool) {
        self.take_commands();
        let before = self.engine.tick_index();
        let period = self.engine.period_ns();
        let stepped = matches!(self.engine.tick(&self.inputs), Tick::Stepped(_));
        let rejected = self.engine.counters().rejected;
        let named = self.engine.spec().config.fleet.named();
        for ev in self.engine.output().events {
            self.warnings
                .event(ev, before, period, rejected, &self.entities, named);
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
        self.emit(stepped, publish, before);
        self.inputs.clear();
    }

    /// The loop's own figures for /diagnostics (the sinks add theirs: [`with_sinks`]).
    fn loop_health(&self) -> Health<'static> {
        let w = self.window.percentiles();
        Health {
            lateness_p50_ns: w.p50_ns,
            lateness_p99_ns: w.p99_ns,
            lateness_max_ns: w.max_ns,
            late_window: self.window_late,
            late_session: self.late_ticks,
            lateness_p99_session_ns: self.lateness.percentiles().p99_ns,
            skipped: self.skipped,
            ..Health::default()
        }
    }

    /// /diagnostics when due (or at a halt), then the tick's frame, with the input events it
    /// took at boundary `inputs_tick`, to the summary and the sinks.
    fn emit(&mut self, stepped: bool, publish: bool, inputs_tick: u64) {
        if !stepped || self.engine.output().diagnostics_due {
            let health = with_sinks(&self.sinks, self.loop_health());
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
            inputs: &self.inputs,
            inputs_tick,
            inputs_at: self.engine.stamp(inputs_tick),
            cdr: &self.cdr,
        };
        self.summary.frame(&frame);
        for s in &mut self.sinks {
            s.frame(&frame);
        }
    }

    /// Feeds the live view from now on.
    #[cfg(feature = "live")]
    pub fn set_live(&mut self, live: Option<crate::live::LiveSink>) {
        self.sinks
            .extend(live.map(|l| Box::new(l) as Box<dyn Sink + Send>));
    }

    /// For other threads: whether and why the recorder failed.
    pub fn recorder_watch(&self) -> Option<RecorderWatch> {
        self.recorder.as_ref().map(|r| r.watch.clone())
    }

    pub fn session_lateness(&self) -> Percentiles {
        self.lateness.percentiles()
    }

    pub fn publish_dropped(&self) -> u64 {
        self.link.outgoing.dropped()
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
            recorder_dropped: with_sinks(&self.sinks, Health::default()).recorder.dropped,
        }
    }

    /// The closing statistics (`quadsim.stats`): a summary for `quadsim info`.
    fn stats(&self) -> std::collections::BTreeMap<String, String> {
        let p = self.lateness.percentiles();
        let c = self.counters();
        let e = &self.engine;
        let mut stats = std::collections::BTreeMap::from([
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
            ("recorder_dropped".into(), c.recorder_dropped.to_string()),
            ("non_finite".into(), c.non_finite.to_string()),
            ("resets".into(), c.resets.to_string()),
            (
                "halted_at".into(),
                e.halted_at().map_or(String::new(), |t| t.to_string()),
            ),
        ]);
        stats.extend(self.summary.stats());
        stats
    }

    /// Ends the session: closes every sink with the closing statistics (the recording is
    /// finished with them).
    pub fn finish(mut self) -> (Counters, Option<Result<RecordStats, RecordError>>) {
        let c = self.counters();
        let stats = self.stats();
        for s in &mut self.sinks {
            s.close(&stats);
        }
        let rec = self
            .recorder
            .and_then(|r| r.closed.lock().ok().and_then(|mut x| x.take()));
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
        let mut s = Session::new(
            &Config::default(),
            loop_end,
            None,
            0,
            "quadsim".into(),
            Naming::plain("/"),
        );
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
