//! `quadsim run`: ROS arguments and config layering, then the node, then its exit summary.

use anyhow::{Context, Result};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use quadsim::config::NODE_NAME;
use quadsim::dds::node::NodeIdentity;
use quadsim::ros::args::RosArgs;
use quadsim::ros::topics::default_namespace;
use quadsim::runtime::launch::{self, NodeSetup, NodeSummary};
use quadsim::time::SimTime;

use crate::cmd_common::{default_recording, layered_config, node_names};

pub fn node(
    config: Option<&Path>,
    duration: Option<f64>,
    record: Option<PathBuf>,
    no_record: bool,
    live: Option<String>,
    ros: &RosArgs,
) -> Result<ExitCode> {
    let (mut cfg, use_sim_time) = layered_config(config, ros, NODE_NAME)?;
    let (namespace, name) = node_names(ros, default_namespace(&cfg), NODE_NAME)?;
    let remaps = ros.remaps(&namespace, &name)?;
    let domain_id = quadsim::dds::node::domain_from_env()?;
    let mut identity = NodeIdentity {
        namespace,
        name,
        domain_id,
        enclave: None,
        remaps,
    };
    identity.enclave = secure(&identity.fully_qualified(), ros.enclave.as_deref())?;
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
        Some(record.unwrap_or_else(|| default_recording(Path::new(&cfg.record.dir))))
    };
    // `--live` with no address takes the config's.
    if let Some(a) = live {
        cfg.live.enabled = true;
        if !a.is_empty() {
            cfg.live.address = a;
        }
    }
    let live = cfg
        .live
        .enabled
        .then(|| quadsim::live::parse_address(&cfg.live.address))
        .transpose()
        .context("live.address")?;
    let clock = cfg.clock;
    let recording = record.clone();
    let summary = launch::run(
        NodeSetup {
            config: cfg,
            identity,
            record,
            max_ticks,
            use_sim_time,
            live,
        },
        |id| {
            // Scripts and tests wait for this exact line (target `quadsim`): keep its form.
            log::info!(
                target: "quadsim",
                "node {} up on domain {} ({:?} clock)",
                id.fully_qualified(),
                id.domain_id,
                clock
            );
            match &recording {
                Some(p) => log::info!(target: "quadsim", "recording to {}", p.display()),
                None => log::info!(target: "quadsim", "not recording"),
            }
        },
        |err| {
            // On stdout too, where a script watching the run reads it.
            out!("quadsim: error: the recorder failed, the simulation goes on without recording: {err}");
        },
    )?;
    Ok(print_node_summary(&summary))
}

/// The enclave of the node `node` (fully qualified; `enclave` if given) under the
/// ROS_SECURITY_* variables: `None` when security is off, or under Permissive when it cannot be
/// had (said in a warning); an error under Enforce.
pub fn secure(
    node: &str,
    enclave: Option<&str>,
) -> Result<Option<quadsim::dds::security::Enclave>> {
    use quadsim::dds::security::{resolve, Security, SecurityEnv};
    let env = SecurityEnv::from_env()?;
    let name = enclave.unwrap_or(node).to_string();
    Ok(match resolve(&env, &name, cfg!(feature = "security"))? {
        Security::Off => None,
        Security::Unsecured(why) => {
            log::warn!("{why}: running UNSECURED (ROS_SECURITY_STRATEGY=Permissive)");
            None
        }
        Security::Secured(e) => {
            log::info!(
                target: "quadsim",
                "security: enclave {} ({:?}) from {}",
                e.name,
                e.strategy,
                e.dir.display()
            );
            Some(e)
        }
    })
}

/// The exit summary's line of the services: requests, and replies that waited for their
/// client's reply reader.
fn print_services(d: &quadsim::dds::node::DdsReport) {
    out!(
        "  services: {} requests, {} undecodable; {} replies waited for their client's reply reader ({} written unmatched); {} replies failed",
        d.requests, d.request_errors, d.replies_held, d.replies_unmatched, d.reply_errors
    );
}

/// The exit summary; a failed recording makes the exit code non-zero.
fn print_node_summary(s: &NodeSummary) -> ExitCode {
    let c = &s.counters;
    let p = &s.lateness;
    let us = |ns: u64| ns as f64 / 1000.0;
    out!(
        "quadsim run: {} ticks ({:.3} s sim){}",
        c.ticks,
        (c.ticks * s.period_ns) as f64 * 1e-9,
        match s.realtime.notes.join(", ") {
            n if n.is_empty() => n, // lockstep and fast: no real-time notes
            n => format!("; {n}"),
        }
    );
    if s.realtime.elapsed_ns > 0 {
        out!(
            "  wall time {:.3} s: {} ticks due, {} run (drift {})",
            s.realtime.elapsed_ns as f64 * 1e-9,
            s.realtime.due_ticks,
            c.ticks,
            c.ticks as i64 - s.realtime.due_ticks as i64
        );
    }
    if p.count > 0 {
        out!(
            "  lateness: p50 {:.1} us, p99 {:.1} us, p99.9 {:.1} us, max {:.1} us; {} ticks late by more than one period; {} publications skipped",
            us(p.p50_ns), us(p.p99_ns), us(p.p999_ns), us(p.max_ns), c.late_ticks, c.skipped
        );
    }
    out!(
        "  commands: {} accepted, {} rejected; failsafe engaged {} times; {} resets; DDS: {} published, {} publish errors, {} dropped before publishing",
        c.accepted, c.rejected, c.failsafe_engaged, c.resets, s.dds.published, s.dds.publish_errors, s.publish_dropped
    );
    print_services(&s.dds);
    if let Some(l) = &s.live {
        out!("  {l}");
    }
    let h = &s.dds.handoff;
    if h.publish.count() > 0 {
        let f = |h: &quadsim::stats::Histogram| {
            if h.count() == 0 {
                return "n/a (sim-time stamps)".to_string();
            }
            let p = h.percentiles();
            format!(
                "{:.1}/{:.1}/{:.1}/{:.1}",
                us(p.p50_ns),
                us(p.p99_ns),
                us(p.p999_ns),
                us(p.max_ns)
            )
        };
        out!(
            "  DDS handoff p50/p99/p99.9/max [us]: stamp -> queued {}; queued -> DDS thread {}; publish() of a tick {}",
            f(&h.stamp_to_queued), f(&h.queued_to_taken), f(&h.publish)
        );
    }
    out!(
        "  non-finite states: {}{}",
        c.non_finite,
        match s.halted_at {
            Some(t) => format!(" (run stopped at tick {t})"),
            None if c.non_finite > 0 => " (vehicle reset)".into(),
            None => String::new(),
        }
    );
    let recorded = match (&s.record_path, &s.record) {
        (Some(path), Some(Ok(stats))) => {
            let topics: Vec<String> = stats
                .per_topic
                .iter()
                .map(|(t, n)| format!("{t} {n}"))
                .collect();
            out!(
                "  recorded {} messages to {}: {}",
                stats.messages,
                path.display(),
                topics.join(", ")
            );
            out!("  recorder: {} messages dropped", c.recorder_dropped);
            ExitCode::SUCCESS
        }
        (Some(path), Some(Err(e))) => {
            eprintln!("quadsim: error: recording {} failed: {e}", path.display());
            ExitCode::FAILURE
        }
        _ => {
            out!("  not recorded");
            ExitCode::SUCCESS
        }
    };
    match s.halted_at {
        Some(t) => {
            eprintln!(
                "quadsim: error: a step produced a non-finite state at tick {t}; stopped (on_non_finite: stop)"
            );
            ExitCode::FAILURE
        }
        None => recorded,
    }
}
