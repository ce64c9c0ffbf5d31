//! `quadsim sim`: fly a scenario as fast as possible and record what the node would publish.
//!
//! Tick `k` is at `k · period`. The state at tick 0 is published first; then each tick applies the
//! commands due by then (zero-order hold), steps once, and publishes the state at tick `k + 1`.
//! A scenario whose first command is at t = 0 starts with the motors already turning at it.
//! A fleet (`fleet` in the config) flies the same way: a command without `vehicle` goes to
//! every vehicle, in index order.

use std::collections::BTreeMap;
use std::io::{Seek, Write};

use crate::command::Command;
use crate::config::Config;
use crate::engine::{Engine, EngineSpec, Input, Inputs, Tick, VehicleCommand, VehicleSpec};
use crate::record::{Extras, Flush, McapSink, RecordError, RecordStats, SessionLog};
use crate::ros::encoded::Encoded;
use crate::ros::msgs::{self, Header};
use crate::ros::topics::{absolute_namespace, default_namespace, fully_qualified, Naming, Topics};
use crate::scenario::Scenario;
use crate::sim::Outputs;
use crate::sink::record_tick;
use crate::time::{SimTime, Stamp};

/// What an offline run did.
#[derive(Clone, Debug)]
pub struct RunSummary {
    /// Steps taken.
    pub ticks: u64,
    pub sim_time: SimTime,
    /// The outputs of the last tick.
    pub last: Outputs,
    /// Ticks on which some motor was saturated.
    pub saturated_ticks: u64,
    /// Steps that produced a non-finite state (never recorded; see `on_non_finite`).
    pub non_finite: u64,
    /// The tick a non-finite state stopped the run at (`on_non_finite: stop`).
    pub stopped_at: Option<u64>,
    pub record: Option<RecordStats>,
}

/// Ticks per batch handed to the recorder thread.
const BATCH_TICKS: usize = 250;

/// What an offline run is called in its recording: the node it stands for (`/quad/quadsim`
/// by default, as `run` would be), its topics' names and its scenario's name.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct SimNames {
    /// The node's fully qualified name.
    pub node: String,
    pub naming: Naming,
    /// The scenario's name (its file's, without `.yaml`); empty when it has none.
    pub scenario: String,
}

impl SimNames {
    /// The names of a `run` of `config` without ROS arguments.
    pub fn default_for(config: &Config) -> SimNames {
        let ns = absolute_namespace(default_namespace(config));
        SimNames {
            node: fully_qualified(&ns, crate::config::NODE_NAME),
            naming: Naming::plain(&ns),
            scenario: String::new(),
        }
    }
}

fn start_log<W: Write + Seek + Send + 'static>(
    w: W,
    topics: &[Topics],
    config: &Config,
    scenario_text: &str,
    names: &SimNames,
) -> Result<SessionLog<W>, RecordError> {
    let config_yaml = config.to_yaml();
    let mut metadata = BTreeMap::from([
        ("version".into(), env!("CARGO_PKG_VERSION").into()),
        ("mode".into(), "sim".into()),
        ("config".into(), config_yaml.clone()),
        ("scenario".into(), scenario_text.into()),
        ("period_ns".into(), config.period_ns().to_string()),
        ("seed".into(), config.seed.to_string()),
        ("node".into(), names.node.clone()),
        ("clock".into(), "offline".into()),
    ]);
    if !names.scenario.is_empty() {
        metadata.insert("scenario_name".into(), names.scenario.clone());
    }
    if !names.naming.remaps.is_empty() {
        metadata.insert("remaps".into(), names.naming.remaps.to_lines());
    }
    SessionLog::start(
        w,
        topics,
        &config.qos,
        Extras::default(),
        metadata,
        &config_yaml,
    )
}

pub fn command_msg(stamp: SimTime, c: &Command) -> msgs::Command {
    msgs::Command {
        header: Header {
            stamp: Stamp::at(0, stamp).into(),
            frame_id: String::new(),
        },
        mode: c.mode.wire(),
        u: c.u,
    }
}

/// The engine of an offline run of `scenario`: the config's vehicles (seeds, airframes,
/// frames), one vehicle at the scenario's initial state, a fleet on its grid around it.
pub fn engine_spec(config: &Config, scenario: &Scenario) -> (EngineSpec, Vec<VehicleSpec>) {
    let mut vehicles = VehicleSpec::fleet(config);
    let centre = config.initial_state.body();
    let overridden = |name: &str| {
        let o = config.fleet.vehicles.get(name);
        o.is_some_and(|o| o.initial_state.position.is_some())
    };
    for v in &mut vehicles {
        if config.fleet.named() {
            // The grid moves with the scenario's start; an override's own position stays.
            if !overridden(&v.name) {
                v.initial.p += scenario.initial.p - centre.p;
            }
            v.initial.q = scenario.initial.q;
            v.initial.v = scenario.initial.v;
            v.initial.w = scenario.initial.w;
        } else {
            v.initial = scenario.initial;
        }
    }
    (EngineSpec::offline(config), vehicles)
}

/// The vehicles' names as a scenario's `vehicle:` gives them: a fleet's, or the default
/// namespace for the one vehicle of a node without a fleet.
pub fn vehicle_names(config: &Config) -> Vec<String> {
    if config.fleet.named() {
        config.fleet.names()
    } else {
        vec![crate::ros::topics::DEFAULT_NAMESPACE.to_string()]
    }
}

/// The commands of `tc` for the engine: one per vehicle it is for (`names`: the fleet's).
pub fn vehicle_commands<'a>(
    tc: &'a crate::scenario::TimedCommand,
    names: &'a [String],
) -> impl Iterator<Item = VehicleCommand> + 'a {
    let msg = command_msg(tc.t, &tc.command);
    names
        .iter()
        .enumerate()
        .filter(move |(_, n)| tc.vehicle.as_ref().is_none_or(|v| v == *n))
        .map(move |(vehicle, _)| VehicleCommand {
            vehicle,
            msg: msg.clone(),
        })
}

/// Runs `scenario` under `config`, recording to `out` when given (its topics named as `names`
/// says). `progress(done, total)` is called every 1000 ticks.
pub fn run<W: Write + Seek + Send + 'static>(
    config: &Config,
    scenario: &Scenario,
    scenario_text: &str,
    names: &SimNames,
    out: Option<W>,
    mut progress: impl FnMut(u64, u64),
) -> Result<(RunSummary, Option<W>), RecordError> {
    let period = config.period_ns();
    let total = scenario.duration.ceil_tick(period);
    let topics = names.naming.fleet(config);
    let vehicle_names = vehicle_names(config);
    let mut sink = out
        .map(|w| start_log(w, &topics, config, scenario_text, names))
        .transpose()?
        .map(|l| {
            McapSink::new(
                l,
                Flush::Pending {
                    messages: 4 * BATCH_TICKS,
                },
                config.qos.clone(),
            )
        });

    // The commands due at each tick (zero-order hold): those whose time is at most the tick's.
    let mut next = scenario.commands.iter().peekable();
    let mut inputs = Inputs::default();
    let mut due = |tick: u64, inputs: &mut Inputs| {
        inputs.clear();
        while let Some(tc) = next.next_if(|tc| tc.t.ceil_tick(period) <= tick) {
            let commands = vehicle_commands(tc, &vehicle_names).map(Input::Command);
            inputs.events.extend(commands);
        }
    };
    due(0, &mut inputs);
    let (spec, vehicles) = engine_spec(config, scenario);
    let mut engine = Engine::new(spec, &vehicles, &inputs);
    let mut cdr = Encoded::default();
    let mut emit = |engine: &Engine, inputs: &Inputs, sink: &mut Option<McapSink<W>>, at| {
        if let Some(s) = sink.as_mut() {
            record_tick(s, engine, &mut cdr, inputs, at);
        }
    };
    // Tick 0's commands are logged at tick 0, before its state.
    emit(&engine, &inputs, &mut sink, 0);
    let mut stopped_at = None;
    while engine.tick_index() < total && !sink.as_ref().is_some_and(McapSink::failed) {
        let k = engine.tick_index();
        if k > 0 {
            due(k, &mut inputs);
        } else {
            inputs.clear();
        }
        if let Tick::Halted { at, .. } = engine.tick(&inputs) {
            stopped_at = Some(at);
            break;
        }
        emit(&engine, &inputs, &mut sink, k);
        let ticks = engine.tick_index();
        if ticks.is_multiple_of(1000) {
            progress(ticks, total);
        }
    }

    let ticks = engine.tick_index();
    let c = engine.counters();
    let (record, out) = match sink {
        Some(s) => {
            let finished = s.finish(BTreeMap::from([
                ("ticks".into(), ticks.to_string()),
                ("sim_time_ns".into(), (ticks * period).to_string()),
                ("saturated_ticks".into(), c.saturated_ticks.to_string()),
                ("non_finite".into(), c.non_finite.to_string()),
            ]));
            let (w, stats) = finished?;
            (Some(stats), Some(w))
        }
        None => (None, None),
    };
    let last = *engine.outputs(0).expect("an offline run flies a vehicle");
    Ok((
        RunSummary {
            ticks,
            sim_time: SimTime::from_tick(ticks, period),
            last,
            saturated_ticks: c.saturated_ticks,
            non_finite: c.non_finite,
            stopped_at,
            record,
        },
        out,
    ))
}
