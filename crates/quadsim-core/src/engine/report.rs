//! /diagnostics: the engine's counters and what the driver and its sinks report ([`Health`]),
//! as one `diagnostic_msgs/DiagnosticStatus`, updated in place.

use std::fmt::Write as _;

use super::vehicle::Vehicle;
use super::EngineCounters;
use crate::config::ClockMode;
use crate::msg::{DiagnosticArray, DiagnosticStatus, Header, KeyValue};
use crate::time::Stamp;

/// What the recorder reports.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RecorderHealth<'a> {
    pub written: u64,
    pub dropped: u64,
    pub bytes: u64,
    pub failed: bool,
    /// Why it failed ("" while it has not).
    pub error: &'a str,
}

/// What only the driver and its sinks know, for /diagnostics. `window` figures cover the ticks
/// since the previous report.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Health<'a> {
    pub lateness_p50_ns: u64,
    pub lateness_p99_ns: u64,
    pub lateness_max_ns: u64,
    pub late_window: u64,
    pub late_session: u64,
    pub lateness_p99_session_ns: u64,
    pub skipped: u64,
    pub publish_dropped: u64,
    pub command_dropped: u64,
    pub recorder: RecorderHealth<'a>,
}

const KEYS: [&str; 21] = [
    "clock",
    "ticks",
    "lateness p50 us",
    "lateness p99 us",
    "lateness max us",
    "late ticks (window)",
    "late ticks (session)",
    "lateness p99 us (session)",
    "skipped publications",
    "commands accepted",
    "commands rejected",
    "failsafe",
    "failsafe engagements",
    "publish queue dropped",
    "command queue dropped",
    "recorder messages written",
    "recorder messages dropped",
    "recorder bytes",
    "recorder failed",
    "recorder error",
    "non-finite states",
];

/// The keys of each vehicle's status in a fleet.
const VEHICLE_KEYS: [&str; 5] = [
    "commands accepted",
    "commands rejected",
    "failsafe",
    "failsafe engagements",
    "landed",
];

fn status(name: String, hardware_id: &str, keys: &[&str]) -> DiagnosticStatus {
    DiagnosticStatus {
        level: DiagnosticStatus::OK,
        name,
        message: String::with_capacity(64),
        hardware_id: hardware_id.into(),
        values: keys
            .iter()
            .map(|k| KeyValue {
                key: (*k).into(),
                value: String::with_capacity(32),
            })
            .collect(),
    }
}

/// Sets `s`'s level and message, empties its values and returns a writer of each value in
/// turn, in place (no allocation once the strings have grown; writing to a String cannot fail).
fn refill<'s>(
    s: &'s mut DiagnosticStatus,
    level: u8,
    message: &str,
) -> impl FnMut(std::fmt::Arguments<'_>) + 's {
    s.level = level;
    s.message.clear();
    s.message.push_str(message);
    let mut values = s.values.iter_mut().map(|kv| {
        kv.value.clear();
        &mut kv.value
    });
    move |a| {
        if let Some(v) = values.next() {
            let _ = v.write_fmt(a);
        }
    }
}

fn vehicle_status(node_name: &str, vehicle: &str) -> DiagnosticStatus {
    status(
        format!("{node_name}: vehicle {vehicle}"),
        vehicle,
        &VEHICLE_KEYS,
    )
}

pub(super) struct Report {
    /// The node's status, then one per vehicle in a fleet.
    msg: DiagnosticArray,
    /// The vehicle of each status after the node's.
    slots: Vec<usize>,
    clock: &'static str,
    /// `non_finite` at the previous report (a new one since is an error).
    non_finite_reported: u64,
}

impl Report {
    /// The node's status, and one per vehicle named in `vehicles` (none without a fleet).
    pub(super) fn new<'a>(
        node_name: &str,
        clock: ClockMode,
        vehicles: impl Iterator<Item = &'a str>,
    ) -> Self {
        let mut statuses = vec![status(format!("{node_name}: simulation"), "quadsim", &KEYS)];
        statuses.extend(vehicles.map(|v| vehicle_status(node_name, v)));
        Report {
            slots: (0..statuses.len() - 1).collect(),
            msg: DiagnosticArray {
                header: Header::default(),
                status: statuses,
            },
            clock: match clock {
                ClockMode::Realtime => "realtime",
                ClockMode::Lockstep => "lockstep",
                ClockMode::Fast => "fast",
            },
            non_finite_reported: 0,
        }
    }

    /// A status for vehicle `slot` (spawned).
    pub(super) fn add_vehicle(&mut self, node_name: &str, name: &str, slot: usize) {
        self.msg.status.push(vehicle_status(node_name, name));
        self.slots.push(slot);
    }

    /// No more status for vehicle `slot` (deleted).
    pub(super) fn remove_vehicle(&mut self, slot: usize) {
        if let Some(i) = self.slots.iter().position(|&s| s == slot) {
            self.slots.remove(i);
            self.msg.status.remove(i + 1);
        }
    }

    pub(super) fn message(&self) -> &DiagnosticArray {
        &self.msg
    }

    pub(super) fn update(
        &mut self,
        stamp: Stamp,
        c: &EngineCounters,
        engaged: bool,
        halted: bool,
        h: &Health<'_>,
        vehicles: &[Vehicle],
    ) -> &DiagnosticArray {
        let us = |ns: u64| ns as f64 / 1000.0;
        let r = &h.recorder;
        let new_non_finite = c.non_finite > self.non_finite_reported;
        self.non_finite_reported = c.non_finite;
        let (level, message) = if halted {
            (DiagnosticStatus::ERROR, "stopped: non-finite state")
        } else if r.failed {
            (
                DiagnosticStatus::ERROR,
                "recorder failed (see recorder error)",
            )
        } else if new_non_finite {
            (DiagnosticStatus::ERROR, "non-finite state: vehicle reset")
        } else if engaged {
            (DiagnosticStatus::WARN, "failsafe engaged")
        } else if r.dropped > 0 || h.late_window > 0 {
            (DiagnosticStatus::WARN, "late ticks or dropped messages")
        } else {
            (DiagnosticStatus::OK, "running")
        };
        self.msg.header.stamp = stamp.into();
        let Some(s) = self.msg.status.first_mut() else {
            return &self.msg;
        };
        {
            // The order is KEYS'.
            let mut put = refill(s, level, message);
            put(format_args!("{}", self.clock));
            put(format_args!("{}", c.ticks));
            put(format_args!("{:.1}", us(h.lateness_p50_ns)));
            put(format_args!("{:.1}", us(h.lateness_p99_ns)));
            put(format_args!("{:.1}", us(h.lateness_max_ns)));
            put(format_args!("{}", h.late_window));
            put(format_args!("{}", h.late_session));
            put(format_args!("{:.1}", us(h.lateness_p99_session_ns)));
            put(format_args!("{}", h.skipped));
            put(format_args!("{}", c.accepted));
            put(format_args!("{}", c.rejected));
            put(format_args!("{}", if engaged { "engaged" } else { "ok" }));
            put(format_args!("{}", c.failsafe_engaged));
            put(format_args!("{}", h.publish_dropped));
            put(format_args!("{}", h.command_dropped));
            put(format_args!("{}", r.written));
            put(format_args!("{}", r.dropped));
            put(format_args!("{}", r.bytes));
            put(format_args!("{}", r.failed));
            put(format_args!("{}", r.error));
            put(format_args!("{}", c.non_finite));
        }
        let each = self.slots.iter().filter_map(|&v| vehicles.get(v));
        for (s, v) in self.msg.status.iter_mut().skip(1).zip(each) {
            let engaged = v.engaged();
            let (level, message) = match engaged {
                true => (DiagnosticStatus::WARN, "failsafe engaged"),
                false => (DiagnosticStatus::OK, "running"),
            };
            // The order is VEHICLE_KEYS'.
            let mut put = refill(s, level, message);
            let n = v.counts;
            put(format_args!("{}", n.accepted));
            put(format_args!("{}", n.rejected));
            put(format_args!("{}", if engaged { "engaged" } else { "ok" }));
            put(format_args!("{}", n.failsafe_engaged));
            put(format_args!("{}", v.last().landed));
        }
        &self.msg
    }
}
