//! Where a tick's output goes: the [`Frame`] of one tick and the [`Sink`] trait that every
//! receiver of it implements, below both the drivers that make frames (`runtime`, `logtools`)
//! and the edges that take them (`record`'s MCAP sink, `dds`' link to the DDS thread, `live`'s
//! view, the in-memory [`Collector`]). Every sink gets the same frame: the typed output of the
//! engine, the tick's input events, and the CDR encoded once from the output, so the recorder
//! writes exactly the bytes that DDS publishes.

use std::collections::BTreeMap;

use crate::engine::{Engine, Health, Input, Inputs, TickOutput};
use crate::ros::encoded::Encoded;
use crate::ros::inputs;
use crate::ros::msgs::to_cdr;
use crate::ros::outputs::{self, Scope};
use crate::ros::topics::{Topic, Topics};
use crate::time::Stamp;

/// One tick for the sinks.
pub struct Frame<'a> {
    /// The engine's output (its state is only new when `stepped`).
    pub out: &'a TickOutput<'a>,
    /// Whether the tick stepped (false: a halt, which carries only its /diagnostics).
    pub stepped: bool,
    /// Whether to publish the state (false on ticks skipped to catch up: recorded only).
    pub publish: bool,
    /// The input events this tick took, in their order, taken at boundary `inputs_tick`
    /// (the tick before) and logged at its stamp `inputs_at`.
    pub inputs: &'a Inputs,
    pub inputs_tick: u64,
    pub inputs_at: Stamp,
    /// `out` encoded (state, /tf, /clock and /diagnostics as present).
    pub cdr: &'a Encoded,
}

impl Frame<'_> {
    /// Each message of the frame in recording order (parameter changes, the input events —
    /// each command on its vehicle's `cmd`, the others on `input_events` —, state, then the
    /// node's messages in the order of the outputs table: /tf, markers, /clock, /diagnostics) with its vehicle (0 for the global topics) and log time; `scratch`
    /// holds each input's CDR in turn. Parameter changes and inputs are logged at the tick they
    /// took effect.
    pub fn each(&self, scratch: &mut Vec<u8>, mut put: impl FnMut(Topic, usize, Stamp, &[u8])) {
        // Parameter changes are logged at the tick they took effect, as the inputs are.
        if let Some(p) = self.cdr.node(Topic::ParameterEvents) {
            put(Topic::ParameterEvents, 0, self.inputs_at, p);
        }
        // The slot of each spawn: after the vehicles of the boundary, in order.
        let mut slot = self.out.active.len().saturating_sub(self.inputs.spawns());
        for input in &self.inputs.events {
            if let Input::Command(c) = input {
                to_cdr(&c.msg, scratch);
                put(Topic::Cmd, c.vehicle, self.inputs_at, scratch);
            } else if let Some(e) = inputs::encode(input, self.inputs_tick, self.inputs_at, slot) {
                slot += matches!(input, Input::Spawn { .. }) as usize;
                to_cdr(&e, scratch);
                put(Topic::InputEvents, 0, self.inputs_at, scratch);
            }
        }
        let t = self.out.stamp;
        if self.stepped {
            self.each_state(t, &mut put);
        }
        // The node's messages, in the table's order (/tf, markers, /clock, /diagnostics).
        let node = outputs::each(Scope::Node, |o| o.topic != Topic::ParameterEvents);
        for o in node.filter(|o| self.stepped || !o.with_state) {
            if let Some(d) = self.cdr.node(o.topic) {
                put(o.topic, 0, t, d);
            }
        }
    }

    /// The state of each active vehicle as due.
    fn each_state(&self, t: Stamp, put: &mut impl FnMut(Topic, usize, Stamp, &[u8])) {
        let due = self.cdr.due;
        let active = |v: usize| self.cdr.active.get(v).copied().unwrap_or(true);
        for (v, s) in self
            .cdr
            .states
            .iter()
            .enumerate()
            .filter(|(v, _)| active(*v))
        {
            for ((topic, data), due) in Topic::STATE.into_iter().zip(s.each()).zip(due) {
                if due {
                    put(topic, v, t, data);
                }
            }
        }
    }
}

/// A receiver of frames. Besides each frame, a sink hears of a vehicle spawned mid-session,
/// tells what it knows for /diagnostics, and is closed with the session's summary.
pub trait Sink {
    fn frame(&mut self, f: &Frame<'_>);

    /// A vehicle spawned mid-session, with its topics (before the first frame that holds it);
    /// `Err`: why this sink will not carry it.
    fn add_vehicle(&mut self, _topics: &Topics) -> Result<(), String> {
        Ok(())
    }

    /// What this sink reports for /diagnostics (the recorder's figures, the queue drops).
    fn health<'s>(&'s self, _h: &mut Health<'s>) {}

    /// The session is over: `summary` is its closing statistics (`quadsim.stats`).
    fn close(&mut self, _summary: &BTreeMap<String, String>) {}
}

/// The engine's current tick, stepped and recorded but not published (offline runs, the re-runs
/// of resim), with the `inputs` it took at boundary `at`: encoded once into `cdr`, then handed
/// to `sink` as one frame.
pub fn record_tick(
    sink: &mut dyn Sink,
    engine: &Engine,
    cdr: &mut Encoded,
    inputs: &Inputs,
    at: u64,
) {
    let out = engine.output();
    cdr.encode(&out, None);
    sink.frame(&Frame {
        out: &out,
        stepped: true,
        publish: false,
        inputs,
        inputs_tick: at,
        inputs_at: engine.stamp(at),
        cdr,
    });
}

/// One recorded message: (topic, vehicle, log time [ns], CDR).
pub type Collected = (Topic, usize, u64, Vec<u8>);

/// Keeps every frame's messages in memory, in the order a recording would hold them.
#[derive(Debug, Default)]
pub struct Collector {
    pub messages: Vec<Collected>,
    /// Only these topics (all when empty).
    pub only: Vec<Topic>,
}

impl Collector {
    /// A collector of the four state topics.
    pub fn state() -> Self {
        Collector {
            messages: Vec::new(),
            only: Topic::STATE.to_vec(),
        }
    }
}

impl Sink for Collector {
    fn frame(&mut self, f: &Frame<'_>) {
        let (only, messages) = (&self.only, &mut self.messages);
        f.each(&mut Vec::new(), |topic, v, t, data| {
            if only.is_empty() || only.contains(&topic) {
                messages.push((topic, v, t.nanos(), data.to_vec()));
            }
        });
    }
}
