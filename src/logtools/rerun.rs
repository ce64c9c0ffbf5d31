//! The engine re-run on a recording's inputs, tick by tick, as the stream of state messages a
//! recording holds: `resim` pulls the next one as it reads the recorded one, so neither stream
//! is ever held whole, and nothing goes through a link or a temporary MCAP.

use std::collections::{BTreeSet, VecDeque};

use crate::command::Mode;
use crate::config::ParamValue;
use crate::engine::{
    Engine, EngineSpec, EntityStateSet, FleetChange, Inputs, Tick, VehicleCommand, VehicleSpec,
};
use crate::ros::encoded::Encoded;
use crate::ros::msgs::{self, from_cdr};
use crate::runtime::sink::{Collected, Collector, Sink};

pub struct Rerun {
    /// What the engine starts from, until its first message is asked for.
    start: Option<(EngineSpec, Vec<VehicleSpec>)>,
    engine: Option<Engine>,
    /// Commands of tick 0 are in force at tick 0 (offline runs) rather than taken by its step
    /// (the node).
    at_start: bool,
    /// Only commands with a known mode count as applied (offline runs leave the others out).
    need_mode: bool,
    /// The last tick to run to.
    last_tick: u64,
    /// (tick, vehicle) of the recorded resets.
    resets: BTreeSet<(u64, usize)>,
    /// Recorded teleports not yet due, in order.
    teleports: VecDeque<EntityStateSet>,
    /// Recorded spawns and deletions not yet due, in order.
    changes: VecDeque<FleetChange>,
    /// Recorded commands not yet due: (tick, command for its vehicle).
    pending: VecDeque<(u64, VehicleCommand)>,
    /// Recorded parameter changes not yet due: (tick, changes).
    parameters: VecDeque<(u64, Vec<(String, ParamValue)>)>,
    inputs: Inputs,
    cdr: Encoded,
    collector: Collector,
    out: VecDeque<Collected>,
    halted: bool,
    /// Recorded commands the engine took so far.
    pub applied: u64,
}

impl Rerun {
    pub fn new(
        spec: EngineSpec,
        vehicles: Vec<VehicleSpec>,
        resets: BTreeSet<(u64, usize)>,
        last_tick: u64,
        at_start: bool,
        need_mode: bool,
    ) -> Self {
        Rerun {
            start: Some((spec, vehicles)),
            engine: None,
            at_start,
            need_mode,
            last_tick,
            resets,
            teleports: VecDeque::new(),
            changes: VecDeque::new(),
            pending: VecDeque::new(),
            parameters: VecDeque::new(),
            inputs: Inputs::default(),
            cdr: Encoded::default(),
            collector: Collector::state(),
            out: VecDeque::new(),
            halted: false,
            applied: 0,
        }
    }

    /// The recorded teleports (`quadsim.stats` `entity_states`), in the order they happened.
    pub fn teleports(&mut self, sets: Vec<EntityStateSet>) {
        self.teleports = sets.into();
    }

    /// The recorded spawns and deletions (`quadsim.stats` `fleet_changes`), in order.
    pub fn fleet_changes(&mut self, changes: Vec<FleetChange>) {
        self.changes = changes.into();
    }

    /// A recorded command for `vehicle`, taken at `tick` (one that does not decode is left
    /// out).
    pub fn command(&mut self, tick: u64, vehicle: usize, data: &[u8]) {
        if let Ok(msg) = from_cdr::<msgs::Command>(data) {
            self.pending
                .push_back((tick, VehicleCommand { vehicle, msg }));
        }
    }

    /// A recorded `/parameter_events` message, in effect from `tick` (one that does not decode
    /// is left out).
    pub fn parameter_event(&mut self, tick: u64, data: &[u8]) {
        if let Ok(e) = from_cdr::<msgs::ParameterEvent>(data) {
            self.parameters.push_back((tick, e.changes()));
        }
    }

    /// The next state message of the re-run; `None` once it has halted or reached its end.
    pub fn next_message(&mut self) -> Option<Collected> {
        loop {
            if let Some(m) = self.out.pop_front() {
                return Some(m);
            }
            if !self.advance() {
                return None;
            }
        }
    }

    /// The parameter changes and commands due by `tick`, into the inputs.
    fn due(&mut self, tick: u64) {
        while self.parameters.front().is_some_and(|(t, _)| *t <= tick) {
            if let Some((_, changes)) = self.parameters.pop_front() {
                self.inputs.parameters.extend(changes);
            }
        }
        while self.pending.front().is_some_and(|(t, _)| *t <= tick) {
            let Some((_, c)) = self.pending.pop_front() else {
                break;
            };
            if !self.need_mode || Mode::from_wire(c.msg.mode).is_some() {
                self.applied += 1;
            }
            self.inputs.commands.push(c);
        }
    }

    /// The vehicle the session spawned as `vehicle` (its next slot), as it made it.
    fn spawn_spec(
        &self,
        e: &Engine,
        vehicle: usize,
        name: &str,
        initial: crate::dynamics::RigidBody,
    ) -> Option<VehicleSpec> {
        (vehicle == e.active().len())
            .then(|| VehicleSpec::spawned(&e.spec().config, vehicle, name, initial))
    }

    /// Runs one more tick (the first: starts the engine); false when there is none.
    fn advance(&mut self) -> bool {
        self.inputs.clear();
        let engine = match self.engine.take() {
            None => {
                let Some((spec, vehicles)) = self.start.take() else {
                    return false;
                };
                if self.at_start {
                    self.due(0);
                }
                Engine::new(spec, &vehicles, &self.inputs)
            }
            Some(mut e) => {
                let k = e.tick_index();
                if self.halted || k >= self.last_tick {
                    self.engine = Some(e);
                    return false;
                }
                if k > 0 || !self.at_start {
                    self.due(k);
                }
                // A boundary's spawns, resets, teleports, then deletions: what the session did
                // (a reset or a teleport reaches only vehicles that exist).
                let due = |c: &&FleetChange| c.tick() <= k;
                while let Some(FleetChange::Spawned {
                    vehicle,
                    name,
                    initial,
                    ..
                }) = self.changes.front().filter(due)
                {
                    if let Some(spec) = self.spawn_spec(&e, *vehicle, name, *initial) {
                        e.spawn(&spec);
                    }
                    self.changes.pop_front();
                }
                for &(_, v) in self.resets.range((k, 0)..=(k, usize::MAX)) {
                    e.reset_now(v);
                }
                while let Some(t) = self.teleports.front().filter(|t| t.tick <= k) {
                    e.set_body(t.vehicle, t.body);
                    self.teleports.pop_front();
                }
                while let Some(c) = self.changes.front().filter(due) {
                    if let FleetChange::Deleted { vehicle, .. } = c {
                        e.delete(*vehicle);
                    }
                    self.changes.pop_front();
                }
                // A session that stops on a non-finite state (`on_non_finite: stop`) ends there.
                self.halted = matches!(e.tick(&self.inputs), Tick::Halted { .. });
                if self.halted {
                    self.engine = Some(e);
                    return false;
                }
                e
            }
        };
        let at = engine.stamp(engine.tick_index());
        self.collector.record_tick(&engine, &mut self.cdr, &[], at);
        self.out.extend(self.collector.messages.drain(..));
        self.engine = Some(engine);
        true
    }
}
