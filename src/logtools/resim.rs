//! `quadsim resim FILE`: re-runs the simulation a recording came from (its recorded config,
//! initial state and seed, then its input stream: the commands of each vehicle's `cmd` topic
//! and the events of `input_events` — resets, teleports, spawns, deletions, parameter changes —
//! each at the tick it took effect, in recording order) and compares the state streams message
//! by message. Same code, same inputs: the CDR bytes must be identical; the first difference is
//! reported by tick, field and both values. A recording cut short (salvaged after a SIGKILL)
//! holds its inputs up to where it ends, so it re-simulates as far as it goes. Recordings made
//! before the input stream kept their resets, teleports, spawns and deletions in the closing
//! `quadsim.stats` record and their parameter changes on `/parameter_events`: those are read
//! from there ([`super::legacy`]).
//!
//! A command's tick is its log time: both recorders log each command at the tick it was applied
//! (`stamp_offset_ns` + tick · period; the offset is 0 for `sim`), whatever its header stamp
//! says (the sender's stamp in a `run` recording, the scenario's `t` in a `sim` one). A `sim`
//! recording also holds its scenario: its commands are checked against the scenario's, as
//! `quadsim sim` records them, and the first that differs is reported by tick and field.

use std::collections::BTreeMap;
use std::io::{Cursor, Read, Seek};

use mcap::records::{Metadata, Record};

use super::legacy;
use super::rerun::Rerun;
use crate::command::Mode;
use crate::config::Config;
use crate::engine::{EngineSpec, VehicleSpec};
use crate::record::{RecordError, Recording};
use crate::ros::inputs;
use crate::ros::msgs::{self, from_cdr, to_cdr, Imu, Odometry, PoseStamped, TwistStamped};
use crate::ros::remap::Remaps;
use crate::ros::topics::{default_namespace, find, Naming, Topic, Topics};
use crate::runtime::offline;
use crate::scenario::Scenario;
use crate::sink::Collected;
use crate::time::SimTime;

#[derive(Debug, thiserror::Error)]
pub enum ResimError {
    #[error("not a quadsim recording: {0}")]
    NotQuadsim(String),
    #[error("the recorded config does not load: {0}")]
    Config(String),
    #[error("{0}")]
    Record(#[from] RecordError),
}

/// The first place where the re-simulation differs from the recording.
#[derive(Clone, Debug, PartialEq)]
pub struct Divergence {
    pub tick: u64,
    pub topic: String,
    pub field: String,
    pub recorded: String,
    pub resimulated: String,
}

/// The first recorded command that differs from its scenario's (`sim` recordings).
#[derive(Clone, Debug, PartialEq)]
pub struct CommandDivergence {
    /// The tick it took effect at.
    pub tick: u64,
    /// Its place among the recorded commands, from 1.
    pub number: usize,
    pub topic: String,
    pub field: String,
    pub recorded: String,
    pub scenario: String,
}

/// The result of a re-simulation.
#[derive(Clone, Debug, PartialEq)]
pub struct ResimReport {
    pub mode: String,
    pub ticks: u64,
    /// State messages identical before the first divergence (all of them without one).
    pub messages: u64,
    /// Recorded commands that the re-simulation applied.
    pub commands: u64,
    /// The first command that disagrees with the recording's scenario.
    pub command_divergence: Option<CommandDivergence>,
    /// The first state message that differs from the re-simulation's.
    pub divergence: Option<Divergence>,
}

impl ResimReport {
    /// Whether the recording disagrees with its re-simulation or with its scenario.
    pub fn diverged(&self) -> bool {
        self.divergence.is_some() || self.command_divergence.is_some()
    }
}

/// The fields of a state message, flattened, with their values as `{:?}` prints them (shortest
/// round trip: two floats print alike only if equal, 0.0 and -0.0 apart), for naming a
/// divergence.
fn fields(topic: Topic, data: &[u8]) -> Vec<(String, String)> {
    fn push(out: &mut Vec<(String, String)>, name: &str, xs: &[f64]) {
        for (i, x) in xs.iter().enumerate() {
            out.push((format!("{name}[{i}]"), format!("{x:?}")));
        }
    }
    let mut out = Vec::new();
    let stamp = |h: &msgs::Header| h.stamp.nanos() as f64;
    match topic {
        Topic::Pose => {
            if let Ok(m) = from_cdr::<PoseStamped>(data) {
                let (p, q) = (m.pose.position, m.pose.orientation);
                push(&mut out, "header.stamp", &[stamp(&m.header)]);
                push(&mut out, "pose.position", &[p.x, p.y, p.z]);
                push(&mut out, "pose.orientation", &[q.x, q.y, q.z, q.w]);
            }
        }
        Topic::Twist => {
            if let Ok(m) = from_cdr::<TwistStamped>(data) {
                let (l, a) = (m.twist.linear, m.twist.angular);
                push(&mut out, "header.stamp", &[stamp(&m.header)]);
                push(&mut out, "twist.linear", &[l.x, l.y, l.z]);
                push(&mut out, "twist.angular", &[a.x, a.y, a.z]);
            }
        }
        Topic::Odom => {
            if let Ok(m) = from_cdr::<Odometry>(data) {
                let (p, q) = (m.pose.pose.position, m.pose.pose.orientation);
                let (l, a) = (m.twist.twist.linear, m.twist.twist.angular);
                push(&mut out, "header.stamp", &[stamp(&m.header)]);
                push(&mut out, "pose.pose.position", &[p.x, p.y, p.z]);
                push(&mut out, "pose.pose.orientation", &[q.x, q.y, q.z, q.w]);
                push(&mut out, "twist.twist.linear", &[l.x, l.y, l.z]);
                push(&mut out, "twist.twist.angular", &[a.x, a.y, a.z]);
            }
        }
        _ => {
            if let Ok(m) = from_cdr::<Imu>(data) {
                let (q, w, a) = (m.orientation, m.angular_velocity, m.linear_acceleration);
                push(&mut out, "header.stamp", &[stamp(&m.header)]);
                push(&mut out, "orientation", &[q.x, q.y, q.z, q.w]);
                push(&mut out, "angular_velocity", &[w.x, w.y, w.z]);
                push(&mut out, "linear_acceleration", &[a.x, a.y, a.z]);
            }
        }
    }
    out
}

/// The fields of a command message (none when it does not decode).
fn command_fields(data: &[u8]) -> Vec<(String, String)> {
    let Ok(c) = from_cdr::<msgs::Command>(data) else {
        return Vec::new();
    };
    let mut out = vec![
        (
            "header.stamp".to_string(),
            c.header.stamp.nanos().to_string(),
        ),
        (
            "header.frame_id".to_string(),
            format!("{:?}", c.header.frame_id),
        ),
        ("mode".to_string(), c.mode.to_string()),
    ];
    out.extend((0..4).map(|i| (format!("u[{i}]"), format!("{:?}", c.u[i]))));
    out
}

/// A command in one line: `mode M, u [..]`, or its size when it does not decode.
fn describe_command(data: &[u8]) -> String {
    match from_cdr::<msgs::Command>(data) {
        Ok(c) => format!("mode {}, u {:?}", c.mode, c.u),
        Err(_) => format!("{} bytes", data.len()),
    }
}

/// The first field whose values differ, as (field, a's value, b's value); the messages' sizes
/// when no decoded field does (a message that does not decode, or differs elsewhere).
fn first_difference(
    fa: &[(String, String)],
    fb: &[(String, String)],
    a: &[u8],
    b: &[u8],
) -> (String, String, String) {
    fa.iter()
        .zip(fb)
        .find(|(x, y)| x.1 != y.1)
        .map(|(x, y)| (x.0.clone(), x.1.clone(), y.1.clone()))
        .unwrap_or_else(|| {
            (
                "(message bytes)".into(),
                format!("{} bytes", a.len()),
                format!("{} bytes", b.len()),
            )
        })
}

/// The positional comparison of the recorded state stream with the re-run's, one pair at a
/// time, up to the first difference.
struct Comparison<'a> {
    /// Each vehicle's.
    topics: &'a [Topics],
    compared: u64,
    divergence: Option<Divergence>,
}

impl Comparison<'_> {
    /// Compares the next recorded message `a` with the re-run's `b` (`None`: it has no more).
    fn check(&mut self, a: &Collected, b: Option<&Collected>, tick_of: impl Fn(u64) -> u64) {
        if self.divergence.is_some() {
            return;
        }
        let name = |m: &Collected| {
            self.topics
                .get(m.1)
                .map_or_else(|| format!("vehicle {}", m.1), |t| t.name(m.0).to_string())
        };
        let Some(b) = b else {
            self.divergence = Some(Divergence {
                tick: tick_of(a.2),
                topic: name(a),
                field: "(message)".into(),
                recorded: "present".into(),
                resimulated: "missing".into(),
            });
            return;
        };
        if a == b {
            self.compared += 1;
            return;
        }
        let (field, ra, rb) = if (a.0, a.1) != (b.0, b.1) {
            ("(topic)".into(), name(a), name(b))
        } else {
            first_difference(&fields(a.0, &a.3), &fields(b.0, &b.3), &a.3, &b.3)
        };
        self.divergence = Some(Divergence {
            tick: tick_of(a.2.min(b.2)),
            topic: name(a),
            field,
            recorded: ra,
            resimulated: rb,
        });
    }
}

/// The first of the `recorded` commands that differs from the `scenario`'s (both (log_time,
/// data), in order), by position: its log time (so its tick), then its fields.
fn compare_commands(
    recorded: &[(u64, Vec<u8>)],
    scenario: &[(u64, Vec<u8>)],
    topic: &str,
    tick_of: impl Fn(u64) -> u64,
) -> Option<CommandDivergence> {
    (0..recorded.len().max(scenario.len())).find_map(|i| {
        let (tick, (field, ra, rb)) = match (recorded.get(i), scenario.get(i)) {
            (Some(a), Some(b)) if a == b => return None,
            (Some(a), Some(b)) if a.0 != b.0 => (
                tick_of(a.0.min(b.0)),
                (
                    "log_time".into(),
                    format!("{} ns (tick {})", a.0, tick_of(a.0)),
                    format!("{} ns (tick {})", b.0, tick_of(b.0)),
                ),
            ),
            (Some(a), Some(b)) => (
                tick_of(a.0),
                first_difference(&command_fields(&a.1), &command_fields(&b.1), &a.1, &b.1),
            ),
            (Some(a), None) => (
                tick_of(a.0),
                ("(command)".into(), describe_command(&a.1), "none".into()),
            ),
            (None, Some(b)) => (
                tick_of(b.0),
                ("(command)".into(), "none".into(), describe_command(&b.1)),
            ),
            (None, None) => unreachable!("i < the longer length"),
        };
        Some(CommandDivergence {
            tick,
            number: i + 1,
            topic: topic.to_string(),
            field,
            recorded: ra,
            scenario: rb,
        })
    })
}

/// The commands `quadsim sim` records of `scenario` in ticks `0 .. max(total, 1)` for each
/// vehicle of `names`: (log time, CDR), each at the tick it takes effect.
fn scenario_commands(
    scenario: &Scenario,
    names: &[String],
    period: u64,
    total: u64,
) -> Vec<Vec<(u64, Vec<u8>)>> {
    let mut out = vec![Vec::new(); names.len()];
    for tc in &scenario.commands {
        if tc.t.ceil_tick(period) >= total.max(1) {
            continue;
        }
        for c in offline::vehicle_commands(tc, names) {
            let mut cdr = Vec::new();
            to_cdr(&c.msg, &mut cdr);
            out[c.vehicle].push((tc.t.ceil_tick(period) * period, cdr));
        }
    }
    out
}

fn last<'a>(metadata: &'a [Metadata], name: &str) -> Option<&'a BTreeMap<String, String>> {
    metadata
        .iter()
        .rev()
        .find(|m| m.name == name)
        .map(|m| &m.metadata)
}

fn meta<'a>(meta: &'a BTreeMap<String, String>, key: &str) -> Result<&'a str, ResimError> {
    meta.get(key)
        .map(String::as_str)
        .ok_or_else(|| ResimError::NotQuadsim(format!("metadata `quadsim` lacks `{key}`")))
}

/// Re-simulates the recording in `bytes` and compares.
pub fn resim(bytes: &[u8]) -> Result<ResimReport, ResimError> {
    resim_from(Cursor::new(bytes))
}

/// What a recording's start says about its run: the config, the mode, the topics, the clock.
struct Setup {
    config: Config,
    mode: String,
    /// The node's namespace (its vehicles' topics are under it) and remaps.
    naming: Naming,
    period: u64,
    /// `stamp_offset_ns`: tick 0's stamp.
    offset: u64,
    /// A `sim` recording's scenario.
    scenario: Option<Scenario>,
    /// `quadsim.stats`, for a recording made before the input stream.
    stats: BTreeMap<String, String>,
}

impl Setup {
    fn read<R: Read + Seek>(rec: &mut Recording<R>) -> Result<Self, ResimError> {
        let metadata = rec
            .metadata()
            .map_err(|e| ResimError::NotQuadsim(format!("its metadata does not read: {e}")))?;
        let Some(quadsim) = last(&metadata, "quadsim") else {
            // Say where reading stopped, if it did.
            let damage = rec.records().ok().and_then(|mut r| r.find_map(Result::err));
            return Err(ResimError::NotQuadsim(match damage {
                None => "no `quadsim` metadata record".into(),
                Some(e) => format!("no `quadsim` metadata record before the damage ({e})"),
            }));
        };
        let config = Config::from_yaml(meta(quadsim, "config")?)
            .map_err(|e| ResimError::Config(e.to_string()))?;
        // Topic names: from the node name in the metadata (`/<ns>/<name>`), else the default.
        let ns = quadsim
            .get("node")
            .and_then(|n| n.rsplit_once('/').map(|(ns, _)| ns.to_string()))
            .unwrap_or_else(|| default_namespace(&config).to_string());
        let remaps = match quadsim.get("remaps") {
            None => Default::default(),
            Some(s) => Remaps::from_lines(s).ok_or_else(|| {
                ResimError::NotQuadsim(format!(
                    "metadata `quadsim` has remaps = {s:?}, not lines of from:=to"
                ))
            })?,
        };
        let offset: u64 = match quadsim.get("stamp_offset_ns") {
            None => 0,
            Some(s) => s.parse().map_err(|_| {
                ResimError::NotQuadsim(format!(
                    "metadata `quadsim` has stamp_offset_ns = {s:?}, not a number of nanoseconds"
                ))
            })?,
        };
        let mode = meta(quadsim, "mode")?.to_string();
        let scenario = match mode.as_str() {
            "sim" => Some(
                Scenario::from_yaml(meta(quadsim, "scenario")?)
                    .map_err(|e| ResimError::Config(e.to_string()))?,
            ),
            _ => None,
        };
        Ok(Setup {
            period: config.period_ns(),
            stats: last(&metadata, "quadsim.stats")
                .cloned()
                .unwrap_or_default(),
            config,
            mode,
            naming: Naming {
                namespace: ns,
                remaps,
            },
            offset,
            scenario,
        })
    }

    fn tick_of(&self, t: u64) -> u64 {
        t.saturating_sub(self.offset) / self.period
    }

    /// The engine the run started with, fed nothing yet.
    fn rerun(&self) -> Rerun {
        match &self.scenario {
            // The inputs are the recorded commands, not the scenario's; the initial state is
            // the scenario's (offline runs start there).
            Some(scenario) => {
                let (spec, vehicles) = offline::engine_spec(&self.config, scenario);
                let ticks = scenario.duration.ceil_tick(self.period);
                Rerun::new(spec, vehicles, ticks, true, true)
            }
            None => {
                let spec = EngineSpec::node(&self.config, self.offset, "");
                let vehicles = VehicleSpec::fleet(&self.config);
                Rerun::new(spec, vehicles, u64::MAX, false, false)
            }
        }
    }
}

/// What a recorded channel carries, for the re-simulation.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Carries {
    /// A vehicle's state topic or commands, or `/parameter_events`.
    Topic(usize, Topic),
    /// The input stream.
    Inputs,
}

/// One pass over the recording: its inputs into the re-run, its state compared with the
/// re-run's.
struct Pass<'a> {
    setup: &'a Setup,
    rerun: Rerun,
    /// Each vehicle's topics (spawned ones added as their channels appear).
    topics: Vec<Topics>,
    channels: BTreeMap<u16, Carries>,
    /// Whether the recording has an input stream (else: its `quadsim.stats` inputs).
    stream: bool,
    started: bool,
    /// (log_time, data) of a `sim` recording's commands, per vehicle.
    sim_commands: Vec<Vec<(u64, Vec<u8>)>>,
    states: u64,
    last_tick: u64,
    compared: u64,
    divergence: Option<Divergence>,
}

impl Pass<'_> {
    /// The vehicle and topic a channel named `name` carries: one of the known vehicles', or a
    /// vehicle spawned during the run (`<ns>/<name>/<topic>`), which takes the next index.
    fn carries(&mut self, name: &str) -> Option<(usize, Topic)> {
        if let Some(t) = find(&self.topics, name) {
            return Some(t);
        }
        let (head, _) = name.rsplit_once('/')?;
        let vehicle = head.rsplit('/').next().filter(|v| !v.is_empty())?;
        let spawned = self.setup.naming.vehicle(vehicle);
        let topic = spawned.topic(name)?;
        matches!(
            topic,
            Topic::Pose | Topic::Twist | Topic::Odom | Topic::Imu | Topic::Cmd
        )
        .then(|| {
            self.topics.push(spawned);
            self.sim_commands.push(Vec::new());
            (self.topics.len() - 1, topic)
        })
    }

    fn channel(&mut self, id: u16, name: &str) {
        let stream = self.topics.first().map(|t| t.input_events.as_str());
        if stream == Some(name) {
            self.stream = true;
            self.channels.insert(id, Carries::Inputs);
            return;
        }
        let input = |t: &Topic| matches!(t, Topic::Cmd | Topic::ParameterEvents);
        if let Some(t) = self.carries(name) {
            if input(&t.1) || Topic::STATE.contains(&t.1) {
                self.channels.insert(id, Carries::Topic(t.0, t.1));
            }
        }
    }

    /// Before the first message: a recording without an input stream has its inputs in
    /// `quadsim.stats`.
    fn start(&mut self) -> Result<(), ResimError> {
        if !self.started && !self.stream && self.setup.scenario.is_none() {
            let old = legacy::inputs(&self.setup.stats)
                .map_err(|e| ResimError::NotQuadsim(e.to_string()))?;
            self.rerun.before_stream(old);
        }
        self.started = true;
        Ok(())
    }

    fn message(&mut self, channel: u16, log_time: u64, data: Vec<u8>) -> Result<(), ResimError> {
        self.start()?;
        let tick = self.setup.tick_of(log_time);
        match self.channels.get(&channel).copied() {
            Some(Carries::Inputs) => match from_cdr::<msgs::InputEvent>(&data)
                .map_err(|e| e.to_string())
                .and_then(|e| inputs::decode(&e).map_err(|e| e.to_string()))
            {
                Ok((tick, input)) => self.rerun.input(tick, input),
                Err(e) => {
                    return Err(ResimError::NotQuadsim(format!(
                        "an input event at tick {tick} does not read: {e}"
                    )))
                }
            },
            Some(Carries::Topic(v, Topic::Cmd)) => {
                self.rerun.command(tick, v, &data);
                if self.setup.scenario.is_some() {
                    self.sim_commands[v].push((log_time, data));
                }
            }
            Some(Carries::Topic(_, Topic::ParameterEvents)) if !self.stream => {
                self.rerun.parameter_event(tick, &data);
            }
            Some(Carries::Topic(v, t)) if Topic::STATE.contains(&t) => {
                self.states += 1;
                self.last_tick = self.last_tick.max(tick);
                if self.divergence.is_none() {
                    let b = self.rerun.next_message();
                    let mut cmp = Comparison {
                        topics: &self.topics,
                        compared: self.compared,
                        divergence: None,
                    };
                    cmp.check(&(t, v, log_time, data), b.as_ref(), |t| {
                        self.setup.tick_of(t)
                    });
                    (self.compared, self.divergence) = (cmp.compared, cmp.divergence);
                }
            }
            _ => {}
        }
        Ok(())
    }

    /// A `sim` recording's commands against its scenario's: the first that differs, and the
    /// count applied.
    fn scenario_check(&mut self, scenario: &Scenario) -> (u64, Option<CommandDivergence>) {
        let (config, period) = (&self.setup.config, self.setup.period);
        // The offline runner applies (and logs) commands in ticks 0 .. max(ticks, 1): later
        // ones, in a recording cut short, could change nothing.
        // The ticks the state messages cover (each topic at its `publish.rate_hz` cadence).
        let every = EngineSpec::offline(config).state_every;
        let per_tick: f64 = every.iter().map(|&n| 1.0 / n as f64).sum::<f64>();
        let per_vehicle = (self.states / self.topics.len() as u64).saturating_sub(4) as f64;
        let end_tick = self.last_tick.min((per_vehicle / per_tick).ceil() as u64);
        let ticks = (scenario.duration.min(SimTime::from_tick(end_tick, period))).ceil_tick(period);
        let names = offline::vehicle_names(config);
        let expected = scenario_commands(scenario, &names, period, ticks);
        let mut applied = 0;
        let mut divergence: Option<CommandDivergence> = None;
        let tick_of = |t| self.setup.tick_of(t);
        for ((recorded, expected), t) in self
            .sim_commands
            .iter_mut()
            .zip(&expected)
            .zip(&self.topics)
        {
            recorded.retain(|c| tick_of(c.0) < ticks.max(1));
            let d = compare_commands(recorded, expected, &t.cmd, tick_of);
            // The earliest divergence of any vehicle.
            divergence = match (divergence, d) {
                (Some(a), Some(b)) if b.tick < a.tick => Some(b),
                (a, b) => a.or(b),
            };
            applied += recorded
                .iter()
                .filter(|(_, d)| {
                    from_cdr::<msgs::Command>(d).is_ok_and(|c| Mode::from_wire(c.mode).is_some())
                })
                .count() as u64;
        }
        (applied, divergence)
    }
}

/// Re-simulates the recording read from `file` and compares, streaming: the recorded messages
/// are read once, in file order, each input handed to the re-run as it comes and each state
/// message compared with the re-run's as the engine makes it; only a `sim` recording's commands
/// (its scenario's, a handful) are kept.
pub fn resim_from<R: Read + Seek>(file: R) -> Result<ResimReport, ResimError> {
    let mut rec = Recording::open(file)
        .map_err(|e| ResimError::NotQuadsim(format!("not a readable MCAP: {e}")))?;
    let setup = Setup::read(&mut rec)?;
    let topics = setup.naming.fleet(&setup.config);
    let mut pass = Pass {
        rerun: setup.rerun(),
        sim_commands: vec![Vec::new(); topics.len()],
        topics,
        setup: &setup,
        channels: BTreeMap::new(),
        stream: false,
        started: false,
        states: 0,
        last_tick: 0,
        compared: 0,
        divergence: None,
    };
    let records = rec
        .records()
        .map_err(|e| ResimError::NotQuadsim(format!("not a readable MCAP: {e}")))?;
    for r in records {
        match r {
            Ok(Record::Channel(c)) => pass.channel(c.id, &c.topic),
            Ok(Record::Message { header, data }) => {
                pass.message(header.channel_id, header.log_time, data.into_owned())?
            }
            Ok(Record::DataEnd(_)) => break,
            // A damaged tail ends the recording there, as for a file cut short.
            Err(_) => break,
            Ok(_) => {}
        }
    }
    pass.start()?;
    let (commands, command_divergence) = match &setup.scenario {
        Some(scenario) => pass.scenario_check(scenario),
        None => (pass.rerun.applied, None),
    };
    Ok(ResimReport {
        mode: setup.mode.clone(),
        ticks: pass.last_tick,
        messages: pass.compared,
        commands,
        command_divergence,
        divergence: pass.divergence,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cdr<T: serde::Serialize>(m: &T) -> Vec<u8> {
        let mut buf = Vec::new();
        to_cdr(m, &mut buf);
        buf
    }

    /// `quadsim sim` of scenario `text` under `config`: (ticks run, the recording).
    fn record_offline(config: &Config, text: &str) -> (u64, Vec<u8>) {
        let scenario = Scenario::from_yaml(text).unwrap();
        let (summary, out) = offline::run(
            config,
            &scenario,
            text,
            &offline::SimNames::default_for(config),
            Some(Cursor::new(Vec::new())),
            |_, _| {},
        )
        .unwrap();
        (summary.ticks, out.unwrap().into_inner())
    }

    fn offline_recording() -> Vec<u8> {
        let text = "duration: 2.0\ninitial_state: {position: [0, 0, 2]}\ncommands:\n\
                    - {t: 0.0, mode: rates, u: [9.81, 0, 0, 0]}\n\
                    - {t: 0.5, mode: rates, u: [10.5, 0.3, -0.2, 0.5]}\n";
        record_offline(&Config::default(), text).1
    }

    #[test]
    fn an_offline_run_resimulates_bit_for_bit() {
        let r = resim(&offline_recording()).unwrap();
        assert_eq!(r.mode, "sim");
        assert_eq!(r.ticks, 2000);
        assert_eq!((r.messages, r.commands), (4 * 2001, 2));
        assert_eq!((r.command_divergence, r.divergence), (None, None));
    }

    #[test]
    fn a_fleet_flies_offline_each_vehicle_its_own_commands_and_resimulates_bit_for_bit() {
        let config =
            Config::from_yaml("quadsim:\n  ros__parameters:\n    fleet: {count: 3}\n").unwrap();
        let text = "duration: 1.0\ninitial_state: {position: [0, 0, 2]}\ncommands:\n\
                    - {t: 0.0, mode: rates, u: [9.81, 0, 0, 0]}\n\
                    - {t: 0.2, mode: rates, u: [14, 0, 0, 0], vehicle: quad1}\n\
                    - {t: 0.2, mode: rates, u: [9.81, 0, 0, 1], vehicle: quad2}\n";
        let (ticks, bytes) = record_offline(&config, text);
        assert_eq!(ticks, 1000);
        let r = resim(&bytes).unwrap();
        assert_eq!((r.command_divergence, r.divergence), (None, None));
        assert_eq!((r.messages, r.commands), (3 * 4 * 1001, 5));
        // The last pose of each: quad1 climbed, quad2 turned, quad0 hovered where it was.
        let mut rec = Recording::open(Cursor::new(&bytes[..])).unwrap();
        let channels = rec.channels().unwrap();
        let mut last = BTreeMap::new();
        for m in rec.messages().unwrap().map(Result::unwrap) {
            let topic = &channels[&m.header.channel_id].topic;
            if topic.ends_with("/pose") {
                last.insert(topic.clone(), from_cdr::<PoseStamped>(&m.data).unwrap());
            }
        }
        let p = |v: &str| &last[&format!("/{v}/pose")].pose;
        assert!(
            (p("quad0").position.z - 2.0).abs() < 1e-3,
            "{:?}",
            p("quad0")
        );
        assert!(p("quad1").position.z > 2.5, "{:?}", p("quad1"));
        assert!((p("quad2").position.z - 2.0).abs() < 1e-3);
        assert!(p("quad2").orientation.z > 0.2 && p("quad0").orientation.z.abs() < 1e-9);
        assert_eq!(
            p("quad0").position.x,
            -1.0,
            "the 2 x 2 grid around the start"
        );
        assert_eq!(p("quad1").position.x, 1.0);
        // A vehicle the fleet does not have is refused by name.
        let bad = Scenario::from_yaml(&text.replace("quad2", "quad9")).unwrap();
        let e = bad
            .check_vehicles(&offline::vehicle_names(&config))
            .unwrap_err();
        assert!(e.to_string().contains("commands[2].vehicle"), "{e}");
    }

    /// A `run` recording: `quadsim` metadata (default config) with `extra`, poses at `times`.
    fn run_recording(times: &[u64], extra: &[(&str, &str)], stats: &[(&str, &str)]) -> Vec<u8> {
        use crate::record::Recorder;
        use crate::ros::{qos::Qos, schema};
        let map = |kv: &[(&str, &str)]| {
            kv.iter()
                .map(|(k, v)| (k.to_string(), v.to_string()))
                .collect()
        };
        let yaml = Config::default().to_yaml();
        let mut meta = vec![("mode", "run"), ("config", yaml.as_str())];
        meta.extend_from_slice(extra);
        let mut rec = Recorder::new(Cursor::new(Vec::new())).unwrap();
        let ch = rec
            .add_topic("/quad/pose", &schema::POSE_STAMPED, &Qos::STATE)
            .unwrap();
        rec.metadata("quadsim", map(&meta)).unwrap();
        for &t in times {
            rec.write(
                ch,
                crate::time::Stamp::from_nanos(t),
                &PoseStamped::default(),
            )
            .unwrap();
        }
        rec.metadata("quadsim.stats", map(stats)).unwrap();
        rec.finish().unwrap().0.into_inner()
    }

    #[test]
    fn a_log_time_far_ahead_does_not_resimulate_up_to_it() {
        // Two poses, the second stamped 10⁶ s in: `last_tick` is 10⁹. Re-simulating up to it
        // took hours and gigabytes; the positional comparison needs one tick.
        let bytes = run_recording(&[0, 1_000_000_000_000_000], &[], &[]);
        let r = resim(&bytes).unwrap();
        assert_eq!((r.mode.as_str(), r.ticks), ("run", 1_000_000_000));
        let d = r.divergence.expect("the recording is no real run");
        assert_eq!(d.topic, "/quad/pose");
    }

    #[test]
    fn a_session_that_stops_on_a_non_finite_state_ends_the_resim_there() {
        // Drag on a 1e-300 kg vehicle overflows on the first step; with `on_non_finite: stop`
        // the session never advances, so resim must not wait for it to reach the last tick.
        let config = Config::from_yaml(
            "quadsim:\n  ros__parameters:\n    airframe: {mass: 1.0e-300}\n    \
             on_non_finite: stop\n    initial_state: {velocity: [1, 0, 0]}\n",
        )
        .unwrap()
        .to_yaml();
        let times: Vec<u64> = (0..=10).map(|k| k * 1_000_000).collect();
        let bytes = run_recording(&times, &[("config", config.as_str())], &[]);
        let r = resim(&bytes).unwrap();
        assert_eq!(r.ticks, 10);
        assert!(
            r.divergence.is_some(),
            "a recording past the stop cannot match"
        );
    }

    #[test]
    fn malformed_session_metadata_is_named() {
        let bytes = run_recording(&[0], &[("stamp_offset_ns", "-1")], &[]);
        let e = resim(&bytes).unwrap_err().to_string();
        assert!(e.contains("stamp_offset_ns = \"-1\""), "{e}");
        let bytes = run_recording(&[0], &[], &[("reset_ticks", "3,x")]);
        let e = resim(&bytes).unwrap_err().to_string();
        assert!(e.contains("reset_ticks = \"3,x\""), "{e}");
        let bytes = run_recording(&[0, 1_000_000], &[], &[("reset_ticks", "")]);
        assert!(resim(&bytes).is_ok());
    }

    #[test]
    fn an_altered_recording_is_caught_at_the_right_tick() {
        let bytes = offline_recording();
        let topics = Topics::default();
        let mut rec = Recording::open(Cursor::new(&bytes[..])).unwrap();
        let channels = rec.channels().unwrap();
        let original: Vec<Collected> = rec
            .messages()
            .unwrap()
            .map(Result::unwrap)
            .filter_map(|m| {
                let t = topics.topic(&channels[&m.header.channel_id].topic)?;
                Topic::STATE
                    .contains(&t)
                    .then_some((t, 0, m.header.log_time, m.data))
            })
            .collect();
        // One pose changed at tick 1234, by one part in 10¹².
        let mut altered = original.clone();
        let at = altered
            .iter()
            .position(|s| s.0 == Topic::Pose && s.2 == 1_234_000_000)
            .unwrap();
        let mut pose: PoseStamped = from_cdr(&altered[at].3).unwrap();
        let was = pose.pose.position.z;
        pose.pose.position.z *= 1.0 + 1e-12;
        altered[at].3 = cdr(&pose);
        let mut cmp = Comparison {
            topics: std::slice::from_ref(&topics),
            compared: 0,
            divergence: None,
        };
        for (a, b) in altered.iter().zip(&original) {
            cmp.check(a, Some(b), |t| t / 1_000_000);
        }
        let (n, d) = (cmp.compared, cmp.divergence.expect("caught"));
        assert_eq!(d.tick, 1234);
        assert_eq!(d.topic, "/quad/pose");
        assert_eq!(d.field, "pose.position[2]");
        assert_eq!(d.resimulated, format!("{was:?}"));
        assert_eq!(n, at as u64);
    }
}
