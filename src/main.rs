//! The `quadsim` binary: a thin shell over the library.

mod cli;

use anyhow::{Context, Result};
use clap::Parser;
use indicatif::{ProgressBar, ProgressStyle};
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::{Duration, Instant, SystemTime};

use quadsim::config::{Config, NODE_NAME};
use quadsim::ros::args::RosArgs;
use quadsim::ros::node::{absolute_namespace, NodeIdentity};
use quadsim::ros::topics::DEFAULT_NAMESPACE;
use quadsim::runtime::launch::{self, NodeSetup, NodeSummary};
use quadsim::runtime::offline;
use quadsim::scenario::Scenario;
use quadsim::time::SimTime;

fn main() -> ExitCode {
    // Everything after `--ros-args` is ROS's, not clap's.
    let mut args: Vec<String> = std::env::args().collect();
    let ros_args = match args.iter().position(|a| a == "--ros-args") {
        Some(i) => args.split_off(i),
        None => Vec::new(),
    };
    let cli = cli::Cli::parse_from(args);
    env_logger::Builder::from_env(env_logger::Env::default().default_filter_or(
        "warn,quadsim=info,rustdds::network::udp_sender=error,\
         rustdds::dds::with_key::datawriter=error,ros2_client::distributions=error",
    ))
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
    match cli.command {
        cli::Cmd::Run {
            config,
            duration,
            record,
            no_record,
        } => node(config.as_deref(), duration, record, no_record, ros_args),
        cli::Cmd::Sim {
            scenario,
            config,
            out,
            no_record,
        } => sim(&scenario, config.as_deref(), out, no_record).map(|()| ExitCode::SUCCESS),
        cli::Cmd::Info { file } => {
            let data =
                std::fs::read(&file).with_context(|| format!("cannot read {}", file.display()))?;
            let info = quadsim::logtools::info::LogInfo::read(&data)
                .with_context(|| file.display().to_string())?;
            // A closed pipe (`quadsim info f | head`) is not an error worth a panic.
            let _ = write!(
                std::io::stdout().lock(),
                "file:      {}\n{info}",
                file.display()
            );
            Ok(ExitCode::SUCCESS)
        }
        cli::Cmd::Replay {
            file,
            rate,
            repeat,
            topics,
            clock,
        } => {
            anyhow::ensure!(
                rate.is_finite() && rate > 0.0,
                "--rate must be a positive number (got {rate})"
            );
            let data =
                std::fs::read(&file).with_context(|| format!("cannot read {}", file.display()))?;
            let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
            for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
                signal_hook::flag::register(sig, stop.clone())?;
            }
            let opts = quadsim::logtools::replay::ReplayOptions {
                rate,
                repeat,
                topics,
                clock,
                domain_id: quadsim::ros::node::domain_from_env()?,
            };
            let r = quadsim::logtools::replay::replay(&data, &opts, &stop)
                .with_context(|| file.display().to_string())?;
            println!(
                "replay: {} messages published ({} errors) in {} pass(es); lateness p99 {:.1} us, max {:.1} us",
                r.published,
                r.errors,
                r.passes,
                r.late_p99_ns as f64 / 1000.0,
                r.late_max_ns as f64 / 1000.0
            );
            Ok(ExitCode::SUCCESS)
        }
        cli::Cmd::Plot {
            file,
            output,
            size,
            csv,
        } => {
            use quadsim::logtools::plot;
            let (w, h) = size
                .split_once('x')
                .and_then(|(w, h)| Some((w.parse::<usize>().ok()?, h.parse::<usize>().ok()?)))
                .with_context(|| {
                    format!("--size must be WIDTHxHEIGHT, e.g. 900x800 (got {size:?})")
                })?;
            let data =
                std::fs::read(&file).with_context(|| format!("cannot read {}", file.display()))?;
            let rows = plot::rows(&data, &quadsim::ros::topics::Topics::default())
                .with_context(|| file.display().to_string())?;
            std::fs::write(&output, plot::figure(&rows, w, h)?)
                .with_context(|| format!("cannot write {}", output.display()))?;
            if let Some(c) = &csv {
                std::fs::write(c, plot::csv(&rows))
                    .with_context(|| format!("cannot write {}", c.display()))?;
            }
            println!(
                "plot: {} samples, {w}x{h} -> {}",
                rows.len(),
                output.display()
            );
            Ok(ExitCode::SUCCESS)
        }
        cli::Cmd::Resim { file } => {
            let data =
                std::fs::read(&file).with_context(|| format!("cannot read {}", file.display()))?;
            let r = quadsim::logtools::resim::resim(&data)
                .with_context(|| file.display().to_string())?;
            match r.divergence {
                None => {
                    println!(
                        "resim: bit-identical: {} ticks, {} state messages ({} run)",
                        r.ticks, r.messages, r.mode
                    );
                    Ok(ExitCode::SUCCESS)
                }
                Some(d) => {
                    println!(
                        "resim: DIVERGED at tick {} on {} field {}: recorded {} vs resimulated {} ({} messages identical before it)",
                        d.tick, d.topic, d.field, d.recorded, d.resimulated, r.messages
                    );
                    Ok(ExitCode::FAILURE)
                }
            }
        }
        cli::Cmd::Salvage { input, output } => salvage(&input, &output).map(|()| ExitCode::SUCCESS),
    }
}

fn salvage(input: &Path, output: &Path) -> Result<()> {
    let data = std::fs::read(input).with_context(|| format!("cannot read {}", input.display()))?;
    if input.canonicalize().ok() == output.canonicalize().ok() {
        anyhow::bail!("salvage writes a new file: OUTPUT must differ from INPUT");
    }
    let out =
        File::create(output).with_context(|| format!("cannot create {}", output.display()))?;
    let (w, report) = quadsim::record::salvage(&data, BufWriter::new(out))?;
    w.into_inner()
        .map_err(|e| e.into_error())
        .and_then(|f| f.sync_all())
        .with_context(|| format!("cannot write {}", output.display()))?;
    let last = report
        .last_log_time
        .map_or("none".into(), |t| format!("{:.3} s", t as f64 * 1e-9));
    println!(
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

fn node(
    config: Option<&Path>,
    duration: Option<f64>,
    record: Option<PathBuf>,
    no_record: bool,
    ros_args: &[String],
) -> Result<ExitCode> {
    let ros = RosArgs::parse(ros_args)?;
    if !ros.remaps.is_empty() {
        anyhow::bail!("topic remapping is not supported (got {:?})", ros.remaps);
    }
    let mut cfg = load_config(config)?;
    for f in &ros.params_files {
        let text = std::fs::read_to_string(f)
            .with_context(|| format!("cannot read params file {}", f.display()))?;
        cfg = cfg
            .overlay_params_file(&text)
            .with_context(|| format!("params file {}", f.display()))?;
    }
    cfg = cfg.overlay_params(&ros.params)?;
    let domain_id = quadsim::ros::node::domain_from_env()?;
    let identity = NodeIdentity {
        namespace: absolute_namespace(ros.namespace.as_deref().unwrap_or(DEFAULT_NAMESPACE)),
        name: ros.node_name.unwrap_or_else(|| NODE_NAME.to_string()),
        domain_id,
    };
    let max_ticks = match duration {
        Some(d) => Some(
            SimTime::from_secs_f64(d)
                .filter(|t| t.nanos() > 0)
                .with_context(|| {
                    format!("--duration must be a positive number of seconds (got {d})")
                })?
                .ceil_tick(cfg.period_ns()),
        ),
        None => None,
    };
    let record = if no_record || !cfg.record.enabled {
        None
    } else {
        Some(record.unwrap_or_else(|| {
            Path::new(&cfg.record.dir)
                .join(format!("quadsim_{}.mcap", utc_stamp(SystemTime::now())))
        }))
    };
    let clock = cfg.clock;
    let summary = launch::run(
        NodeSetup {
            config: cfg,
            identity,
            record,
            max_ticks,
        },
        |id| {
            log::info!(
                "node {} up on domain {} ({:?} clock)",
                id.fully_qualified(),
                id.domain_id,
                clock
            );
        },
    )?;
    Ok(print_node_summary(&summary))
}

/// The exit summary; a failed recording makes the exit code non-zero.
fn print_node_summary(s: &NodeSummary) -> ExitCode {
    let c = &s.counters;
    let p = &s.lateness;
    let us = |ns: u64| ns as f64 / 1000.0;
    println!(
        "quadsim run: {} ticks ({:.3} s sim); {}",
        c.ticks,
        (c.ticks * s.period_ns) as f64 * 1e-9,
        s.realtime.notes.join(", ")
    );
    if s.realtime.elapsed_ns > 0 {
        println!(
            "  wall time {:.3} s: {} ticks due, {} run (drift {})",
            s.realtime.elapsed_ns as f64 * 1e-9,
            s.realtime.due_ticks,
            c.ticks,
            c.ticks as i64 - s.realtime.due_ticks as i64
        );
    }
    if p.count > 0 {
        println!(
            "  lateness: p50 {:.1} us, p99 {:.1} us, p99.9 {:.1} us, max {:.1} us; {} ticks late by more than one period; {} publications skipped",
            us(p.p50_ns), us(p.p99_ns), us(p.p999_ns), us(p.max_ns), c.late_ticks, c.skipped
        );
    }
    println!(
        "  commands: {} accepted, {} rejected; failsafe engaged {} times; {} resets; DDS: {} published, {} publish errors, {} dropped before publishing",
        c.accepted, c.rejected, c.failsafe_engaged, c.resets, s.dds.published, s.dds.publish_errors, s.publish_dropped
    );
    match (&s.record_path, &s.record) {
        (Some(path), Some(Ok(stats))) => {
            let topics: Vec<String> = stats
                .per_topic
                .iter()
                .map(|(t, n)| format!("{t} {n}"))
                .collect();
            println!(
                "  recorded {} messages to {}: {}",
                stats.messages,
                path.display(),
                topics.join(", ")
            );
            println!("  recorder: {} messages dropped", c.recorder_dropped);
            ExitCode::SUCCESS
        }
        (Some(path), Some(Err(e))) => {
            eprintln!("quadsim: error: recording {} failed: {e}", path.display());
            ExitCode::FAILURE
        }
        _ => {
            println!("  not recorded");
            ExitCode::SUCCESS
        }
    }
}

/// `YYYYmmddTHHMMSSZ` for a recording's default name.
fn utc_stamp(t: SystemTime) -> String {
    let secs = t
        .duration_since(SystemTime::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs()) as i64;
    let (days, rem) = (secs.div_euclid(86_400), secs.rem_euclid(86_400));
    // Civil date from days since 1970-01-01 (Howard Hinnant's algorithm).
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + (m <= 2) as i64;
    format!(
        "{y:04}{m:02}{d:02}T{:02}{:02}{:02}Z",
        rem / 3600,
        rem % 3600 / 60,
        rem % 60
    )
}

fn load_config(path: Option<&Path>) -> Result<Config> {
    Ok(match path {
        Some(p) => Config::from_file(p)?,
        None => Config::embedded_default(),
    })
}

fn sim(
    scenario_path: &Path,
    config: Option<&Path>,
    out: Option<PathBuf>,
    no_record: bool,
) -> Result<()> {
    let config = load_config(config)?;
    let text = std::fs::read_to_string(scenario_path)
        .with_context(|| format!("cannot read scenario {}", scenario_path.display()))?;
    let scenario = Scenario::from_yaml(&text)?;
    let out = (!no_record).then(|| {
        out.unwrap_or_else(|| {
            PathBuf::from(format!(
                "recordings/quadsim_{}.mcap",
                utc_stamp(SystemTime::now())
            ))
        })
    });
    let file = match &out {
        Some(p) => {
            if let Some(dir) = p.parent().filter(|d| !d.as_os_str().is_empty()) {
                std::fs::create_dir_all(dir)
                    .with_context(|| format!("cannot create {}", dir.display()))?;
            }
            let f = File::create(p).with_context(|| format!("cannot create {}", p.display()))?;
            Some(BufWriter::with_capacity(1 << 20, f))
        }
        None => None,
    };

    let start = Instant::now();
    let mut bar: Option<ProgressBar> = None;
    let (summary, w) = offline::run(&config, &scenario, &text, file, |done, total| {
        if bar.is_none() && start.elapsed() > Duration::from_secs(1) {
            let b = ProgressBar::new(total);
            b.set_style(
                ProgressStyle::with_template("{bar:40} {pos}/{len} ticks, eta {eta}")
                    .expect("a valid template"),
            );
            bar = Some(b);
        }
        if let Some(b) = &bar {
            b.set_position(done);
        }
    })?;
    if let Some(w) = w {
        w.into_inner()
            .map_err(|e| e.into_error())
            .and_then(|f| f.sync_all())
            .context("cannot flush the recording")?;
    }
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    let wall = start.elapsed().as_secs_f64();
    let b = summary.last.body;
    let rec = match (&out, &summary.record) {
        (Some(p), Some(s)) => format!("; wrote {} ({} messages)", p.display(), s.messages),
        _ => String::new(),
    };
    println!(
        "quadsim sim: {} ticks, {:.3} s sim in {:.3} s ({:.0}x real time); final p=[{:?}, {:?}, {:?}] \
         q=[{:?}, {:?}, {:?}, {:?}] v=[{:?}, {:?}, {:?}] w=[{:?}, {:?}, {:?}]; saturated ticks {}{rec}",
        summary.ticks,
        summary.sim_time.as_secs_f64(),
        wall,
        summary.sim_time.as_secs_f64() / wall.max(1e-9),
        b.p.x, b.p.y, b.p.z, b.q.w, b.q.i, b.q.j, b.q.k, b.v.x, b.v.y, b.v.z, b.w.x, b.w.y, b.w.z,
        summary.saturated_ticks,
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn utc_stamp_formats_civil_time() {
        let t = SystemTime::UNIX_EPOCH + Duration::from_secs(1_781_326_714);
        assert_eq!(utc_stamp(t), "20260613T045834Z");
        assert_eq!(utc_stamp(SystemTime::UNIX_EPOCH), "19700101T000000Z");
        // 2000-02-29 (a leap day) 12:00:00.
        assert_eq!(
            utc_stamp(SystemTime::UNIX_EPOCH + Duration::from_secs(951_825_600)),
            "20000229T120000Z"
        );
    }
}
