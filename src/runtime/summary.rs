//! What a node session did, counted from its frames (the engine keeps no history): the
//! failsafe transitions for the exit summary, the resets (asked for, or after a non-finite
//! state) and the input events by kind, for the closing `quadsim.stats` record that
//! `quadsim info` shows. A summary only: the recording's input
//! stream, not this, is what `resim` replays.

use std::collections::BTreeMap;

use crate::engine::{Event, FailsafeChange, Input};
use crate::ros::inputs::kind_name;
use crate::sink::{Frame, Sink};

#[derive(Debug, Default)]
pub struct Summary {
    failsafe_changes: Vec<FailsafeChange>,
    /// (tick, vehicle) of every reset: at the boundary it was applied at, or at the tick of a
    /// non-finite state.
    resets: Vec<(u64, usize)>,
    /// Input events but the commands, by kind.
    inputs: BTreeMap<&'static str, u64>,
    /// Spawns (`tick:spawn:vehicle:name:<the 13 numbers of its initial state>`) and deletions
    /// (`tick:delete:vehicle`), in order.
    fleet_changes: Vec<String>,
}

impl Summary {
    pub fn failsafe_changes(&self) -> &[FailsafeChange] {
        &self.failsafe_changes
    }

    /// `failsafe_changes` (`tick:Engaged`, `tick:Cleared:vehicle` for vehicles past 0),
    /// `reset_ticks` (`tick` for vehicle 0, `tick:vehicle` for the others), `input_events`
    /// (`kind:count` for each kind seen) and `fleet_changes`, for `quadsim.stats`.
    pub fn stats(&self) -> [(String, String); 4] {
        let join = |xs: Vec<String>| xs.join(",");
        let failsafe = self.failsafe_changes.iter().map(|f| match f.vehicle {
            0 => format!("{}:{:?}", f.tick, f.event),
            v => format!("{}:{:?}:{v}", f.tick, f.event),
        });
        let resets = self.resets.iter().map(|&(tick, v)| match v {
            0 => tick.to_string(),
            v => format!("{tick}:{v}"),
        });
        let inputs = self.inputs.iter().map(|(k, n)| format!("{k}:{n}"));
        [
            ("failsafe_changes".into(), join(failsafe.collect())),
            ("reset_ticks".into(), join(resets.collect())),
            ("input_events".into(), join(inputs.collect())),
            ("fleet_changes".into(), self.fleet_changes.join(";")),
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
        let k = f.inputs_tick;
        // The spawns of the boundary, in order: the k-th `Spawned` event is the k-th of them.
        let mut spawns = f.inputs.events.iter().filter_map(|i| match i {
            Input::Spawn { name, initial } => Some((name, initial)),
            _ => None,
        });
        for ev in f.out.events {
            match *ev {
                Event::Failsafe { vehicle, event } => self.failsafe_changes.push(FailsafeChange {
                    tick: k,
                    vehicle,
                    event,
                }),
                Event::Reset { vehicle: Some(v) } => self.resets.push((k, v)),
                Event::Reset { vehicle: None } => {
                    let active = f.out.active.iter().enumerate().filter(|(_, a)| **a);
                    self.resets.extend(active.map(|(v, _)| (k, v)));
                }
                Event::NonFinite {
                    vehicle,
                    reset: true,
                } => self.resets.push((f.out.tick, vehicle)),
                Event::Spawned { vehicle } => {
                    if let Some((name, initial)) = spawns.next() {
                        let body: Vec<String> = initial
                            .to_array()
                            .iter()
                            .map(|x| format!("{x:?}"))
                            .collect();
                        let body = body.join(" ");
                        self.fleet_changes
                            .push(format!("{k}:spawn:{vehicle}:{name}:{body}"));
                    }
                }
                Event::Deleted { vehicle } => {
                    self.fleet_changes.push(format!("{k}:delete:{vehicle}"))
                }
                _ => {}
            }
        }
    }
}
