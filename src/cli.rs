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

#[derive(Debug, Subcommand)]
pub enum Cmd {
    /// Run the ROS 2 node: 1 kHz loop, DDS topics, session recording. ROS arguments follow
    /// `--ros-args` (-r __ns:=/x, -r __node:=name, -p key:=value, --params-file FILE).
    Run {
        /// Config file (ROS 2 params-file YAML); default: the embedded config/default.yaml.
        #[arg(long)]
        config: Option<PathBuf>,
        /// Stop cleanly after this many seconds of sim time (a number > 0).
        #[arg(long, allow_negative_numbers = true)]
        duration: Option<f64>,
        /// Record to this file instead of record.dir/quadsim_<UTC timestamp>.mcap.
        #[arg(long, conflicts_with = "no_record")]
        record: Option<PathBuf>,
        /// Do not record.
        #[arg(long)]
        no_record: bool,
        /// Serve the live view (Foxglove WebSocket protocol) on ADDR (default: the config's
        /// live.address, 127.0.0.1:8765); open it in Foxglove or Lichtblick.
        #[arg(long, value_name = "ADDR", num_args = 0..=1, default_missing_value = "")]
        live: Option<String>,
    },
    /// SROS2 keystores without the ROS CLI (the layout and formats of `ros2 security`).
    Security {
        #[command(subcommand)]
        command: SecurityCmd,
    },
    /// Show what a recording holds: topics, types, counts, rates, duration, config, timing
    /// statistics, failsafe events. Reads finalized and cut-short files.
    Info {
        /// The recording.
        file: PathBuf,
    },
    /// Republish a recording's topics over DDS with their recorded timing (like ros2 bag play).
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
    /// Draw the seed's five-panel figure (position, attitude quaternion, Euler angles, velocity,
    /// body rates against time) as a PNG or SVG, and optionally export the same columns as CSV.
    Plot {
        /// The recording.
        file: PathBuf,
        /// The figure to write: a PNG (NAME.png) or an SVG (NAME.svg); any other name is refused.
        #[arg(short = 'o', long = "output")]
        output: PathBuf,
        /// Figure size in pixels, WIDTHxHEIGHT.
        #[arg(long, default_value = "900x800")]
        size: String,
        /// Also write the plotted columns to this CSV file.
        #[arg(long)]
        csv: Option<PathBuf>,
        /// The vehicle to plot, by name, in a fleet's recording (default: the first).
        #[arg(long)]
        vehicle: Option<String>,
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
        input: PathBuf,
        /// Where to write the finalized copy.
        output: PathBuf,
    },
    /// Fly a scenario offline, as fast as possible (no DDS), and record it to MCAP.
    Sim {
        /// Scenario file (YAML): duration, initial_state, commands.
        #[arg(long)]
        scenario: PathBuf,
        /// Config file (ROS 2 params-file YAML); default: the embedded config/default.yaml.
        #[arg(long)]
        config: Option<PathBuf>,
        /// Where to write the MCAP; default: recordings/quadsim_<UTC timestamp>.mcap.
        #[arg(long, conflicts_with = "no_record")]
        out: Option<PathBuf>,
        /// Do not record.
        #[arg(long)]
        no_record: bool,
    },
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
