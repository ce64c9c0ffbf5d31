//! `quadsim sim`: an offline run of a scenario.

use anyhow::{Context, Result};
use indicatif::{ProgressBar, ProgressStyle};
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::{Duration, Instant};

use crate::cmd_common::{default_recording, layered_config, node_names};
use quadsim::config::NODE_NAME;
use quadsim::ros::args::RosArgs;
use quadsim::ros::topics::{default_namespace, fully_qualified, Naming};
use quadsim::runtime::offline;
use quadsim::scenario::Scenario;

pub fn sim(
    scenario_path: &Path,
    config: Option<&Path>,
    out: Option<PathBuf>,
    no_record: bool,
    ros: &RosArgs,
) -> Result<ExitCode> {
    let (config, _) = layered_config(config, ros, NODE_NAME)?;
    let text = std::fs::read_to_string(scenario_path)
        .with_context(|| format!("cannot read scenario {}", scenario_path.display()))?;
    let scenario =
        Scenario::from_yaml(&text).with_context(|| scenario_path.display().to_string())?;
    scenario.check_vehicles(&offline::vehicle_names(&config))?;
    // The recording names the node and topics as a `run` with these ROS arguments would.
    let (namespace, name) = node_names(ros, default_namespace(&config), NODE_NAME)?;
    let names = offline::SimNames {
        node: fully_qualified(&namespace, &name),
        naming: Naming {
            remaps: ros.remaps(&namespace, &name)?,
            namespace,
        },
        scenario: scenario_path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default(),
    };
    let out =
        (!no_record).then(|| out.unwrap_or_else(|| default_recording(Path::new("recordings"))));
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
    let (summary, w) = offline::run(&config, &scenario, &text, &names, file, |done, total| {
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
    out!(
        "quadsim sim: {} ticks, {:.3} s sim in {:.3} s ({:.0}x real time); final p=[{:?}, {:?}, {:?}] \
         q=[{:?}, {:?}, {:?}, {:?}] v=[{:?}, {:?}, {:?}] w=[{:?}, {:?}, {:?}]; saturated ticks {}{rec}",
        summary.ticks,
        summary.sim_time.as_secs_f64(),
        wall,
        summary.sim_time.as_secs_f64() / wall.max(1e-9),
        b.p.x, b.p.y, b.p.z, b.q.w, b.q.i, b.q.j, b.q.k, b.v.x, b.v.y, b.v.z, b.w.x, b.w.y, b.w.z,
        summary.saturated_ticks,
    );
    match summary.stopped_at {
        Some(t) => {
            eprintln!(
                "quadsim: error: a step produced a non-finite state at tick {t}; stopped (on_non_finite: stop)"
            );
            Ok(ExitCode::FAILURE)
        }
        None => {
            if summary.non_finite > 0 {
                log::error!(
                    "{} steps produced a non-finite state; the vehicle was reset each time",
                    summary.non_finite
                );
            }
            Ok(ExitCode::SUCCESS)
        }
    }
}
