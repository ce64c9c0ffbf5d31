//! The `quadsim` binary: a thin shell over the library.

/// `println!` that a closed stdout (`quadsim run | head -1`) does not turn into a panic: the
/// line is lost, the command goes on (and finalizes its recording).
macro_rules! out {
    ($($t:tt)*) => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stdout(), $($t)*);
    }};
}

mod cli;
mod cmd_common;
mod cmd_logs;
mod cmd_run;
mod cmd_security;
mod cmd_sim;

use anyhow::Result;
use clap::error::{ContextKind, ErrorKind};
use clap::Parser;
use std::process::ExitCode;

use quadsim::ros::args::RosArgs;

fn main() -> ExitCode {
    let (args, ros_args) = split_ros_args(std::env::args().collect());
    let cli = match cli::Cli::try_parse_from(&args) {
        Ok(cli) => cli,
        Err(e) => return usage_error(&e, &args),
    };
    env_logger::Builder::from_env(
        env_logger::Env::default().default_filter_or(quadsim::dds::DEFAULT_LOG_FILTER),
    )
    .format_timestamp_micros()
    .init();
    let name = cli.command.name();
    let ros = match ros_args {
        Some(a) if !matches!(name, "run" | "sim" | "replay") => {
            eprintln!(
                "quadsim: error: `quadsim {name}` takes no ROS arguments (got `{}`); \
                 `run`, `sim` and `replay` do",
                a.join(" ")
            );
            return ExitCode::from(2);
        }
        Some(a) => match RosArgs::parse(&a) {
            Ok(r) => r,
            Err(e) => {
                eprintln!("quadsim: error: {e}");
                return ExitCode::from(2);
            }
        },
        None => RosArgs::default(),
    };
    match run(cli, ros) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("quadsim: error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

/// The arguments for clap, and the ROS arguments: every `--ros-args` section, each up to a
/// `--` (after which clap's arguments go on) or the end, as rcl reads them. `None` when there
/// is no `--ros-args`.
fn split_ros_args(args: Vec<String>) -> (Vec<String>, Option<Vec<String>>) {
    let mut ours = Vec::new();
    let mut ros: Option<Vec<String>> = None;
    let mut in_ros = false;
    for a in args {
        if a == "--ros-args" {
            in_ros = true;
            ros.get_or_insert_with(Vec::new);
        } else if in_ros && a == "--" {
            in_ros = false;
        } else if in_ros {
            ros.get_or_insert_with(Vec::new).push(a);
        } else {
            ours.push(a);
        }
    }
    (ours, ros)
}

/// Says what clap found wrong (exit code 2, or 0 for `--help`), with a hint where a ROS
/// argument came without `--ros-args`.
fn usage_error(e: &clap::Error, args: &[String]) -> ExitCode {
    let _ = e.print();
    let ros_flag = matches!(e.kind(), ErrorKind::UnknownArgument)
        .then(|| e.get(ContextKind::InvalidArg))
        .flatten()
        .map(|v| v.to_string())
        .filter(|a| {
            let flag = a.split(['=', ' ']).next().unwrap_or_default();
            ROS_FLAGS.contains(&flag)
        });
    if let Some(flag) = ros_flag {
        let cmd = args
            .iter()
            .skip(1)
            .find(|a| !a.starts_with('-'))
            .map_or("run", String::as_str);
        eprintln!(
            "\nhint: `{flag}` is a ROS argument: put it after --ros-args, as in \
             `quadsim {cmd} --ros-args -p airframe.mass:=1.2 -r __ns:=/drone1`"
        );
    }
    ExitCode::from(e.exit_code().clamp(0, 255) as u8)
}

/// The flags of `--ros-args` (see `quadsim::ros::args`).
const ROS_FLAGS: [&str; 8] = [
    "-p",
    "--param",
    "-r",
    "--remap",
    "--params-file",
    "-e",
    "--enclave",
    "--log-level",
];

fn run(cli: cli::Cli, ros: RosArgs) -> Result<ExitCode> {
    use cli::Cmd;
    match cli.command {
        Cmd::Run {
            config,
            duration,
            output,
            no_record,
            live,
        } => cmd_run::node(config.as_deref(), duration, output, no_record, live, &ros),
        Cmd::Sim {
            scenario,
            scenario_flag,
            config,
            output,
            no_record,
        } => {
            let scenario = scenario.or(scenario_flag).expect("clap requires one");
            cmd_sim::sim(&scenario, config.as_deref(), output, no_record, &ros)
        }
        Cmd::Info { file, full } => cmd_logs::info(&file, full),
        Cmd::Security { command } => cmd_security::run(command),
        Cmd::Replay {
            file,
            rate,
            repeat,
            topics,
            clock,
            live,
        } => cmd_logs::replay(&file, rate, repeat, topics, clock, live, &ros),
        Cmd::Plot {
            file,
            output,
            size,
            csv,
            vehicle,
        } => cmd_logs::plot(&file, &output, &size, csv.as_ref(), vehicle.as_deref()),
        Cmd::Resim { file } => cmd_logs::resim(&file),
        Cmd::Salvage {
            file,
            output,
            output_arg,
        } => {
            let output = output.or(output_arg).expect("clap requires one");
            cmd_logs::salvage(&file, &output).map(|()| ExitCode::SUCCESS)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn v(s: &str) -> Vec<String> {
        s.split_whitespace().map(str::to_string).collect()
    }

    #[test]
    fn ros_sections_end_at_a_double_dash() {
        let (ours, ros) = split_ros_args(v(
            "quadsim run --ros-args -p clock:=fast -- --duration 1 --ros-args -r __ns:=/a",
        ));
        assert_eq!(ours, v("quadsim run --duration 1"));
        assert_eq!(ros, Some(v("-p clock:=fast -r __ns:=/a")));
        assert_eq!(split_ros_args(v("quadsim info f")).1, None);
        assert_eq!(
            split_ros_args(v("quadsim info f --ros-args")).1,
            Some(vec![])
        );
    }
}
