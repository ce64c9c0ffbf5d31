//! What a node session did, counted from its frames (the engine keeps no history): the
//! failsafe transitions for the exit summary, and the input events by kind, for the closing
//! `quadsim.stats` record that `quadsim info` shows. A summary only: the recording's input
//! stream, not this, is what `resim` replays.

use std::collections::BTreeMap;

use crate::engine::{Event, FailsafeChange, Input};
use crate::ros::inputs::kind_name;
use crate::sink::{Frame, Sink};

#[derive(Debug, Default)]
pub struct Summary {
    failsafe_changes: Vec<FailsafeChange>,
    /// Input events but the commands, by kind.
    inputs: BTreeMap<&'static str, u64>,
}

impl Summary {
    pub fn failsafe_changes(&self) -> &[FailsafeChange] {
        &self.failsafe_changes
    }

    /// `failsafe_changes` (`tick:Engaged`, `tick:Cleared:vehicle` for vehicles past 0) and
    /// `input_events` (`kind:count` for each kind seen), for `quadsim.stats`.
    pub fn stats(&self) -> [(String, String); 2] {
        let join = |xs: Vec<String>| xs.join(",");
        let failsafe = self.failsafe_changes.iter().map(|f| match f.vehicle {
            0 => format!("{}:{:?}", f.tick, f.event),
            v => format!("{}:{:?}:{v}", f.tick, f.event),
        });
        let inputs = self.inputs.iter().map(|(k, n)| format!("{k}:{n}"));
        [
            ("failsafe_changes".into(), join(failsafe.collect())),
            ("input_events".into(), join(inputs.collect())),
        ]
    }
}

impl Sink for Summary {
    fn frame(&mut self, f: &Frame<'_>) {
        for input in &f.inputs.events {
            if !matches!(input, Input::Command(_)) {
                *self.inputs.entry(kind_name(input)).or_default() += 1;
            }
        }
        for ev in f.out.events {
            if let Event::Failsafe { vehicle, event } = *ev {
                self.failsafe_changes.push(FailsafeChange {
                    tick: f.inputs_tick,
                    vehicle,
                    event,
                });
            }
        }
    }
}
