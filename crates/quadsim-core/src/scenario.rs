//! Scenario files for offline runs (docs/scenarios.md): a duration, an optional initial state,
//! and a list of timed commands, each held from its `t` until the next. A command is for every
//! vehicle, or (`vehicle: quad3`) for one of a fleet. Parsed strictly, validated with errors that
//! name the key.

use nalgebra::{Quaternion, Vector3};
use serde::{Deserialize, Serialize};

use crate::command::{Command, Mode};
use crate::dynamics::RigidBody;
use crate::keypath::{parse_strict, Checker, ParseError, Violations};
use crate::time::SimTime;

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct ScenarioFile {
    duration: f64,
    #[serde(default)]
    initial_state: InitialState,
    #[serde(default)]
    commands: Vec<CommandEntry>,
}

/// `initial_state` (in scenarios and in the node's config): every field optional; defaults: at
/// the origin, level, at rest.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct InitialState {
    /// [m], world.
    pub position: [f64; 3],
    /// `[w, x, y, z]`, body → world, unit norm.
    pub orientation: [f64; 4],
    /// [m/s], world.
    pub velocity: [f64; 3],
    /// [rad/s], body.
    pub body_rates: [f64; 3],
}

impl Default for InitialState {
    fn default() -> Self {
        InitialState {
            position: [0.0; 3],
            orientation: [1.0, 0.0, 0.0, 0.0],
            velocity: [0.0; 3],
            body_rates: [0.0; 3],
        }
    }
}

impl InitialState {
    /// Adds the violations of this state, keys under `prefix`.
    pub fn check(&self, c: &mut Checker, prefix: &str) {
        let groups: [(&str, &[f64]); 4] = [
            ("position", &self.position),
            ("orientation", &self.orientation),
            ("velocity", &self.velocity),
            ("body_rates", &self.body_rates),
        ];
        for (name, xs) in groups {
            for (i, x) in xs.iter().enumerate() {
                c.finite(&format!("{prefix}.{name}[{i}]"), *x);
            }
        }
        let norm = self.quaternion().norm();
        c.check(
            norm.is_nan() || (norm - 1.0).abs() <= 1e-6,
            format!("{prefix}.orientation"),
            format_args!("must be a unit quaternion [w, x, y, z] (norm {norm})"),
        );
    }

    fn quaternion(&self) -> Quaternion<f64> {
        let [w, x, y, z] = self.orientation;
        Quaternion::new(w, x, y, z)
    }

    /// The rigid-body state (orientation renormalized); call after [`InitialState::check`].
    pub fn body(&self) -> RigidBody {
        RigidBody {
            p: Vector3::from(self.position),
            q: self.quaternion().normalize(),
            v: Vector3::from(self.velocity),
            w: Vector3::from(self.body_rates),
        }
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct CommandEntry {
    t: f64,
    mode: Mode,
    u: Vec<f64>,
    #[serde(default)]
    vehicle: Option<String>,
}

/// A command that takes effect at `t`, for `vehicle` (by name; `None`: every vehicle).
#[derive(Clone, Debug, PartialEq)]
pub struct TimedCommand {
    pub t: SimTime,
    pub command: Command,
    pub vehicle: Option<String>,
}

/// A validated scenario.
#[derive(Clone, Debug, PartialEq)]
pub struct Scenario {
    pub duration: SimTime,
    pub initial: RigidBody,
    /// In order of `t` (strictly increasing for each vehicle, and for the commands to all),
    /// all within `[0, duration]`.
    pub commands: Vec<TimedCommand>,
}

impl Scenario {
    /// Checks that every command's vehicle is one of `names` (the fleet's).
    pub fn check_vehicles(&self, names: &[String]) -> Result<(), ScenarioError> {
        let mut c = Checker::default();
        for (i, tc) in self.commands.iter().enumerate() {
            if let Some(v) = &tc.vehicle {
                c.check(
                    names.contains(v),
                    format!("commands[{i}].vehicle"),
                    format_args!("no vehicle is named {v:?} (the fleet: {names:?})"),
                );
            }
        }
        Ok(c.finish()?)
    }
}

/// (The wrapped errors are part of the message, not a `source()`: nothing prints twice.)
#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    /// The file could not be read (`quadsim::files` reads files; the core only parses).
    #[error("cannot read scenario {path}: {err}")]
    Read { path: String, err: std::io::Error },
    #[error("scenario: {0}")]
    Parse(ParseError),
    #[error("scenario: invalid values:\n{0}")]
    Invalid(Violations),
}

/// Longest scenario accepted [s] (one day of sim time).
const MAX_DURATION: f64 = 86_400.0;

impl Scenario {
    pub fn from_yaml(text: &str) -> Result<Scenario, ScenarioError> {
        let f: ScenarioFile = parse_strict(text)?;
        let mut c = Checker::default();
        // Times are kept in whole nanoseconds: the rules hold for the rounded values too.
        let ns = |s: f64| SimTime::from_secs_f64(s).map_or(0, SimTime::nanos);
        if c.finite("duration", f.duration) {
            let in_range = f.duration > 0.0 && f.duration <= MAX_DURATION;
            c.check(
                in_range,
                "duration",
                format_args!("must be > 0 and <= {MAX_DURATION} s (got {})", f.duration),
            );
            c.check(
                !in_range || ns(f.duration) > 0,
                "duration",
                format_args!("must be at least 1 ns (got {} s)", f.duration),
            );
        }
        f.initial_state.check(&mut c, "initial_state");

        // The last time of each target (a vehicle, or all), and of any command.
        let mut last: Vec<(Option<&str>, usize, f64)> = Vec::new();
        let mut any: Option<(usize, f64)> = None;
        for (i, e) in f.commands.iter().enumerate() {
            let key = format!("commands[{i}]");
            if c.finite(&format!("{key}.t"), e.t) {
                c.check(
                    e.t >= 0.0 && e.t <= f.duration,
                    format!("{key}.t"),
                    format_args!(
                        "must be within [0, duration = {}] (got {})",
                        f.duration, e.t
                    ),
                );
                if let Some((j, p)) = any {
                    c.check(
                        e.t >= p,
                        format!("{key}.t"),
                        format_args!(
                            "times must increase: {} is before commands[{j}].t = {p}",
                            e.t
                        ),
                    );
                }
                let target = e.vehicle.as_deref();
                if let Some(&(_, j, p)) = last.iter().find(|(v, _, _)| *v == target) {
                    c.check(
                        e.t != p,
                        format!("{key}.t"),
                        format_args!(
                            "times must increase: {} is not after commands[{j}].t = {p}",
                            e.t
                        ),
                    );
                    c.check(
                        e.t <= p || ns(e.t) > ns(p),
                        format!("{key}.t"),
                        format_args!(
                            "times must increase by at least 1 ns: {} s and commands[{j}].t = \
                             {p} s are the same nanosecond",
                            e.t
                        ),
                    );
                }
                last.retain(|(v, _, _)| *v != target);
                last.push((target, i, e.t));
                any = Some((i, e.t));
            }
            c.check(
                e.u.len() == 4,
                format!("{key}.u"),
                format_args!("must have 4 numbers (got {})", e.u.len()),
            );
            for (j, x) in e.u.iter().enumerate() {
                c.finite(&format!("{key}.u[{j}]"), *x);
            }
        }
        c.finish()?;

        let duration = SimTime::from_secs_f64(f.duration).expect("validated");
        let commands = f
            .commands
            .iter()
            .map(|e| TimedCommand {
                t: SimTime::from_secs_f64(e.t).expect("validated"),
                command: Command::new(e.mode, [e.u[0], e.u[1], e.u[2], e.u[3]]),
                vehicle: e.vehicle.clone(),
            })
            .collect();
        Ok(Scenario {
            duration,
            initial: f.initial_state.body(),
            commands,
        })
    }
}

impl From<ParseError> for ScenarioError {
    fn from(e: ParseError) -> Self {
        ScenarioError::Parse(e)
    }
}

impl From<Violations> for ScenarioError {
    fn from(v: Violations) -> Self {
        ScenarioError::Invalid(v)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn design_example_parses() {
        let s = Scenario::from_yaml(
            "duration: 10.0\ninitial_state: {position: [0, 0, 2]}\ncommands:\n\
             - {t: 0.0, mode: mixer, u: [9.86, 0, 0, 0]}\n\
             - {t: 1.0, mode: mixer, u: [9.86, 0, 0, 10]}\n",
        )
        .unwrap();
        assert_eq!(s.duration.nanos(), 10_000_000_000);
        assert_eq!(s.initial.p, Vector3::new(0.0, 0.0, 2.0));
        assert_eq!(s.initial.q, Quaternion::identity());
        assert_eq!(s.commands.len(), 2);
        assert_eq!(s.commands[1].t.nanos(), 1_000_000_000);
        assert_eq!(
            s.commands[1].command,
            Command::new(Mode::Mixer, [9.86, 0.0, 0.0, 10.0])
        );
    }

    #[test]
    fn scenario_rejects_duration_that_rounds_to_zero_ns() {
        // Found by fuzz/ (scenario_yaml): 5e-324 s is > 0, and 0 ns once rounded: a scenario of
        // no time at all was accepted.
        for d in ["5e-324", "4e-10"] {
            let e = Scenario::from_yaml(&format!("duration: {d}\n"))
                .unwrap_err()
                .to_string();
            assert!(e.contains("duration: must be at least 1 ns"), "{e}");
        }
        assert_eq!(
            Scenario::from_yaml("duration: 6e-10\n")
                .unwrap()
                .duration
                .nanos(),
            1
        );
    }

    #[test]
    fn scenario_rejects_command_times_that_round_to_the_same_ns() {
        // Increasing as f64, equal as nanoseconds: the promise "strictly increasing" broke.
        let e = Scenario::from_yaml(
            "duration: 1.0\ncommands:\n- {t: 0.5, mode: rates, u: [0, 0, 0, 0]}\n\
             - {t: 0.5000000000001, mode: rates, u: [0, 0, 0, 0]}\n",
        )
        .unwrap_err()
        .to_string();
        assert!(
            e.contains("commands[1].t: times must increase by at least 1 ns"),
            "{e}"
        );
    }

    #[test]
    fn commands_name_their_vehicle_and_times_increase_per_vehicle() {
        let s = Scenario::from_yaml(
            "duration: 1.0\ncommands:\n- {t: 0.0, mode: rates, u: [9.81, 0, 0, 0]}\n\
             - {t: 0.5, mode: rates, u: [12, 0, 0, 0], vehicle: quad7}\n\
             - {t: 0.5, mode: rates, u: [9.81, 0, 0, 1], vehicle: quad2}\n",
        )
        .unwrap();
        assert_eq!(s.commands[0].vehicle, None);
        assert_eq!(s.commands[2].vehicle.as_deref(), Some("quad2"));
        let names: Vec<String> = (0..8).map(|i| format!("quad{i}")).collect();
        s.check_vehicles(&names).unwrap();
        let e = s.check_vehicles(&names[..3]).unwrap_err().to_string();
        assert!(
            e.contains("commands[1].vehicle: no vehicle is named \"quad7\""),
            "{e}"
        );
        // The same vehicle twice at one time, or time going back: refused.
        for (cmds, want) in [
            ("- {t: 0.5, mode: rates, u: [0, 0, 0, 0], vehicle: a}\n- {t: 0.5, mode: rates, u: [0, 0, 0, 0], vehicle: a}\n", "commands[1].t: times must increase: 0.5 is not after commands[0].t"),
            ("- {t: 0.5, mode: rates, u: [0, 0, 0, 0], vehicle: a}\n- {t: 0.2, mode: rates, u: [0, 0, 0, 0], vehicle: b}\n", "commands[1].t: times must increase: 0.2 is before commands[0].t"),
        ] {
            let e = Scenario::from_yaml(&format!("duration: 1.0\ncommands:\n{cmds}"))
                .unwrap_err()
                .to_string();
            assert!(e.contains(want), "{e}");
        }
    }

    #[test]
    fn all_violations_are_reported_together() {
        let e = Scenario::from_yaml(
            "duration: 1.0\ncommands:\n- {t: 0.5, mode: rates, u: [1, 2, 3]}\n\
             - {t: 0.2, mode: motors, u: [1, 2, 3, .nan]}\n",
        )
        .unwrap_err()
        .to_string();
        assert!(
            e.contains("commands[0].u: must have 4 numbers (got 3)"),
            "{e}"
        );
        assert!(e.contains("commands[1].t: times must increase"), "{e}");
        assert!(
            e.contains("commands[1].u[3]: must be a finite number"),
            "{e}"
        );
    }
}
