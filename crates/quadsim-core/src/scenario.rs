//! Scenario files for offline runs (DESIGN §6): a duration, an optional initial state, and a list
//! of timed commands, each held from its `t` until the next. Parsed strictly, validated with
//! errors that name the key.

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
}

/// A command that takes effect at `t`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TimedCommand {
    pub t: SimTime,
    pub command: Command,
}

/// A validated scenario.
#[derive(Clone, Debug, PartialEq)]
pub struct Scenario {
    pub duration: SimTime,
    pub initial: RigidBody,
    /// Strictly increasing in `t`, all within `[0, duration]`.
    pub commands: Vec<TimedCommand>,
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

        let mut prev: Option<f64> = None;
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
                if let Some(p) = prev {
                    c.check(
                        e.t > p,
                        format!("{key}.t"),
                        format_args!(
                            "times must increase: {} is not after commands[{}].t = {p}",
                            e.t,
                            i - 1
                        ),
                    );
                    c.check(
                        e.t <= p || ns(e.t) > ns(p),
                        format!("{key}.t"),
                        format_args!(
                            "times must increase by at least 1 ns: {} s and commands[{}].t = \
                             {p} s are the same nanosecond",
                            e.t,
                            i - 1
                        ),
                    );
                }
                prev = Some(e.t);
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
