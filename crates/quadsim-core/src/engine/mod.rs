//! The tick engine: everything that happens at a tick, for N vehicles, as a pure function of the
//! inputs due at that tick. It owns the simulators, the command validation and the watchdogs,
//! the message conversion and the publish cadence (/tf, /clock, /diagnostics); it never reads a
//! clock, sleeps, or touches I/O. Drivers (`quadsim::runtime`) decide when a tick runs and hand
//! its output to sinks (DDS, MCAP, an in-memory collector).
//!
//! Tick `k` → `k + 1`: the input events due ([`Inputs`]: commands, resets, teleports, spawns,
//! deletions, parameter changes), each applied in its order (a command is validated and a
//! valid one feeds its vehicle's watchdog; parameter changes are the runtime keys of
//! [`crate::config::RUNTIME_KEYS`], validated like the config file), then the command in force
//! (the watchdog's) steps each vehicle once, and the state at `k + 1` is converted to messages
//! stamped `epoch + (k + 1) · period`. A command received before tick `k` runs therefore drives
//! the state of tick `k + 1`. Nothing else changes the engine between two ticks, and it keeps
//! no history: what a run did is in its outputs' events, for a sink to count.
//!
//! Steady state allocates nothing: the messages, the event list and the diagnostics are updated
//! in place.

mod entity;
mod fleet;
mod input;
pub mod markers;
mod report;
#[cfg(test)]
mod tests;
mod vehicle;

pub use entity::{EntityPatch, EntityView, PatchError};
pub use input::{Input, Inputs, VehicleCommand};
pub use report::{Health, RecorderHealth};

use crate::command::{Command, CommandLimits, Rejection};
use crate::config::{ClockMode, Config, ParamError, ParamValue};
use crate::convert::{StateMessages, BODY_FRAME, WORLD_FRAME};
use crate::dynamics::{Airframe, RigidBody};
use crate::failsafe::{FailsafeAction, FailsafeEvent, InitialCommand, Watchdog};
use crate::msg::{self, Clock, DiagnosticArray, MarkerArray, ParameterEvent, TfMessage};
use crate::sensors::Imu;
use crate::sim::{NonFinitePolicy, Outputs};
use crate::time::{SimTime, Stamp};
use vehicle::Vehicle;

/// When a vehicle's motors start turning at the command in force at tick 0.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SpinUp {
    /// Always (the node: a vehicle starting in the air with `command.initial: hover` hovers).
    Always,
    /// Only when a command was given at tick 0 (an offline scenario whose first command is at
    /// t = 0); otherwise the motors start stopped.
    IfCommanded,
}

/// How the engine runs: the same for every vehicle.
#[derive(Clone, Debug)]
pub struct EngineSpec {
    pub config: Config,
    /// What a command must satisfy to be applied.
    pub limits: CommandLimits,
    /// Tick 0's stamp on the node's clock [ns]: the wall-clock epoch in `realtime`, 0 otherwise.
    pub epoch_ns: u64,
    /// The watchdog every vehicle starts with.
    pub watchdog: Watchdog,
    pub spin_up: SpinUp,
    /// Each state topic's cadence in ticks (pose, twist, odom, imu; 1: every tick).
    pub state_every: [u64; 4],
    /// Publish cadences in ticks (`None`: never).
    pub tf_every: Option<u64>,
    pub clock_every: Option<u64>,
    pub diagnostics_every: Option<u64>,
    /// `markers` cadence in ticks (`None`: no markers).
    pub markers_every: Option<u64>,
    /// Path points the markers keep per vehicle.
    pub markers_trail: usize,
    /// The node's fully qualified name, for /diagnostics.
    pub node_name: String,
    /// /diagnostics carries a status per vehicle besides the node's (a named fleet).
    pub vehicle_statuses: bool,
}

fn every(rate_hz: f64, tick_rate: f64) -> u64 {
    ((tick_rate / rate_hz).round() as u64).max(1)
}

/// `publish.rate_hz` as cadences in ticks.
fn state_every(config: &Config) -> [u64; 4] {
    config
        .publish
        .rate_hz
        .each()
        .map(|(_, hz)| hz.map_or(1, |hz| every(hz, config.rate_hz)))
}

impl EngineSpec {
    /// The node's engine: the config's watchdog and cadences; /clock in the sim-time modes.
    pub fn node(config: &Config, epoch_ns: u64, node_name: &str) -> Self {
        let c = &config.command;
        let p = &config.publish;
        EngineSpec {
            watchdog: Watchdog::new(
                SimTime::from_secs_f64(c.timeout).unwrap_or(SimTime::ZERO),
                c.failsafe,
                c.initial,
                config.gravity,
            ),
            spin_up: SpinUp::Always,
            state_every: state_every(config),
            tf_every: Some(every(p.tf_rate_hz, config.rate_hz)),
            clock_every: (config.clock != ClockMode::Realtime)
                .then(|| every(p.clock_rate_hz, config.rate_hz)),
            diagnostics_every: Some(every(p.diagnostics_rate_hz, config.rate_hz)),
            markers_every: (p.markers_rate_hz > 0.0)
                .then(|| every(p.markers_rate_hz, config.rate_hz)),
            markers_trail: (p.markers_trail * p.markers_rate_hz).ceil() as usize + 1,
            epoch_ns,
            node_name: node_name.to_string(),
            vehicle_statuses: config.fleet.named(),
            limits: config.command.limits.clone(),
            config: config.clone(),
        }
    }

    /// An offline run of a scenario: each command holds until the next (no watchdog), motors
    /// idle before the first, state topics only.
    pub fn offline(config: &Config) -> Self {
        EngineSpec {
            watchdog: Watchdog::new(
                SimTime::from_nanos(u64::MAX),
                FailsafeAction::Hold,
                InitialCommand::Idle,
                config.gravity,
            ),
            spin_up: SpinUp::IfCommanded,
            state_every: state_every(config),
            tf_every: None,
            clock_every: None,
            diagnostics_every: None,
            markers_every: None,
            markers_trail: 0,
            epoch_ns: 0,
            node_name: String::new(),
            vehicle_statuses: false,
            // A scenario's commands were checked when it was read; limits are the node's.
            limits: CommandLimits {
                collective: f64::INFINITY,
                rate: f64::INFINITY,
                mixer: f64::INFINITY,
                motor: f64::INFINITY,
            },
            config: config.clone(),
        }
    }
}

/// One vehicle: its name, where it starts, its airframe, its random seed and its frames.
#[derive(Clone, Debug, PartialEq)]
pub struct VehicleSpec {
    /// Its name in a fleet (its entity name and diagnostics status); the node's namespace for
    /// the one vehicle of a node without a fleet.
    pub name: String,
    pub initial: RigidBody,
    pub airframe: Airframe,
    pub seed: u64,
    pub world_frame: String,
    pub body_frame: String,
}

impl VehicleSpec {
    /// What its markers are drawn from.
    pub fn look(&self) -> markers::VehicleLook<'_> {
        markers::VehicleLook {
            ns: &self.name,
            world_frame: &self.world_frame,
            body_frame: &self.body_frame,
            arm_length: self.airframe.arm_length,
        }
    }

    /// The one vehicle of a config: its initial state and seed, frames `world` and `base_link`.
    pub fn single(config: &Config) -> Self {
        VehicleSpec {
            name: String::new(),
            initial: config.initial_state.body(),
            airframe: config.airframe.clone(),
            seed: config.seed,
            world_frame: WORLD_FRAME.into(),
            body_frame: BODY_FRAME.into(),
        }
    }

    /// Vehicle `index` spawned at run time as `name` at `initial`: the config's airframe, its
    /// own seed, body frame `<name>/base_link`.
    pub fn spawned(config: &Config, index: usize, name: &str, initial: RigidBody) -> Self {
        VehicleSpec {
            name: name.to_string(),
            initial,
            airframe: config.airframe.clone(),
            seed: crate::config::vehicle_seed(config.seed, index),
            world_frame: WORLD_FRAME.into(),
            body_frame: format!("{name}/{BODY_FRAME}"),
        }
    }

    /// Every vehicle of a config: [`VehicleSpec::single`] without a named fleet; otherwise
    /// each member of the fleet, its body frame `<name>/base_link`.
    pub fn fleet(config: &Config) -> Vec<Self> {
        if !config.fleet.named() {
            return vec![Self::single(config)];
        }
        config
            .fleet()
            .into_iter()
            .map(|m| VehicleSpec {
                body_frame: format!("{}/{BODY_FRAME}", m.name),
                initial: m.initial_state.body(),
                airframe: m.airframe,
                seed: m.seed,
                world_frame: WORLD_FRAME.into(),
                name: m.name,
            })
            .collect()
    }
}

/// Something a tick did that a driver may report (log); the counters count them all.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Event {
    Rejected {
        vehicle: usize,
        why: Rejection,
    },
    /// `n` commands that failed to decode (vehicle unknown).
    Undecodable {
        n: u64,
    },
    Failsafe {
        vehicle: usize,
        event: FailsafeEvent,
    },
    /// A reset: one vehicle, or every vehicle (`None`).
    Reset {
        vehicle: Option<usize>,
    },
    /// A teleport put `vehicle` at `body`.
    Teleported {
        vehicle: usize,
        body: crate::dynamics::RigidBody,
    },
    /// A vehicle started in slot `vehicle`.
    Spawned {
        vehicle: usize,
    },
    Deleted {
        vehicle: usize,
    },
    /// A non-finite state, not published: the vehicle was reset (or, `stop`, the run halts).
    NonFinite {
        vehicle: usize,
        reset: bool,
    },
    /// `n` parameter changes took effect (the output's `parameter_event` says which).
    Parameters {
        n: usize,
    },
    /// Parameter changes refused as a whole (a driver validates them before they are due, so
    /// only a recording edited by hand gets here).
    ParametersRefused,
}

/// What the engine counted, over all its vehicles.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct EngineCounters {
    pub ticks: u64,
    pub accepted: u64,
    pub rejected: u64,
    pub failsafe_engaged: u64,
    pub resets: u64,
    pub non_finite: u64,
    /// Steps on which some motor of some vehicle was saturated.
    pub saturated_ticks: u64,
}

/// A failsafe transition, for the exit summary and the log (a sink keeps them: the engine
/// reports each as an [`Event::Failsafe`] of its tick).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct FailsafeChange {
    pub tick: u64,
    pub vehicle: usize,
    pub event: FailsafeEvent,
}

/// What a tick produced: the messages to publish and record, all stamped `stamp`.
#[derive(Debug)]
pub struct TickOutput<'a> {
    /// The tick the state is at.
    pub tick: u64,
    pub stamp: Stamp,
    /// One per vehicle slot (a deleted vehicle's are stale: see `active`).
    pub states: &'a [StateMessages],
    /// Which vehicles exist (false: deleted, not published).
    pub active: &'a [bool],
    /// Which state topics (pose, twist, odom, imu) are due at this tick (`publish.rate_hz`).
    pub state_due: [bool; 4],
    /// On the ticks /tf is due: one transform per vehicle.
    pub tf: Option<&'a TfMessage>,
    /// On the ticks `markers` is due: every vehicle slot's markers.
    pub markers: Option<&'a MarkerArray>,
    pub clock: Option<Clock>,
    /// /diagnostics is due: the driver reports its [`Health`] with [`Engine::report`], after
    /// which the output carries it in `diagnostics`.
    pub diagnostics_due: bool,
    pub diagnostics: Option<&'a DiagnosticArray>,
    /// On a tick that applied parameter changes: which, stamped with the tick they took effect
    /// at (the tick before this one, as its commands are).
    pub parameter_event: Option<&'a ParameterEvent>,
    pub events: &'a [Event],
}

/// The result of [`Engine::tick`].
#[derive(Debug)]
pub enum Tick<'a> {
    Stepped(TickOutput<'a>),
    /// A step produced a non-finite state under `on_non_finite: stop`: nothing was stepped or
    /// published; the run ends at the last finite state. `at` is the tick it would have been.
    Halted {
        at: u64,
        events: &'a [Event],
    },
}

/// The tick engine for N vehicles (see the module docs).
pub struct Engine {
    spec: EngineSpec,
    limits: CommandLimits,
    on_non_finite: NonFinitePolicy,
    period_ns: u64,
    dt: f64,
    tick: u64,
    vehicles: Vec<Vehicle>,
    states: Vec<StateMessages>,
    /// Per vehicle slot: not deleted.
    active: Vec<bool>,
    /// /tf: a transform per active vehicle, in index order; and every slot's own.
    tf: TfMessage,
    tf_all: Vec<crate::msg::TransformStamped>,
    markers: markers::Markers,
    events: Vec<Event>,
    counters: EngineCounters,
    halted_at: Option<u64>,
    report: report::Report,
    /// The tick of the last [`Engine::report`].
    reported_at: Option<u64>,
    /// The last parameter changes, and the tick whose output carries them.
    parameter_event: ParameterEvent,
    parameters_at: Option<u64>,
}

impl Engine {
    /// The engine at tick 0, after the commands of `inputs` (its other events are not for
    /// tick 0, and ignored): call
    /// [`Engine::output`] for tick 0's messages.
    pub fn new(spec: EngineSpec, vehicles: &[VehicleSpec], inputs: &Inputs) -> Self {
        let config = &spec.config;
        let dt = config.dt();
        let report = report::Report::new(
            &spec.node_name,
            config.clock,
            vehicles
                .iter()
                .filter(|_| spec.vehicle_statuses)
                .map(|v| v.name.as_str()),
        );
        let n = vehicles.len();
        let states = vehicles
            .iter()
            .map(|v| vehicle::messages(v, config, dt))
            .collect();
        let tf_all: Vec<_> = vehicles.iter().map(vehicle::transform).collect();
        let mut markers = markers::Markers::new(spec.markers_trail, config.motors.thrust_max);
        if spec.markers_every.is_some() {
            for v in vehicles {
                markers.add(&v.look());
            }
        }
        let vehicles: Vec<Vehicle> = vehicles
            .iter()
            .map(|v| Vehicle::of(v, config, spec.watchdog.clone()))
            .collect();
        let mut e = Engine {
            limits: spec.limits.clone(),
            on_non_finite: config.on_non_finite,
            period_ns: config.period_ns(),
            dt,
            tick: 0,
            states,
            tf: TfMessage {
                transforms: tf_all.clone(),
            },
            tf_all,
            markers,
            active: vec![true; n],
            events: Vec::with_capacity(16),
            counters: EngineCounters::default(),
            halted_at: None,
            report,
            reported_at: None,
            parameter_event: ParameterEvent::default(),
            parameters_at: None,
            vehicles,
            spec,
        };
        for c in inputs.each_command() {
            e.command(c);
        }
        let commanded = inputs.each_command().next().is_some();
        for (v, m) in e.vehicles.iter_mut().zip(&mut e.states) {
            let spin = match e.spec.spin_up {
                SpinUp::Always => true,
                SpinUp::IfCommanded => commanded,
            };
            let out = v.start(SimTime::ZERO, spin, e.dt);
            m.update(Stamp::at(e.spec.epoch_ns, SimTime::ZERO), &out);
        }
        e.update_tf();
        e.update_markers();
        e
    }

    pub fn spec(&self) -> &EngineSpec {
        &self.spec
    }

    /// The tick the state is at.
    pub fn tick_index(&self) -> u64 {
        self.tick
    }

    pub fn period_ns(&self) -> u64 {
        self.period_ns
    }

    /// The stamp of tick `tick` on the node's clock.
    pub fn stamp(&self, tick: u64) -> Stamp {
        Stamp::at(self.spec.epoch_ns, SimTime::from_tick(tick, self.period_ns))
    }

    pub fn counters(&self) -> &EngineCounters {
        &self.counters
    }

    pub fn halted_at(&self) -> Option<u64> {
        self.halted_at
    }

    /// Whether any (active) vehicle's watchdog has its failsafe engaged.
    pub fn failsafe_engaged(&self) -> bool {
        self.vehicles
            .iter()
            .zip(&self.active)
            .any(|(v, a)| *a && v.engaged())
    }

    /// Vehicle `v`'s outputs at the current tick.
    pub fn outputs(&self, v: usize) -> Option<&Outputs> {
        self.vehicles.get(v).map(Vehicle::last)
    }

    /// The messages of the current tick (tick 0 after [`Engine::new`]), /tf and /clock as due.
    pub fn output(&self) -> TickOutput<'_> {
        let k = self.tick;
        let due = |every: Option<u64>| every.is_some_and(|n| k.is_multiple_of(n));
        TickOutput {
            tick: k,
            stamp: self.stamp(k),
            states: &self.states,
            active: &self.active,
            state_due: self.spec.state_every.map(|n| k.is_multiple_of(n)),
            tf: due(self.spec.tf_every).then_some(&self.tf),
            markers: due(self.spec.markers_every).then_some(&self.markers.msg),
            clock: due(self.spec.clock_every).then(|| Clock {
                clock: self.stamp(k).into(),
            }),
            diagnostics_due: k > 0 && due(self.spec.diagnostics_every),
            diagnostics: (self.reported_at == Some(k)).then(|| self.report.message()),
            parameter_event: (self.parameters_at == Some(k)).then_some(&self.parameter_event),
            events: &self.events,
        }
    }

    /// A command for its vehicle: validated; a valid one feeds the vehicle's watchdog.
    fn command(&mut self, c: &VehicleCommand) {
        let t = SimTime::from_tick(self.tick, self.period_ns);
        let checked = match self.active.get(c.vehicle) {
            Some(true) => Command::from_wire(c.msg.mode, c.msg.u, &self.limits),
            _ => Err(Rejection::NoVehicle),
        };
        match (checked, self.vehicles.get_mut(c.vehicle)) {
            (Ok(cmd), Some(v)) => {
                self.counters.accepted += 1;
                v.counts.accepted += 1;
                let ev = v.watchdog.command(t, cmd);
                self.failsafe(c.vehicle, ev);
            }
            (checked, v) => {
                self.counters.rejected += 1;
                if let Some(v) = v {
                    v.counts.rejected += 1;
                }
                self.events.push(Event::Rejected {
                    vehicle: c.vehicle,
                    why: checked.err().unwrap_or(Rejection::NoVehicle),
                });
            }
        }
    }

    /// Applies one input event at the current boundary (see [`Input`]).
    fn apply(&mut self, input: &Input) {
        match input {
            Input::Command(c) => self.command(c),
            Input::Undecodable(n) => {
                self.counters.rejected += n;
                self.events.push(Event::Undecodable { n: *n });
            }
            Input::Reset(vehicle) => {
                let all = 0..self.vehicles.len();
                let reset = match vehicle {
                    None => all.filter(|&v| self.reset(v)).count(),
                    Some(v) => self.reset(*v) as usize,
                };
                if reset > 0 {
                    self.events.push(Event::Reset { vehicle: *vehicle });
                }
            }
            Input::SetEntity { vehicle, patch } => {
                if let Some(body) = self.entity(*vehicle).map(|e| patch.apply(&e.body)) {
                    self.teleport(*vehicle, body);
                }
            }
            Input::SetBody { vehicle, body } => self.teleport(*vehicle, *body),
            Input::Spawn { name, initial } => {
                let vehicle = self.spawn(name, *initial);
                self.events.push(Event::Spawned { vehicle });
            }
            Input::Delete(v) => {
                if self.delete(*v) {
                    self.events.push(Event::Deleted { vehicle: *v });
                }
            }
            Input::Parameters(changes) => match self.set_parameters(changes) {
                Ok(()) => self.events.push(Event::Parameters { n: changes.len() }),
                Err(_) => self.events.push(Event::ParametersRefused),
            },
        }
    }

    /// What `input` does to vehicle `v` (`vehicle`: as the events before it left it; `slots`:
    /// the vehicles then), without changing the engine: [`Engine::entity_after`]'s step, by
    /// the same vehicle operations as [`Engine::apply`].
    fn preview(
        &self,
        input: &Input,
        v: usize,
        slots: &mut usize,
        vehicle: &mut Option<vehicle::Vehicle>,
    ) {
        match input {
            Input::Reset(x) if x.is_none_or(|x| x == v) => {
                if let Some(veh) = vehicle {
                    veh.reset();
                }
            }
            Input::SetEntity { vehicle: x, patch } if *x == v => {
                if let Some(veh) = vehicle {
                    let body = patch.apply(veh.body());
                    veh.set_body(body);
                }
            }
            Input::SetBody { vehicle: x, body } if *x == v => {
                if let Some(veh) = vehicle {
                    veh.set_body(*body);
                }
            }
            Input::Spawn { name, initial } => {
                if *slots == v {
                    *vehicle = Some(self.new_vehicle(v, name, *initial).1);
                }
                *slots += 1;
            }
            Input::Delete(x) if *x == v => *vehicle = None,
            _ => {}
        }
    }

    /// Puts vehicle `v` at exactly `body` now, if it exists.
    fn teleport(&mut self, v: usize, body: crate::dynamics::RigidBody) {
        if let Some(veh) = self.vehicles.get_mut(v).filter(|_| self.active[v]) {
            veh.set_body(body);
            self.events.push(Event::Teleported { vehicle: v, body });
        }
    }

    fn failsafe(&mut self, vehicle: usize, ev: Option<FailsafeEvent>) {
        if let Some(event) = ev {
            if event == FailsafeEvent::Engaged {
                self.counters.failsafe_engaged += 1;
                if let Some(v) = self.vehicles.get_mut(vehicle) {
                    v.counts.failsafe_engaged += 1;
                }
            }
            self.events.push(Event::Failsafe { vehicle, event });
        }
    }

    /// Runs tick `k` → `k + 1` on `inputs` (see the module docs). After a halt it does nothing
    /// and reports the halt again.
    pub fn tick(&mut self, inputs: &Inputs) -> Tick<'_> {
        self.events.clear();
        if let Some(at) = self.halted_at {
            return Tick::Halted {
                at,
                events: &self.events,
            };
        }
        for input in &inputs.events {
            self.apply(input);
        }
        let t = SimTime::from_tick(self.tick, self.period_ns);
        let at = self.tick + 1;
        let mut saturated = false;
        for i in 0..self.vehicles.len() {
            if !self.active[i] {
                continue;
            }
            let (stepped, ev) = self.vehicles[i].step(t, self.dt, self.on_non_finite);
            self.failsafe(i, ev);
            match stepped {
                vehicle::Stepped::Finite => {}
                vehicle::Stepped::Reset => {
                    self.counters.non_finite += 1;
                    self.events.push(Event::NonFinite {
                        vehicle: i,
                        reset: true,
                    });
                }
                vehicle::Stepped::Stopped => {
                    self.counters.non_finite += 1;
                    self.events.push(Event::NonFinite {
                        vehicle: i,
                        reset: false,
                    });
                    self.halted_at = Some(at);
                }
            }
            saturated |= self.vehicles[i].last().saturated.any();
        }
        if let Some(at) = self.halted_at {
            return Tick::Halted {
                at,
                events: &self.events,
            };
        }
        self.tick = at;
        self.counters.ticks += 1;
        self.counters.saturated_ticks += saturated as u64;
        let stamp = self.stamp(at);
        for ((v, m), _) in self
            .vehicles
            .iter()
            .zip(&mut self.states)
            .zip(&self.active)
            .filter(|(_, a)| **a)
        {
            m.update(stamp, v.last());
        }
        if self.spec.tf_every.is_some_and(|n| at.is_multiple_of(n)) {
            self.update_tf();
        }
        if self
            .spec
            .markers_every
            .is_some_and(|n| at.is_multiple_of(n))
        {
            self.update_markers();
        }
        Tick::Stepped(self.output())
    }

    /// Puts vehicle `v` back at its initial state now; false if there is no such vehicle.
    fn reset(&mut self, v: usize) -> bool {
        if !self.is_active(v) {
            return false;
        }
        let Some(vehicle) = self.vehicles.get_mut(v) else {
            return false;
        };
        vehicle.reset();
        self.counters.resets += 1;
        true
    }

    /// Applies parameter changes now, at the current tick (all or none): the config, the
    /// command limits, each vehicle's watchdog and IMU, the IMU covariance and the cadences.
    fn set_parameters(&mut self, changes: &[(String, ParamValue)]) -> Result<(), ParamError> {
        let config = self.spec.config.with_parameters(changes)?;
        let node = EngineSpec::node(&config, self.spec.epoch_ns, &self.spec.node_name);
        self.limits = config.command.limits.clone();
        self.spec.limits = self.limits.clone();
        self.spec.tf_every = self.spec.tf_every.and(node.tf_every);
        self.spec.diagnostics_every = self.spec.diagnostics_every.and(node.diagnostics_every);
        let (gs, as_) = Imu::new(config.imu.clone()).noise_std(self.dt);
        for (v, m) in self.vehicles.iter_mut().zip(&mut self.states) {
            v.retune(&config);
            m.set_imu_variances(gs * gs, as_ * as_);
        }
        self.spec.config = config;
        let stamp = self.stamp(self.tick).into();
        let e = &mut self.parameter_event;
        e.stamp = stamp;
        e.node.clone_from(&self.spec.node_name);
        e.changed_parameters = changes
            .iter()
            .map(|(name, v)| msg::Parameter {
                name: name.clone(),
                value: v.into(),
            })
            .collect();
        self.parameters_at = Some(self.tick + 1);
        Ok(())
    }

    fn update_tf(&mut self) {
        let stamp = self.stamp(self.tick).into();
        let active = self.states.iter().zip(&self.active).filter(|(_, a)| **a);
        for (tf, (m, _)) in self.tf.transforms.iter_mut().zip(active) {
            tf.header.stamp = stamp;
            tf.transform.translation = m.pose.pose.position;
            tf.transform.rotation = m.pose.pose.orientation;
        }
    }

    fn update_markers(&mut self) {
        if self.spec.markers_every.is_none() {
            return;
        }
        let stamp = self.stamp(self.tick).into();
        for (v, (veh, active)) in self.vehicles.iter().zip(&self.active).enumerate() {
            let out = veh.last();
            let p = (&out.body.p).into();
            let motors = out.motors.into();
            self.markers
                .update(v, stamp, p, motors, veh.arm_length(), *active);
        }
    }

    /// Makes /diagnostics at the current tick, with what the driver and its sinks report in
    /// `health` (updated in place: no allocation once its strings have grown); the current
    /// [`Engine::output`] carries it.
    pub fn report(&mut self, health: &Health<'_>) -> &DiagnosticArray {
        let stamp = self.stamp(self.tick);
        let engaged = self.failsafe_engaged();
        self.reported_at = Some(self.tick);
        self.report.update(
            stamp,
            &self.counters,
            engaged,
            self.halted_at.is_some(),
            health,
            &self.vehicles,
        )
    }
}
