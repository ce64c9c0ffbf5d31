//! The `quadsim` metadata record of a recording as `quadsim info` tells it: which command made
//! the session (`quadsim run`, or an offline `quadsim sim` with its scenario), its node and clock,
//! the ROS remaps it was given and the config keys it did not leave at their defaults.
//! Recordings made before a key was written read too: what is not there is not shown.

use std::collections::BTreeMap;
use std::fmt;

use crate::config::Config;
use crate::scenario::Scenario;

/// The `quadsim` metadata record.
pub(super) struct Meta<'a>(pub &'a BTreeMap<String, String>);

/// `ns` in seconds, as short as it is exact: `0.6`, `10`, `0.000001`.
fn seconds(ns: u64) -> String {
    let frac = format!("{:09}", ns % 1_000_000_000);
    let frac = frac.trim_end_matches('0');
    match frac {
        "" => format!("{}", ns / 1_000_000_000),
        f => format!("{}.{f}", ns / 1_000_000_000),
    }
}

/// `[0, 0, 2]`: each number as short as it reads back.
fn vector(xs: &[f64]) -> String {
    let each: Vec<String> = xs.iter().map(f64::to_string).collect();
    format!("[{}]", each.join(", "))
}

/// An error on one line (a list of invalid values comes one a line).
fn one_line(e: impl fmt::Display) -> String {
    e.to_string().replace('\n', "; ")
}

impl Meta<'_> {
    fn get(&self, key: &str) -> Option<&str> {
        self.0.get(key).map(String::as_str)
    }

    /// A recording of `quadsim sim`.
    pub fn is_sim(&self) -> bool {
        self.get("mode") == Some("sim")
    }

    /// What made the session, then its node, clock, period and seed (those recorded).
    pub fn write_session(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let what = match self.get("mode") {
            Some("sim") => "`quadsim sim` (an offline run)".to_string(),
            Some("run") => "`quadsim run`".to_string(),
            Some(m) => format!("mode {m}"),
            None => "mode not recorded".to_string(),
        };
        let mut parts = Vec::new();
        if let Some(node) = self.get("node") {
            parts.push(format!("node {node}"));
        }
        // An offline run has no other clock (recordings before `clock: offline` included).
        let clock = if self.is_sim() {
            Some("offline")
        } else {
            self.get("clock")
        };
        if let Some(clock) = clock {
            parts.push(format!("clock: {clock}"));
        }
        if let Some(p) = self.get("period_ns") {
            parts.push(format!("period {p} ns"));
        }
        if let Some(seed) = self.get("seed") {
            parts.push(format!("seed {seed}"));
        }
        writeln!(f, "session:   {what}: {}", parts.join(", "))
    }

    /// An offline run's scenario: its name, duration and number of commands, and the state it
    /// starts from.
    pub fn write_scenario(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let Some(text) = self.get("scenario") else {
            return writeln!(f, "scenario:  not recorded");
        };
        let name = self.get("scenario_name").unwrap_or("(no name recorded)");
        let s = match Scenario::from_yaml(text) {
            Ok(s) => s,
            Err(e) => {
                return writeln!(
                    f,
                    "scenario:  {name}: recorded, but it does not read ({})",
                    one_line(e)
                )
            }
        };
        let n = s.commands.len();
        let commands = if n == 1 { "command" } else { "commands" };
        let secs = seconds(s.duration.nanos());
        writeln!(f, "scenario:  {name}: {secs} s, {n} {commands}")?;
        let b = &s.initial;
        let q = [b.q.w, b.q.i, b.q.j, b.q.k];
        writeln!(
            f,
            "initial:   position {} m, attitude {} (w, x, y, z), velocity {} m/s, body rates {} rad/s",
            vector(b.p.as_slice()),
            vector(&q),
            vector(b.v.as_slice()),
            vector(b.w.as_slice())
        )
    }

    /// The ROS remaps the session was given (`from:=to` lines), if any.
    pub fn write_remaps(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let rules: Vec<&str> = self
            .get("remaps")
            .map(|r| r.lines().filter(|l| !l.is_empty()).collect())
            .unwrap_or_default();
        for (i, rule) in rules.iter().enumerate() {
            let label = if i == 0 { "remaps:" } else { "" };
            writeln!(f, "{label:11}{rule}")?;
        }
        Ok(())
    }

    /// The config keys that differ from the embedded default (`full`: then the whole recorded
    /// config).
    pub fn write_config(&self, f: &mut fmt::Formatter<'_>, full: bool) -> fmt::Result {
        let Some(text) = self.get("config") else {
            return writeln!(f, "config:    not recorded");
        };
        match Config::from_yaml(text) {
            Ok(c) => write_differences(f, &c)?,
            Err(e) => writeln!(
                f,
                "config:    recorded, but this version does not read it ({}); --full prints it",
                one_line(e)
            )?,
        }
        if full {
            writeln!(f, "recorded config:")?;
            for line in text.lines() {
                writeln!(f, "  {line}")?;
            }
        }
        Ok(())
    }
}

/// `config: the default`, or the keys of `c` that differ from it, one a line:
/// `airframe.mass: 1.2 (default 0.8)`.
fn write_differences(f: &mut fmt::Formatter<'_>, c: &Config) -> fmt::Result {
    let diff = c.differences(&Config::embedded_default());
    match diff.len() {
        0 => return writeln!(f, "config:    the default"),
        1 => writeln!(f, "config:    1 key differs from the default:")?,
        n => writeln!(f, "config:    {n} keys differ from the default:")?,
    }
    for d in diff {
        let value = d.value.map_or("not set".into(), |v| v.to_string());
        let default = d
            .base
            .map_or("not in the default".into(), |v| format!("default {v}"));
        writeln!(f, "  {}: {value} ({default})", d.key)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn seconds_are_as_short_as_they_are_exact() {
        let shown: Vec<String> = [10_000_000_000, 600_000_000, 1_000, 0]
            .into_iter()
            .map(seconds)
            .collect();
        assert_eq!(shown, ["10", "0.6", "0.000001", "0"]);
        assert_eq!(vector(&[0.0, -1.5, 2.0]), "[0, -1.5, 2]");
    }
}
