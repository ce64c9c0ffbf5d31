//! Where a tick's output goes: the sinks behind one small trait. [`McapSink`] records it,
//! [`DdsSink`] hands it to the DDS thread, [`Collector`] keeps it in memory (tests, `resim`).
//! Every sink gets the same [`Frame`]: the typed output of the engine and the CDR encoded once
//! from it, so the recorder writes exactly the bytes that DDS publishes.

use std::io::{Seek, Write};

use crate::dds::link::LoopEnd;
use crate::engine::{Engine, TickOutput, VehicleCommand};
use crate::os;
use crate::record::{RecorderWatch, SessionLog};
use crate::ros::encoded::Encoded;
use crate::ros::msgs::to_cdr;
use crate::ros::topics::Topic;
use crate::time::Stamp;

/// One tick for the sinks.
pub struct Frame<'a> {
    /// The engine's output (its state is only new when `stepped`).
    pub out: &'a TickOutput<'a>,
    /// Whether the tick stepped (false: a halt, which carries only its /diagnostics).
    pub stepped: bool,
    /// Whether to publish the state (false on ticks skipped to catch up: recorded only).
    pub publish: bool,
    /// The commands this tick took, logged at `commands_at` (the tick they arrived before).
    pub commands: &'a [VehicleCommand],
    pub commands_at: Stamp,
    /// `out` encoded (state, /tf, /clock and /diagnostics as present).
    pub cdr: &'a Encoded,
}

impl Frame<'_> {
    /// Each message of the frame in recording order (parameter changes, commands, state, /tf,
    /// markers, /clock, /diagnostics) with its vehicle (0 for the global topics) and log time; `scratch`
    /// holds each command's CDR in turn. Parameter changes are logged at the tick they took
    /// effect, as the commands are.
    pub fn each(&self, scratch: &mut Vec<u8>, mut put: impl FnMut(Topic, usize, Stamp, &[u8])) {
        if let Some(p) = &self.cdr.parameter_event {
            put(Topic::ParameterEvents, 0, self.commands_at, p);
        }
        for c in self.commands {
            to_cdr(&c.msg, scratch);
            put(Topic::Cmd, c.vehicle, self.commands_at, scratch);
        }
        let t = self.out.stamp;
        if self.stepped {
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
            for (topic, data) in [
                (Topic::Tf, &self.cdr.tf),
                (Topic::Markers, &self.cdr.markers),
                (Topic::Clock, &self.cdr.clock),
            ] {
                if let Some(d) = data {
                    put(topic, 0, t, d);
                }
            }
        }
        if let Some(d) = &self.cdr.diagnostics {
            put(Topic::Diagnostics, 0, t, d);
        }
    }
}

pub trait Sink {
    fn frame(&mut self, f: &Frame<'_>);

    /// The engine's current tick, stepped and recorded but not published (offline runs, the
    /// re-runs of resim): encoded once into `cdr`, then handed over as one frame.
    fn record_tick(
        &mut self,
        engine: &Engine,
        cdr: &mut Encoded,
        commands: &[VehicleCommand],
        commands_at: Stamp,
    ) {
        let out = engine.output();
        cdr.encode(&out, None);
        self.frame(&Frame {
            out: &out,
            stepped: true,
            publish: false,
            commands,
            commands_at,
            cdr,
        });
    }
}

/// When the recorder sink hands its batch to the writer thread.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Flush {
    /// Every `ticks` ticks, without waiting (a full queue drops the batch, counted), closing
    /// the chunk: real time, where a crash loses at most what came after.
    EveryNow { ticks: u64 },
    /// Every `ticks` ticks, waiting for room: sim-time modes, where time waits for the recorder.
    Every { ticks: u64 },
    /// Whenever `messages` are pending, waiting: offline runs.
    Pending { messages: usize },
}

/// The MCAP recorder as a sink.
pub struct McapSink<W: Write + Seek + Send + 'static> {
    pub log: SessionLog<W>,
    flush: Flush,
    failed: bool,
    scratch: Vec<u8>,
}

impl<W: Write + Seek + Send + 'static> McapSink<W> {
    pub fn new(log: SessionLog<W>, flush: Flush) -> Self {
        McapSink {
            log,
            flush,
            failed: false,
            scratch: Vec::new(),
        }
    }

    /// Whether handing over to the writer has failed (it stopped); nothing is recorded after.
    pub fn failed(&self) -> bool {
        self.failed
    }

    pub fn watch(&self) -> RecorderWatch {
        self.log.watch()
    }
}

impl<W: Write + Seek + Send + 'static> Sink for McapSink<W> {
    fn frame(&mut self, f: &Frame<'_>) {
        let log = &mut self.log;
        f.each(&mut self.scratch, |topic, v, t, data| {
            log.push_cdr(topic, v, t, data)
        });
        if self.failed {
            return;
        }
        let tick = f.out.tick;
        let r = match self.flush {
            Flush::EveryNow { ticks } if tick.is_multiple_of(ticks) => self.log.hand_over_now(),
            Flush::Every { ticks } if tick.is_multiple_of(ticks) => self.log.hand_over(),
            Flush::Pending { messages } if self.log.pending() >= messages => self.log.hand_over(),
            _ => Ok(()),
        };
        if r.is_err() {
            self.failed = true;
            log::error!(
                "the recorder failed at tick {tick}; the loop keeps running without recording"
            );
        }
    }
}

/// The DDS thread as a sink: each tick's CDR goes over in a recycled box.
pub struct DdsSink {
    pub link: LoopEnd,
}

impl Sink for DdsSink {
    fn frame(&mut self, f: &Frame<'_>) {
        let state = f.stepped && f.publish;
        let c = f.cdr;
        if state || c.clock.is_some() || c.diagnostics.is_some() || c.parameter_event.is_some() {
            let stamp = f.out.stamp.nanos();
            self.link
                .push_frame(f.cdr, state, stamp, os::monotonic_ns());
        }
        self.link.wake_dds();
    }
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
