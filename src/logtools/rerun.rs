//! The engine re-run on a recording's inputs, tick by tick, as the stream of state messages a
//! recording holds: `resim` hands it each recorded input event (a command, an input event of the
//! recording's input stream) as it reads it and pulls the next state message as it reads the
//! recorded one, so neither stream is ever held whole, and nothing goes through a link or a
//! temporary MCAP. Each tick takes the events recorded at its boundary, in recording order.

use std::collections::VecDeque;

use crate::command::Mode;
use crate::engine::{Engine, EngineSpec, Input, Inputs, Tick, VehicleCommand, VehicleSpec};
use crate::ros::encoded::Encoded;
use crate::ros::msgs::{self, from_cdr};
use crate::sink::{record_tick, Collected, Collector};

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
    /// Inputs of a recording made before the input stream (from its `quadsim.stats`): each
    /// boundary's before the recorded ones, in the order the session applied them then.
    before: VecDeque<(u64, Input)>,
    /// Recorded input events not yet due: (tick, event), in recording order.
    pending: VecDeque<(u64, Input)>,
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
            before: VecDeque::new(),
            pending: VecDeque::new(),
            inputs: Inputs::default(),
            cdr: Encoded::default(),
            collector: Collector::state(),
            out: VecDeque::new(),
            halted: false,
            applied: 0,
        }
    }

    /// The inputs of a recording made before the input stream (resets, teleports, spawns and
    /// deletions from `quadsim.stats`), in the order they apply.
    pub fn before_stream(&mut self, inputs: Vec<(u64, Input)>) {
        self.before = inputs.into();
    }

    /// A recorded input event, taken at `tick`.
    pub fn input(&mut self, tick: u64, input: Input) {
        self.pending.push_back((tick, input));
    }

    /// A recorded command for `vehicle`, taken at `tick` (one that does not decode is left
    /// out).
    pub fn command(&mut self, tick: u64, vehicle: usize, data: &[u8]) {
        if let Ok(msg) = from_cdr::<msgs::Command>(data) {
            self.input(tick, Input::Command(VehicleCommand { vehicle, msg }));
        }
    }

    /// A recorded `/parameter_events` message, in effect from `tick` (a recording made before
    /// the input stream; one that does not decode is left out).
    pub fn parameter_event(&mut self, tick: u64, data: &[u8]) {
        if let Ok(e) = from_cdr::<msgs::ParameterEvent>(data) {
            self.input(tick, Input::Parameters(e.changes()));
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

    /// The events due by `tick`, into the inputs, in order.
    fn due(&mut self, tick: u64) {
        for queue in [&mut self.before, &mut self.pending] {
            while queue.front().is_some_and(|(t, _)| *t <= tick) {
                let Some((_, input)) = queue.pop_front() else {
                    break;
                };
                if let Input::Command(c) = &input {
                    if !self.need_mode || Mode::from_wire(c.msg.mode).is_some() {
                        self.applied += 1;
                    }
                }
                self.inputs.push(input);
            }
        }
    }

    /// Runs one more tick (the first: starts the engine); false when there is none.
    fn advance(&mut self) -> bool {
        self.inputs.clear();
        let (engine, at) = match self.engine.take() {
            None => {
                let Some((spec, vehicles)) = self.start.take() else {
                    return false;
                };
                if self.at_start {
                    self.due(0);
                }
                (Engine::new(spec, &vehicles, &self.inputs), 0)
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
                // A session that stops on a non-finite state (`on_non_finite: stop`) ends there.
                self.halted = matches!(e.tick(&self.inputs), Tick::Halted { .. });
                if self.halted {
                    self.engine = Some(e);
                    return false;
                }
                (e, k)
            }
        };
        let no_inputs = Inputs::default();
        record_tick(&mut self.collector, &engine, &mut self.cdr, &no_inputs, at);
        self.out.extend(self.collector.messages.drain(..));
        self.engine = Some(engine);
        true
    }
}
