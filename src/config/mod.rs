//! Node configuration: YAML in the ROS 2 params-file shape (`quadsim: ros__parameters: ...`),
//! parsed strictly (unknown keys are errors naming their path) and validated separately (errors
//! name the key and the rule). Every key has a documented default; `config/default.yaml` spells
//! them all out and is embedded in the binary.

mod validate;

use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::Path;

use crate::control::RateControllerParams;
use crate::dynamics::{Airframe, Integrator};
use crate::mixer::MotorParams;
use crate::sensors::ImuParams;
use crate::sim::SimParams;
use crate::yaml::{parse_strict, ParseError, Violations};

/// The embedded default configuration (`config/default.yaml`).
pub const DEFAULT_YAML: &str = include_str!("../../config/default.yaml");

/// The node's name: the params-file section it reads.
pub const NODE_NAME: &str = "quadsim";

/// Config key `ground`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GroundParams {
    /// A flat ground at z = 0: the vehicle cannot pass below it, rests on it and reports landed.
    /// Default true.
    pub enabled: bool,
}

impl Default for GroundParams {
    fn default() -> Self {
        GroundParams { enabled: true }
    }
}

/// Everything under `ros__parameters`. Defaults are those of `config/default.yaml`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Config {
    /// Simulation and publishing rate [Hz]: one tick, one step, one state message per topic.
    /// Default 1000.
    pub rate_hz: f64,
    /// `rk4` (default) or `euler` (the seed's).
    pub integrator: Integrator,
    /// Gravity [m/s²], along −z (world). Default 9.81.
    pub gravity: f64,
    /// Seed of the only random source (IMU noise). Default 0.
    pub seed: u64,
    pub airframe: Airframe,
    pub motors: MotorParams,
    pub ground: GroundParams,
    pub rate_controller: RateControllerParams,
    pub imu: ImuParams,
}

impl Default for Config {
    fn default() -> Self {
        Config {
            rate_hz: 1000.0,
            integrator: Integrator::Rk4,
            gravity: 9.81,
            seed: 0,
            airframe: Airframe::default(),
            motors: MotorParams::default(),
            ground: GroundParams::default(),
            rate_controller: RateControllerParams::default(),
            imu: ImuParams::default(),
        }
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct NodeSection {
    #[serde(rename = "ros__parameters")]
    params: Config,
}

/// A configuration that cannot be used.
/// (The wrapped errors are part of the message, not a `source()`: nothing prints twice.)
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    #[error("cannot read config {path}: {err}")]
    Read { path: String, err: std::io::Error },
    #[error("config: {0}")]
    Parse(ParseError),
    #[error("config: the file needs one top-level section `{NODE_NAME}:` (or `/**:`), found {0}")]
    Section(String),
    #[error("config: invalid values:\n{0}")]
    Invalid(Violations),
}

impl Config {
    /// Parses and validates a params file.
    pub fn from_yaml(text: &str) -> Result<Config, ConfigError> {
        let sections: BTreeMap<String, NodeSection> = parse_strict(text)?;
        let keys: Vec<&String> = sections.keys().collect();
        let ok = |k: &str| k == NODE_NAME || k == "/**" || k.ends_with(&format!("/{NODE_NAME}"));
        if keys.len() != 1 || !ok(keys[0]) {
            return Err(ConfigError::Section(format!("{keys:?}")));
        }
        let config = sections.into_values().next().expect("one section").params;
        config.validate()?;
        Ok(config)
    }

    /// Reads, parses and validates a params file.
    pub fn from_file(path: &Path) -> Result<Config, ConfigError> {
        let text = std::fs::read_to_string(path).map_err(|err| ConfigError::Read {
            path: path.display().to_string(),
            err,
        })?;
        Config::from_yaml(&text)
    }

    /// The embedded `config/default.yaml`.
    pub fn embedded_default() -> Config {
        Config::from_yaml(DEFAULT_YAML).expect("the embedded default config is valid (tested)")
    }

    /// The tick period [ns], rounded to the nearest nanosecond.
    pub fn period_ns(&self) -> u64 {
        (1e9 / self.rate_hz).round() as u64
    }

    /// The tick period [s], exactly as the loop uses it.
    pub fn dt(&self) -> f64 {
        self.period_ns() as f64 * 1e-9
    }

    /// This config as a params file (what the recorder stores, what `resim` re-reads).
    pub fn to_yaml(&self) -> String {
        #[derive(Serialize)]
        struct Out<'a> {
            #[serde(rename = "ros__parameters")]
            params: &'a Config,
        }
        let mut m = BTreeMap::new();
        m.insert(NODE_NAME, Out { params: self });
        serde_saphyr::to_string(&m).expect("a config always serializes")
    }

    /// What the simulator needs from this config.
    pub fn sim_params(&self) -> SimParams {
        SimParams {
            integrator: self.integrator,
            gravity: self.gravity,
            airframe: self.airframe.clone(),
            motors: self.motors.clone(),
            ground: self.ground.enabled,
            rate_controller: self.rate_controller.clone(),
            imu: self.imu.clone(),
            seed: self.seed,
        }
    }
}

impl From<ParseError> for ConfigError {
    fn from(e: ParseError) -> Self {
        ConfigError::Parse(e)
    }
}

impl From<Violations> for ConfigError {
    fn from(v: Violations) -> Self {
        ConfigError::Invalid(v)
    }
}

#[cfg(test)]
mod tests;
