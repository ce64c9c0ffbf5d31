//! Command-line interface (docs/node.md, docs/scenarios.md, docs/log-tools.md).

use clap::{Parser, Subcommand};
use std::path::PathBuf;

#[derive(Debug, Parser)]
#[command(
    name = "quadsim",
    version,
    about = "Real-time quadcopter simulator for ROS 2"
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Cmd,
}

/// The ROS arguments, in the help of the commands that take them.
const ROS_ARGS_HELP: &str =
    "ROS arguments (after --ros-args, up to an optional --, as ros2 run passes them):
  -p, --param [NODE:]KEY:=VALUE   Set a config key (YAML value), e.g. -p airframe.mass:=1.2
      --params-file FILE          A ROS 2 params file (YAML) laid over the config
  -r, --remap [NODE:]FROM:=TO     Rename a topic, service or action (relative names are under
                                  the node's namespace, ~ is the node's own), or set
                                  __ns:=/NAMESPACE or __node:=NAME
  -e, --enclave NAME              The SROS2 enclave (with ROS_SECURITY_* set)
      --log-level LEVEL           Accepted; quadsim logs to stderr (RUST_LOG sets its filter)";

/// The ROS arguments `replay` takes.
const REPLAY_ROS_ARGS_HELP: &str = "ROS arguments (after --ros-args, up to an optional --):
  -r, --remap [NODE:]FROM:=TO     Republish the recorded topic FROM as TO, or set
                                  __ns:=/NAMESPACE or __node:=NAME of the replay's node
  -e, --enclave NAME              The SROS2 enclave (with ROS_SECURITY_* set)
      --log-level LEVEL           Accepted; quadsim logs to stderr (RUST_LOG sets its filter)";

/// The subcommands, in the order of use.
#[derive(Debug, Subcommand)]
pub enum Cmd {
    /// Run the ROS 2 node: 1 kHz loop, DDS topics, session recording.
    #[command(
        override_usage = "quadsim run [OPTIONS] [--ros-args ROS_ARGS... [--]]",
        after_help = ROS_ARGS_HELP
    )]
    Run {
        /// Config file (ROS 2 params-file YAML); default: the embedded config/default.yaml.
        #[arg(long, value_name = "FILE")]
        config: Option<PathBuf>,
        /// Stop cleanly after this many seconds of sim time (a number > 0).
        #[arg(long, allow_negative_numbers = true, value_name = "SECONDS")]
        duration: Option<f64>,
        /// Record to FILE instead of record.dir/quadsim_<UTC timestamp>.mcap.
        #[arg(
            short = 'o',
            long = "output",
            alias = "record",
            value_name = "FILE",
            conflicts_with = "no_record"
        )]
        output: Option<PathBuf>,
        /// Do not record.
        #[arg(long)]
        no_record: bool,
        /// Serve the live view (Foxglove WebSocket protocol) on ADDR (default: the config's
        /// live.address, 127.0.0.1:8765); open it in Foxglove or Lichtblick.
        #[arg(long, value_name = "ADDR", num_args = 0..=1, default_missing_value = "")]
        live: Option<String>,
    },
    /// Fly a scenario offline, as fast as possible (no DDS), and record it to MCAP.
    #[command(
        override_usage = "quadsim sim [OPTIONS] <SCENARIO> [--ros-args ROS_ARGS... [--]]",
        after_help = ROS_ARGS_HELP
    )]
    Sim {
        /// Scenario file (YAML): duration, initial_state, commands.
        #[arg(value_name = "SCENARIO", required_unless_present = "scenario_flag")]
        scenario: Option<PathBuf>,
        /// The scenario, as a flag (the older spelling).
        #[arg(long = "scenario", hide = true, conflicts_with = "scenario")]
        scenario_flag: Option<PathBuf>,
        /// Config file (ROS 2 params-file YAML); default: the embedded config/default.yaml.
        #[arg(long, value_name = "FILE")]
        config: Option<PathBuf>,
        /// Record to FILE; default: recordings/quadsim_<UTC timestamp>.mcap.
        #[arg(
            short = 'o',
            long = "output",
            alias = "out",
            value_name = "FILE",
            conflicts_with = "no_record"
        )]
        output: Option<PathBuf>,
        /// Do not record.
        #[arg(long)]
        no_record: bool,
    },
    /// Show what a recording holds: topics, types, counts, rates, duration, the config keys
    /// set, timing statistics, failsafe events. Reads finalized and cut-short files.
    Info {
        /// The recording.
        file: PathBuf,
        /// Print the whole recorded config, not only the keys that differ from the default.
        #[arg(long)]
        full: bool,
    },
    /// Draw the seed's five-panel figure (position, attitude quaternion, Euler angles, velocity,
    /// body rates against time) as a PNG or SVG, and optionally export the same columns as CSV.
    Plot {
        /// The recording.
        file: PathBuf,
        /// The figure to write: a PNG (NAME.png) or an SVG (NAME.svg); any other name is refused.
        #[arg(short = 'o', long = "output", value_name = "FILE")]
        output: PathBuf,
        /// Figure size in pixels, WIDTHxHEIGHT.
        #[arg(long, default_value = "900x800")]
        size: String,
        /// Also write the plotted columns to this CSV file.
        #[arg(long, value_name = "FILE")]
        csv: Option<PathBuf>,
        /// The vehicle to plot, by name, in a fleet's recording (default: the first).
        #[arg(long)]
        vehicle: Option<String>,
    },
    /// Republish a recording's topics over DDS with their recorded timing (like ros2 bag play).
    #[command(
        override_usage = "quadsim replay [OPTIONS] <FILE> [--ros-args ROS_ARGS... [--]]",
        after_help = REPLAY_ROS_ARGS_HELP
    )]
    Replay {
        /// The recording.
        file: PathBuf,
        /// Playback speed (1 = as recorded).
        #[arg(long, default_value_t = 1.0)]
        rate: f64,
        /// Start again at the end, until Ctrl-C.
        #[arg(long = "loop")]
        repeat: bool,
        /// Only these topics (default: all).
        #[arg(long, num_args = 1..)]
        topics: Vec<String>,
        /// Also publish /clock with the recorded time (for use_sim_time subscribers).
        #[arg(long)]
        clock: bool,
        /// Also serve the recording to the live view (Foxglove WebSocket protocol) on ADDR
        /// (default 127.0.0.1:8765), at the recorded pace.
        #[arg(long, value_name = "ADDR", num_args = 0..=1, default_missing_value = "")]
        live: Option<String>,
    },
    /// Re-run the simulation a recording came from (config, initial state, seed, commands at
    /// their ticks) and compare the state streams; exits non-zero at the first divergence.
    Resim {
        /// The recording.
        file: PathBuf,
    },
    /// Rewrite a recording that was cut short (e.g. by SIGKILL) into a finalized MCAP.
    Salvage {
        /// The damaged recording.
        file: PathBuf,
        /// Where to write the finalized copy.
        #[arg(
            short = 'o',
            long = "output",
            value_name = "FILE",
            required_unless_present = "output_arg"
        )]
        output: Option<PathBuf>,
        /// The finalized copy, as a second argument (the older spelling).
        #[arg(hide = true, conflicts_with = "output")]
        output_arg: Option<PathBuf>,
    },
    /// SROS2 keystores without the ROS CLI (the layout and formats of `ros2 security`).
    Security {
        #[command(subcommand)]
        command: SecurityCmd,
    },
}

impl Cmd {
    /// The subcommand's name, as typed.
    pub fn name(&self) -> &'static str {
        match self {
            Cmd::Run { .. } => "run",
            Cmd::Sim { .. } => "sim",
            Cmd::Info { .. } => "info",
            Cmd::Plot { .. } => "plot",
            Cmd::Replay { .. } => "replay",
            Cmd::Resim { .. } => "resim",
            Cmd::Salvage { .. } => "salvage",
            Cmd::Security { .. } => "security",
        }
    }
}

#[derive(Debug, Subcommand)]
pub enum SecurityCmd {
    /// Create a keystore: its CA (identities and permissions) and its signed governance.
    CreateKeystore {
        /// The keystore's directory (ROS_SECURITY_KEYSTORE).
        dir: PathBuf,
    },
    /// Create an enclave in a keystore: its key, its certificate and its signed permissions
    /// (without --allow-* grants, those of `ros2 security create_enclave`: every ROS topic,
    /// service and action).
    CreateEnclave {
        /// The keystore's directory.
        dir: PathBuf,
        /// The enclave, an absolute ROS name (the node's is /quad/quadsim by default).
        enclave: String,
        /// Topics it may publish (ROS names; `*` as in DDS permissions).
        #[arg(long, num_args = 1..)]
        allow_publish: Vec<String>,
        /// Topics it may subscribe to.
        #[arg(long, num_args = 1..)]
        allow_subscribe: Vec<String>,
        /// Services it may serve.
        #[arg(long, num_args = 1..)]
        allow_serve: Vec<String>,
        /// Services it may call.
        #[arg(long, num_args = 1..)]
        allow_call: Vec<String>,
    },
}
