//! `quadsim run`: assembles the node from its parts (config, recording, DDS thread, loop
//! thread), runs it until a signal or `--duration`, and tears it down in order so the recording
//! is finalized and every peer sees the node leave.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::SyncSender;
use std::sync::Arc;
use std::thread::JoinHandle;

use super::driver::{self, RealtimeSetup, ThreadPlan};
use super::session::{Counters, FailsafeChange, Session};
use crate::config::{ClockMode, Config};
use crate::dds::link::{link, LoopEnd};
use crate::dds::node::{self, DdsReport, DdsThread, NodeError, NodeIdentity};
use crate::live::{LiveServer, LiveSink};
use crate::record::{Extras, RecordError, RecordStats, RecorderWatch, SessionLog};
use crate::ros::topics::{Naming, Topics};
use crate::stats::Percentiles;

/// Everything `quadsim run` was asked for, already parsed.
#[derive(Clone, Debug)]
pub struct NodeSetup {
    pub config: Config,
    pub identity: NodeIdentity,
    /// Where to record; `None` for no recording.
    pub record: Option<PathBuf>,
    /// Stop after this many ticks (`--duration`).
    pub max_ticks: Option<u64>,
    /// The `use_sim_time` parameter given at start (`-p`, params files).
    pub use_sim_time: bool,
    /// Serve the live view on this address.
    pub live: Option<std::net::SocketAddr>,
}

#[derive(Debug, thiserror::Error)]
pub enum LaunchError {
    #[error("cannot record to {path}: {err}")]
    RecordPath { path: String, err: std::io::Error },
    #[error(transparent)]
    Record(#[from] RecordError),
    #[error(transparent)]
    Live(#[from] crate::live::LiveError),
    #[error(transparent)]
    Node(#[from] NodeError),
    #[error("cannot start the loop thread: {0}")]
    Thread(std::io::Error),
    #[error("cannot install signal handlers: {0}")]
    Signals(std::io::Error),
}

/// What a node session did, for the exit summary.
#[derive(Debug)]
pub struct NodeSummary {
    pub counters: Counters,
    pub lateness: Percentiles,
    pub period_ns: u64,
    pub realtime: RealtimeSetup,
    pub failsafe_changes: Vec<FailsafeChange>,
    /// The tick at which a non-finite state stopped the run (`on_non_finite: stop`).
    pub halted_at: Option<u64>,
    pub dds: DdsReport,
    pub publish_dropped: u64,
    pub record_path: Option<PathBuf>,
    pub record: Option<Result<RecordStats, RecordError>>,
    /// What the live view served and dropped.
    pub live: Option<crate::live::LiveSummary>,
}

/// The recording file a start created, and the directories it made for it: removed again when
/// dropped before [`Created::keep`], so a node that fails to start (DDS, security, the live
/// view's address, the loop thread, the recording's start) leaves no empty `.mcap` behind.
#[derive(Debug)]
struct Created {
    path: PathBuf,
    /// The path was free or a regular file before (never remove a device, a FIFO, a symlink).
    remove: bool,
    /// Directories made for it, innermost first.
    dirs: Vec<PathBuf>,
}

impl Created {
    /// The session started: the file is its recording.
    fn keep(mut self) {
        self.remove = false;
        self.dirs.clear();
    }
}

impl Drop for Created {
    fn drop(&mut self) {
        if self.remove {
            let _ = std::fs::remove_file(&self.path);
        }
        for d in &self.dirs {
            // Only an empty one: anything else in it is not ours.
            let _ = std::fs::remove_dir(d);
        }
    }
}

/// Creates the recording file (and its directory): first of all, so that an unusable path fails
/// before any DDS traffic, and so that a SIGKILL leaves a file from the first tick on.
fn open_recording(path: &PathBuf) -> Result<(BufWriter<File>, Created), LaunchError> {
    let err = |err| LaunchError::RecordPath {
        path: path.display().to_string(),
        err,
    };
    let parent = path.parent().filter(|d| !d.as_os_str().is_empty());
    let mut created = Created {
        path: path.clone(),
        remove: false,
        dirs: parent
            .into_iter()
            .flat_map(Path::ancestors)
            .take_while(|d| !d.as_os_str().is_empty() && std::fs::symlink_metadata(d).is_err())
            .map(PathBuf::from)
            .collect(),
    };
    if let Some(dir) = parent {
        std::fs::create_dir_all(dir).map_err(err)?;
    }
    let free_or_file = std::fs::symlink_metadata(path).map_or(true, |m| m.file_type().is_file());
    let file = File::create(path).map_err(err)?;
    created.remove = free_or_file;
    Ok((BufWriter::with_capacity(1 << 20, file), created))
}

/// Starts the session's recording: the `quadsim` metadata (effective config, node, clock, the
/// stamp offset that maps log times to ticks) and the config attachment.
fn start_log(
    w: BufWriter<File>,
    topics: &[Topics],
    config: &Config,
    node: &str,
    naming: &Naming,
    stamp_offset_ns: u64,
    security: &str,
) -> Result<SessionLog<BufWriter<File>>, RecordError> {
    let yaml = config.to_yaml();
    let mut metadata = BTreeMap::from([
        ("version".into(), env!("CARGO_PKG_VERSION").into()),
        ("mode".into(), "run".into()),
        ("config".into(), yaml.clone()),
        ("period_ns".into(), config.period_ns().to_string()),
        ("seed".into(), config.seed.to_string()),
        ("stamp_offset_ns".into(), stamp_offset_ns.to_string()),
        ("node".into(), node.to_string()),
        ("clock".into(), format!("{:?}", config.clock).to_lowercase()),
        ("security".into(), security.to_string()),
    ]);
    if !naming.remaps.is_empty() {
        metadata.insert("remaps".into(), naming.remaps.to_lines());
    }
    let extras = Extras {
        tf: true,
        clock: config.clock != ClockMode::Realtime,
        diagnostics: true,
        parameter_events: true,
        markers: config.publish.markers_rate_hz > 0.0,
        robot_description: true,
        input_events: true,
    };
    SessionLog::start(w, topics, &config.qos, extras, metadata, &yaml)
}

/// How long after the loop thread reads the clocks tick 0 is due in `realtime` [ns]: time for
/// the recording's start and the session's setup.
const EPOCH_LEAD_NS: u64 = 5_000_000;

/// CLOCK_REALTIME [ns since the Unix epoch] and CLOCK_MONOTONIC [ns] at (nearly) one instant:
/// the wall clock read between two monotonic reads, paired with their midpoint.
fn wall_and_monotonic_ns() -> (u64, u64) {
    let m0 = crate::os::monotonic_ns();
    let wall = crate::os::realtime_ns();
    let m1 = crate::os::monotonic_ns();
    (wall, m0 + (m1 - m0) / 2)
}

/// Runs the node until SIGINT/SIGTERM or `max_ticks`; `on_ready` is called once DDS is up, and
/// `on_record_error` (off the loop thread) as soon as the recorder fails, with why.
pub fn run(
    setup: NodeSetup,
    on_ready: impl FnOnce(&NodeIdentity),
    on_record_error: impl FnOnce(&str),
) -> Result<NodeSummary, LaunchError> {
    let NodeSetup {
        config,
        identity,
        record,
        max_ticks,
        use_sim_time,
        live,
    } = setup;
    let stop = stop_on_signals()?;
    // The recording is opened first: an unusable path fails before any DDS traffic. Until the
    // session has started, `created` removes it again on any error.
    let (file, created) = record.as_ref().map(open_recording).transpose()?.unzip();
    let naming = identity.naming();
    let topics = naming.fleet(&config);
    let robot_description = crate::ros::urdf::description_cdr(&config);
    // The live view listens before any DDS traffic: a taken address fails here.
    let (live, live_sink) = match live {
        Some(addr) => start_live(addr, &topics, &config, robot_description.clone())?,
        None => (None, None),
    };
    let plan = driver::thread_plan(config.clock, &config.realtime);
    let dds_stop = Arc::new(AtomicBool::new(false));
    let endpoints = endpoints(&config, &topics, use_sim_time, robot_description);
    let (loop_end, mut dds) = start_dds(&identity, &config, endpoints, &dds_stop, plan.as_ref())?;
    on_ready(&identity);

    let period_ns = config.period_ns();
    let (started_tx, started_rx) = std::sync::mpsc::sync_channel(1);
    let looper = LoopStart {
        name: identity.fully_qualified(),
        naming,
        security: recorded_security(&identity),
        config,
        plan,
        file,
        topics,
        loop_end,
        live_sink,
        started: started_tx,
        stop,
        max_ticks,
    }
    .spawn()?;
    let watch = match started_rx.recv() {
        Ok(Ok(watch)) => {
            if let Some(c) = created {
                c.keep();
            }
            watch
        }
        failed => {
            dds_stop.store(true, Ordering::Relaxed);
            dds.finish(node::TEARDOWN_GRACE);
            let _ = looper.join();
            return Err(match failed {
                Ok(Err(e)) => e.into(),
                _ => LaunchError::Thread(std::io::Error::other("the loop thread ended at start")),
            });
        }
    };
    report_recorder_failure(&looper, watch.as_ref(), on_record_error);
    let (session, mut realtime) = looper
        .join()
        .unwrap_or_else(|p| std::panic::resume_unwind(p))
        .expect("the loop thread started its session");
    realtime.notes.extend(std::mem::take(&mut dds.notes));

    dds_stop.store(true, Ordering::Relaxed);
    let dds_report = dds.finish(node::TEARDOWN_GRACE);
    Ok(summarize(
        session, realtime, dds_report, period_ns, record, live,
    ))
}

/// The flag the first SIGINT/SIGTERM sets: a clean stop. A second one while stopping exits at
/// once (exit code 1), as users expect from a second Ctrl-C.
fn stop_on_signals() -> Result<Arc<AtomicBool>, LaunchError> {
    use signal_hook::consts::{SIGINT, SIGTERM};
    use signal_hook::flag;
    let stop = Arc::new(AtomicBool::new(false));
    [SIGINT, SIGTERM]
        .into_iter()
        .try_for_each(|sig| {
            flag::register_conditional_shutdown(sig, 1, stop.clone())?;
            flag::register(sig, stop.clone()).map(|_| ())
        })
        .map_err(LaunchError::Signals)?;
    Ok(stop)
}

/// Starts the live view on `addr` with the node's channels (`/clock` in sim time only, where it
/// is published): the server and the loop's sink.
fn start_live(
    addr: std::net::SocketAddr,
    topics: &[Topics],
    config: &Config,
    robot_description: Vec<u8>,
) -> Result<(Option<LiveServer>, Option<LiveSink>), LaunchError> {
    let sim_clock = config.clock != ClockMode::Realtime;
    let (spec, map) = crate::live::sink::node_spec(topics, robot_description, sim_clock);
    let mut server = LiveServer::start(addr, spec)?;
    log::info!(
        target: "quadsim",
        "live view on ws://{} (Foxglove/Lichtblick: Open connection)",
        server.address
    );
    let sink = server.sink().map(|s| s.with_map(map));
    Ok((Some(server), sink))
}

/// The DDS thread, with the node's endpoints, and the loop's end of the link to it.
fn start_dds(
    identity: &NodeIdentity,
    config: &Config,
    endpoints: node::Endpoints,
    dds_stop: &Arc<AtomicBool>,
    plan: Option<&ThreadPlan>,
) -> Result<(LoopEnd, DdsThread), LaunchError> {
    let depth = config.publish.queue_depth;
    let (mut loop_end, dds_end) = link(depth * 3, 64 * endpoints.topics.len());
    let dds = node::spawn(
        identity.clone(),
        endpoints,
        dds_end,
        dds_stop.clone(),
        dds_realtime(plan),
    )?;
    loop_end.dds = Some(dds.waker.clone());
    Ok((loop_end, dds))
}

/// What the DDS thread creates: every topic, service and parameter of the node.
fn endpoints(
    config: &Config,
    topics: &[Topics],
    use_sim_time: bool,
    robot_description: Vec<u8>,
) -> node::Endpoints {
    node::Endpoints {
        topics: topics.to_vec(),
        vehicle_resets: config.fleet.named(),
        qos: config.qos.clone(),
        flow: match config.clock {
            ClockMode::Realtime => node::WriterFlow::KeepLast,
            ClockMode::Lockstep | ClockMode::Fast => node::WriterFlow::Lossless,
        },
        config: config.clone(),
        use_sim_time,
        robot_description,
    }
}

/// The DDS thread's real-time scheduling under `plan`, if it has a priority: below the loop, on
/// the CPUs other than the loop's (see `dds::node::realtime`).
fn dds_realtime(plan: Option<&ThreadPlan>) -> Option<node::DdsRealtime> {
    plan.and_then(|p| {
        Some(node::DdsRealtime {
            priority: p.dds_priority?,
            event_loop_priority: p.event_loop_priority,
            cpus: p.other_cpus.clone(),
        })
    })
}

/// What the recording says about security: the enclave's name and strategy, never a key.
fn recorded_security(identity: &NodeIdentity) -> String {
    identity.enclave.as_ref().map_or("off".to_string(), |e| {
        format!("enclave {} ({:?})", e.name, e.strategy)
    })
}

/// What the loop thread's session is made of.
struct LoopStart {
    config: Config,
    plan: Option<ThreadPlan>,
    /// The recording's file, `None` without one.
    file: Option<BufWriter<File>>,
    topics: Vec<Topics>,
    /// The node's fully qualified name.
    name: String,
    /// Its topics' names (a spawned vehicle's too).
    naming: Naming,
    security: String,
    loop_end: LoopEnd,
    live_sink: Option<LiveSink>,
    /// Told once the session has started (the recorder's watch), or why it could not.
    started: SyncSender<Result<Option<RecorderWatch>, RecordError>>,
    stop: Arc<AtomicBool>,
    max_ticks: Option<u64>,
}

/// The loop thread's result: the session and how its real-time loop ran, or `None` when it did
/// not start (said on `started`).
type LoopOutcome = Option<(Session, RealtimeSetup)>;

impl LoopStart {
    fn spawn(self) -> Result<JoinHandle<LoopOutcome>, LaunchError> {
        std::thread::Builder::new()
            .name("quadsim-loop".into())
            .spawn(move || self.run())
            .map_err(LaunchError::Thread)
    }

    /// On the loop thread: starts the recording and the session, then runs it.
    ///
    /// The wall clock and the monotonic clock are read together and tick 0 put `EPOCH_LEAD_NS`
    /// after that on both, so that header stamps are the wall-clock due time of their tick: the
    /// recording's start, the session's setup (about 0.5 ms here) and the real-time setup happen
    /// before tick 1 is due, instead of between the stamps' epoch and the schedule's (every stamp
    /// was that much early). The recorder thread inherits the loop thread's scheduling when the
    /// recording starts: the loop thread takes the recorder's priority first and its own after
    /// (see `driver::ThreadPlan`).
    fn run(self) -> LoopOutcome {
        let LoopStart {
            config,
            plan,
            file,
            topics,
            name,
            naming,
            security,
            loop_end,
            live_sink,
            started,
            stop,
            max_ticks,
        } = self;
        let (mode, rt) = (config.clock, &config.realtime);
        let (stamp_offset_ns, start_ns) = match mode {
            ClockMode::Realtime => {
                let (wall, mono) = wall_and_monotonic_ns();
                (wall + EPOCH_LEAD_NS, Some(mono + EPOCH_LEAD_NS))
            }
            ClockMode::Lockstep | ClockMode::Fast => (0, None),
        };
        let recorder_note = file
            .is_some()
            .then(|| driver::prepare_recorder(plan.as_ref()))
            .flatten();
        let log = match file
            .map(|w| {
                start_log(
                    w,
                    &topics,
                    &config,
                    &name,
                    &naming,
                    stamp_offset_ns,
                    &security,
                )
            })
            .transpose()
        {
            Ok(log) => log,
            Err(e) => {
                let _ = started.send(Err(e));
                return None;
            }
        };
        let mut session = Session::new(&config, loop_end, log, stamp_offset_ns, name, naming);
        session.set_live(live_sink);
        let mut setup = driver::prepare(mode, rt, plan.as_ref());
        setup.start_ns = start_ns;
        setup.notes.extend(recorder_note);
        let _ = started.send(Ok(session.recorder_watch()));
        let setup = driver::run(mode, &mut session, &stop, max_ticks, rt, setup);
        Some((session, setup))
    }
}

/// While the loop runs (this thread has nothing else to do): reports a failed recorder once.
fn report_recorder_failure(
    looper: &JoinHandle<LoopOutcome>,
    watch: Option<&RecorderWatch>,
    on_record_error: impl FnOnce(&str),
) {
    let mut on_record_error = Some(on_record_error);
    while !looper.is_finished() {
        if let Some(e) = watch.and_then(|w| w.error()) {
            if let Some(report) = on_record_error.take() {
                report(e);
            }
        }
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
}

/// The exit summary of a session that ran.
fn summarize(
    session: Session,
    realtime: RealtimeSetup,
    dds: DdsReport,
    period_ns: u64,
    record_path: Option<PathBuf>,
    live: Option<LiveServer>,
) -> NodeSummary {
    let lateness = session.session_lateness();
    let publish_dropped = session.publish_dropped();
    let failsafe_changes = session.failsafe_changes().to_vec();
    let halted_at = session.halted_at();
    let (counters, record_result) = session.finish();
    NodeSummary {
        counters,
        lateness,
        period_ns,
        realtime,
        failsafe_changes,
        halted_at,
        dds,
        publish_dropped,
        record_path,
        record: record_result,
        live: live.map(LiveServer::finish),
    }
}
