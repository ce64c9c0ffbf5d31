//! The log-tool subcommands: info, replay, resim, plot, salvage.

use anyhow::{Context, Result};
use std::fs::File;
use std::io::{BufReader, BufWriter, Write};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use crate::cmd_common::node_names;
use quadsim::ros::args::RosArgs;
use quadsim::ros::topics::fully_qualified;

/// The replay's node name (before `-r __node:=`).
const REPLAY_NODE: &str = "quadsim_replay";

/// The file opened for streaming, and its length.
fn open(file: &Path) -> Result<(BufReader<File>, u64)> {
    let f = File::open(file).with_context(|| format!("cannot read {}", file.display()))?;
    let len = f
        .metadata()
        .with_context(|| format!("cannot read {}", file.display()))?
        .len();
    Ok((BufReader::new(f), len))
}

/// `quadsim info FILE [--full]` (`full`: the whole recorded config).
pub fn info(file: &Path, full: bool) -> Result<ExitCode> {
    let (f, len) = open(file)?;
    let info = quadsim::logtools::info::LogInfo::read_from(f, len)
        .with_context(|| file.display().to_string())?;
    // A closed pipe (`quadsim info f | head`) is not an error worth a panic.
    let _ = write!(
        std::io::stdout().lock(),
        "file:      {}\n{}",
        file.display(),
        info.report(full)
    );
    Ok(ExitCode::SUCCESS)
}

pub fn replay(
    file: &Path,
    rate: f64,
    repeat: bool,
    topics: Vec<String>,
    clock: bool,
    live: Option<String>,
    ros: &RosArgs,
) -> Result<ExitCode> {
    anyhow::ensure!(
        rate.is_finite() && rate > 0.0,
        "--rate must be a positive number (got {rate})"
    );
    anyhow::ensure!(
        ros.params.is_empty() && ros.params_files.is_empty(),
        "--ros-args: replay has no parameters (-p, --params-file); it takes -r FROM:=TO, \
         -r __ns:= and -r __node:="
    );
    let (namespace, name) = node_names(ros, "/", REPLAY_NODE)?;
    let remaps = ros.remaps(&namespace, &name)?;
    let (f, _) = open(file)?;
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(sig, stop.clone())?;
    }
    let opts = quadsim::logtools::replay::ReplayOptions {
        rate,
        repeat,
        topics,
        clock,
        domain_id: quadsim::dds::node::domain_from_env()?,
        // Its node (/quadsim_replay unless -r __ns:=/__node:= say otherwise): the enclave of that
        // name or --enclave (ROS_SECURITY_* as for `run`).
        enclave: crate::cmd_run::secure(
            &fully_qualified(&namespace, &name),
            ros.enclave.as_deref(),
        )?,
        namespace,
        node: name,
        remaps,
        live: live
            .map(|a| {
                let a = if a.is_empty() {
                    quadsim::live::DEFAULT_ADDRESS
                } else {
                    &a
                };
                quadsim::live::parse_address(a)
            })
            .transpose()
            .context("--live")?,
    };
    let r = quadsim::logtools::replay::replay(f, &opts, &stop)
        .with_context(|| file.display().to_string())?;
    out!(
        "replay: {} messages published ({} errors) in {} pass(es); lateness p99 {:.1} us, max {:.1} us",
        r.published,
        r.errors,
        r.passes,
        r.late_p99_ns as f64 / 1000.0,
        r.late_max_ns as f64 / 1000.0
    );
    if let Some(l) = &r.live {
        out!("  {l}");
    }
    Ok(ExitCode::SUCCESS)
}

pub fn plot(
    file: &Path,
    output: &Path,
    size: &str,
    csv: Option<&PathBuf>,
    vehicle: Option<&str>,
) -> Result<ExitCode> {
    use quadsim::logtools::plot;
    let (w, h) = size
        .split_once('x')
        .and_then(|(w, h)| Some((w.parse::<usize>().ok()?, h.parse::<usize>().ok()?)))
        .with_context(|| format!("--size must be WIDTHxHEIGHT, e.g. 900x800 (got {size:?})"))?;
    let format = plot::Format::of_path(output).with_context(|| {
        format!(
            "-o {}: the figure is written as PNG or SVG: name it .png or .svg",
            output.display()
        )
    })?;
    let (f, len) = open(file)?;
    let plot::Flight { vehicle, rows } =
        plot::flight_from(f, len, vehicle).with_context(|| file.display().to_string())?;
    let figure = plot::figure(&rows, &plot::title(file, &vehicle), w, h, format)?;
    std::fs::write(output, figure).with_context(|| format!("cannot write {}", output.display()))?;
    if let Some(c) = &csv {
        std::fs::write(c, plot::csv(&rows))
            .with_context(|| format!("cannot write {}", c.display()))?;
    }
    out!(
        "plot: {} samples, {w}x{h} -> {}",
        rows.len(),
        output.display()
    );
    Ok(ExitCode::SUCCESS)
}

pub fn resim(file: &Path) -> Result<ExitCode> {
    let (f, _) = open(file)?;
    let r = quadsim::logtools::resim::resim_from(f).with_context(|| file.display().to_string())?;
    if let Some(c) = &r.command_divergence {
        out!(
            "resim: DIVERGED from the scenario at tick {} on {} command {} field {}: recorded {} vs scenario {}",
            c.tick, c.topic, c.number, c.field, c.recorded, c.scenario
        );
    }
    match &r.divergence {
        None if r.command_divergence.is_none() => out!(
            "resim: bit-identical: {} ticks, {} state messages, {} commands (a `quadsim {}` recording)",
            r.ticks, r.messages, r.commands, r.mode
        ),
        None => out!(
            "resim: the states match the re-simulation of the recorded commands: {} ticks, {} state messages",
            r.ticks, r.messages
        ),
        Some(d) => out!(
            "resim: DIVERGED at tick {} on {} field {}: recorded {} vs resimulated {} ({} messages identical before it)",
            d.tick, d.topic, d.field, d.recorded, d.resimulated, r.messages
        ),
    }
    Ok(if r.diverged() {
        ExitCode::FAILURE
    } else {
        ExitCode::SUCCESS
    })
}

pub fn salvage(input: &Path, output: &Path) -> Result<()> {
    let (f, len) = open(input)?;
    if input.canonicalize().ok() == output.canonicalize().ok() {
        anyhow::bail!("salvage writes a new file: OUTPUT must differ from INPUT");
    }
    let out =
        File::create(output).with_context(|| format!("cannot create {}", output.display()))?;
    let (w, report) = quadsim::record::salvage_from(f, len, BufWriter::new(out))
        .with_context(|| format!("cannot salvage {}", input.display()))
        .inspect_err(|_| {
            let _ = std::fs::remove_file(output); // nothing half-made is left behind
        })?;
    w.into_inner()
        .map_err(|e| e.into_error())
        .and_then(|f| f.sync_all())
        .with_context(|| format!("cannot write {}", output.display()))?;
    let last = report
        .last_log_time
        .map_or("none".into(), |t| format!("{:.3} s", t as f64 * 1e-9));
    out!(
        "salvaged {} messages (last log time {last}) into {}; {}",
        report.messages,
        output.display(),
        match &report.stopped_at {
            None if report.complete => "the input was already complete".to_string(),
            None => "the input ended cleanly after its last record".to_string(),
            Some(why) => format!("the damaged tail was dropped ({why})"),
        }
    );
    Ok(())
}
