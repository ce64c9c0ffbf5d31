//! Node configuration: YAML in the ROS 2 params-file shape (`quadsim: ros__parameters: ...`),
//! parsed strictly (unknown keys are errors naming their path) and validated separately (errors
//! name the key and the rule). Every key has a documented default; `config/default.yaml` spells
//! them all out and is embedded in the binary.

mod diff;
mod fleet;
mod number;
mod overlay;
mod params;
mod validate;

pub use diff::Difference;
pub use fleet::{
    is_ros_token, vehicle_seed, AirframeOverride, FleetParams, InitialStateOverride, Member,
    VehicleOverride, COINCIDE, MAX_FLEET,
};
pub use overlay::{use_sim_time, USE_SIM_TIME};
pub use params::{is_runtime, ParamError, ParamValue, RUNTIME_KEYS};

use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

use crate::command::CommandLimits;
use crate::control::RateControllerParams;
use crate::dynamics::{Airframe, Integrator};
use crate::failsafe::{FailsafeAction, InitialCommand};
use crate::keypath::{parse_strict, ParseError, Violations};
use crate::mixer::MotorParams;
use crate::qos::{Durability, Qos, Reliability};
use crate::scenario::InitialState;
use crate::sensors::ImuParams;
use crate::sim::{NonFinitePolicy, SimParams};

/// The embedded default configuration (`config/default.yaml`).
pub const DEFAULT_YAML: &str = include_str!("../../../../config/default.yaml");

/// The node's name: the params-file section it reads.
pub const NODE_NAME: &str = "quadsim";

/// Whether a params-file section is this node's: `quadsim`, `/**` or `/<ns>/quadsim`.
pub(crate) fn is_node_section(key: &str) -> bool {
    key == NODE_NAME || key == "/**" || key.ends_with(&format!("/{NODE_NAME}"))
}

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

/// How sim time advances in `quadsim run` (config key `clock`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ClockMode {
    /// Paced by the wall clock at `rate_hz` (the default).
    Realtime,
    /// Time advances only when a client calls `~/step`; `/clock` published.
    Lockstep,
    /// As fast as possible; `/clock` published.
    Fast,
}

/// Config key `command`: the `cmd` subscription and its watchdog.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CommandParams {
    /// Seconds of sim time without a valid command before the failsafe acts. Default 0.5.
    pub timeout: f64,
    /// `hover` (default), `cut` or `hold`.
    pub failsafe: FailsafeAction,
    /// Before the first command: `idle` (default: motors off, resting on the ground) or `hover`.
    pub initial: InitialCommand,
    /// Commands beyond these bounds are rejected and counted.
    pub limits: CommandLimits,
}

impl Default for CommandParams {
    fn default() -> Self {
        CommandParams {
            timeout: 0.5,
            failsafe: FailsafeAction::Hover,
            initial: InitialCommand::Idle,
            limits: CommandLimits::default(),
        }
    }
}

/// Config key `qos`: the QoS of each publisher and of the `cmd` subscription.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct QosParams {
    /// The state topics, each: default reliable, volatile, depth 10 (matches reliable and
    /// best-effort subscribers). Never transient-local at 1 kHz.
    pub pose: Qos,
    pub twist: Qos,
    pub odom: Qos,
    pub imu: Qos,
    /// `/tf`. Default reliable, volatile, depth 100.
    pub tf: Qos,
    /// `/clock`. Default best effort, volatile, depth 1 (as rclpy's clock subscription expects).
    pub clock: Qos,
    /// `/diagnostics`. Default reliable, volatile, depth 10.
    pub diagnostics: Qos,
    /// The `cmd` subscription. Default best effort, volatile, depth 1 (matches any publisher).
    pub cmd: Qos,
}

impl Default for QosParams {
    fn default() -> Self {
        let q = |reliability, depth| Qos {
            reliability,
            durability: Durability::Volatile,
            depth,
        };
        QosParams {
            pose: Qos::STATE,
            twist: Qos::STATE,
            odom: Qos::STATE,
            imu: Qos::STATE,
            tf: q(Reliability::Reliable, 100),
            clock: q(Reliability::BestEffort, 1),
            diagnostics: q(Reliability::Reliable, 10),
            cmd: q(Reliability::BestEffort, 1),
        }
    }
}

/// Config key `realtime`: the loop thread in `clock: realtime`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RealtimeParams {
    /// Ticks more than this many periods late are stepped but not published. Default 10.
    pub max_catch_up: u64,
    /// SCHED_FIFO priority of the loop thread where permitted (1–99); 0 = normal scheduling.
    /// Default 80.
    pub priority: u32,
    /// mlockall where permitted. Default true.
    pub lock_memory: bool,
}

impl Default for RealtimeParams {
    fn default() -> Self {
        RealtimeParams {
            max_catch_up: 10,
            priority: 80,
            lock_memory: true,
        }
    }
}

/// Config key `publish.rate_hz`: a state topic published (and recorded) at a lower rate than
/// the tick's, divided down from it (`None`: every tick). Physics stays at `rate_hz`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct StateRates {
    #[serde(
        skip_serializing_if = "Option::is_none",
        deserialize_with = "number::lenient"
    )]
    pub pose: Option<f64>,
    #[serde(
        skip_serializing_if = "Option::is_none",
        deserialize_with = "number::lenient"
    )]
    pub twist: Option<f64>,
    #[serde(
        skip_serializing_if = "Option::is_none",
        deserialize_with = "number::lenient"
    )]
    pub odom: Option<f64>,
    #[serde(
        skip_serializing_if = "Option::is_none",
        deserialize_with = "number::lenient"
    )]
    pub imu: Option<f64>,
}

impl StateRates {
    /// (name, rate) of each state topic, in topic order (pose, twist, odom, imu).
    pub fn each(&self) -> [(&'static str, Option<f64>); 4] {
        [
            ("pose", self.pose),
            ("twist", self.twist),
            ("odom", self.odom),
            ("imu", self.imu),
        ]
    }
}

/// Config key `publish`: rates of the slower topics and the loop → DDS handoff.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PublishParams {
    /// Per state topic (`pose`, `twist`, `odom`, `imu`) [Hz], at most `rate_hz`; a topic not
    /// named here goes out every tick (the default for all).
    pub rate_hz: StateRates,
    /// `/tf` rate [Hz]; divided down from the tick, so at most `rate_hz`. Default 100.
    pub tf_rate_hz: f64,
    /// `/clock` rate in lockstep and fast modes [Hz], at most `rate_hz`. Default 1000.
    pub clock_rate_hz: f64,
    /// `/diagnostics` rate [Hz]. Default 1.
    pub diagnostics_rate_hz: f64,
    /// `markers` (rotor thrust arrows, the path) rate [Hz], at most `rate_hz`; 0: no markers.
    /// Default 10.
    pub markers_rate_hz: f64,
    /// Seconds of path the markers (and the live view) show. Default 10.
    pub markers_trail: f64,
    /// Ticks of messages queued between the loop and the DDS thread; the oldest is dropped (and
    /// counted) when full. Default 256.
    pub queue_depth: usize,
}

impl Default for PublishParams {
    fn default() -> Self {
        PublishParams {
            rate_hz: StateRates::default(),
            tf_rate_hz: 100.0,
            clock_rate_hz: 1000.0,
            diagnostics_rate_hz: 1.0,
            markers_rate_hz: 10.0,
            markers_trail: 10.0,
            queue_depth: 256,
        }
    }
}

/// Config key `record`: session recording.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RecordParams {
    /// Record every session (CLI `--no-record` / `--record PATH` override). Default true.
    pub enabled: bool,
    /// Folder for `quadsim_<UTC timestamp>.mcap`. Default `recordings`.
    pub dir: String,
    /// Seconds of sim time between chunk flushes: what a SIGKILL can lose at most. Default 0.1.
    pub flush_interval: f64,
}

impl Default for RecordParams {
    fn default() -> Self {
        RecordParams {
            enabled: true,
            dir: "recordings".into(),
            flush_interval: 0.1,
        }
    }
}

/// Config key `live`: the live view (Foxglove WebSocket protocol; `quadsim run --live`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LiveParams {
    /// Serve the live view (CLI `--live [ADDR]` turns it on). Default false.
    pub enabled: bool,
    /// `HOST:PORT` to listen on. Default `127.0.0.1:8765` (this machine only).
    pub address: String,
}

impl Default for LiveParams {
    fn default() -> Self {
        LiveParams {
            enabled: false,
            address: "127.0.0.1:8765".into(),
        }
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
    /// A step that produces a non-finite state (an absurd config, say): `reset` (default: the
    /// vehicle back at `initial_state`, counted) or `stop` (the run ends, exit non-zero).
    pub on_non_finite: NonFinitePolicy,
    /// Where the node starts (and `~/reset` returns). Default: at the origin, on the ground.
    /// A fleet spawns on a grid centred here.
    pub initial_state: InitialState,
    /// The vehicles this node flies (one by default).
    pub fleet: FleetParams,
    /// `realtime` (default), `lockstep` or `fast`.
    pub clock: ClockMode,
    pub command: CommandParams,
    pub qos: QosParams,
    pub realtime: RealtimeParams,
    pub publish: PublishParams,
    pub record: RecordParams,
    pub live: LiveParams,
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
            on_non_finite: NonFinitePolicy::Reset,
            initial_state: InitialState::default(),
            fleet: FleetParams::default(),
            clock: ClockMode::Realtime,
            command: CommandParams::default(),
            qos: QosParams::default(),
            realtime: RealtimeParams::default(),
            publish: PublishParams::default(),
            record: RecordParams::default(),
            live: LiveParams::default(),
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
    /// The file could not be read (`quadsim::files` reads files; the core only parses).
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
        if keys.len() != 1 || !is_node_section(keys[0]) {
            return Err(ConfigError::Section(format!("{keys:?}")));
        }
        let config = sections.into_values().next().expect("one section").params;
        config.validate()?;
        Ok(config)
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
