//! The `quadsim` binary: a thin shell over the library.

mod cli;
mod cmd_common;
mod cmd_logs;
mod cmd_run;
mod cmd_security;
mod cmd_sim;

use anyhow::Result;
use clap::Parser;
use std::process::ExitCode;

fn main() -> ExitCode {
    // Everything after `--ros-args` is ROS's, not clap's.
    let mut args: Vec<String> = std::env::args().collect();
    let ros_args = match args.iter().position(|a| a == "--ros-args") {
        Some(i) => args.split_off(i),
        None => Vec::new(),
    };
    let cli = cli::Cli::parse_from(args);
    env_logger::Builder::from_env(
        env_logger::Env::default().default_filter_or(quadsim::dds::DEFAULT_LOG_FILTER),
    )
    .format_timestamp_micros()
    .init();
    match run(cli, &ros_args) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("quadsim: error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn run(cli: cli::Cli, ros_args: &[String]) -> Result<ExitCode> {
    use cli::Cmd;
    match cli.command {
        Cmd::Run {
            config,
            duration,
            record,
            no_record,
            live,
        } => cmd_run::node(
            config.as_deref(),
            duration,
            record,
            no_record,
            live,
            ros_args,
        ),
        Cmd::Sim {
            scenario,
            config,
            out,
            no_record,
        } => cmd_sim::sim(&scenario, config.as_deref(), out, no_record),
        Cmd::Info { file } => cmd_logs::info(&file),
        Cmd::Security { command } => cmd_security::run(command),
        Cmd::Replay {
            file,
            rate,
            repeat,
            topics,
            clock,
            live,
        } => cmd_logs::replay(&file, rate, repeat, topics, clock, live),
        Cmd::Plot {
            file,
            output,
            size,
            csv,
            vehicle,
        } => cmd_logs::plot(&file, &output, &size, csv.as_ref(), vehicle.as_deref()),
        Cmd::Resim { file } => cmd_logs::resim(&file),
        Cmd::Salvage { input, output } => {
            cmd_logs::salvage(&input, &output).map(|()| ExitCode::SUCCESS)
        }
    }
}
