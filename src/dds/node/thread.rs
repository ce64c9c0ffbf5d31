//! The DDS thread: [`spawn`] starts it (the participant, the node and its entities, the poll
//! and its waker, then the real-time setup) and returns once every entity exists;
//! [`DdsThread::finish`] stops it within a grace, and its teardown drops the entities, the
//! node and the participant in that order, timing each.

use ros2_client::{Context, NodeName, NodeOptions};
use std::sync::atomic::AtomicBool;
use std::sync::mpsc::{Receiver, Sender};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use crate::dds::error::{dds, NodeError};
use crate::dds::link::DdsEnd;
use crate::dds::names::NodeIdentity;
use crate::dds::options::context_options;
use crate::ros::params::ParamStore;

use super::entities::{self, Endpoints, Entities, Grow};
use super::event_loop::serve;
use super::ready::WAKE;
use super::realtime::{setup_realtime, DdsRealtime};
use super::report::DdsReport;

/// The running DDS thread.
pub struct DdsThread {
    join: JoinHandle<()>,
    /// The thread's report, sent as soon as it stops serving (before its teardown).
    report: Receiver<DdsReport>,
    /// Wakes the thread: after each tick, and to make it notice `stop`.
    pub waker: Arc<mio::Waker>,
    /// What its real-time setup did (empty without one).
    pub notes: Vec<String>,
}

/// How long [`DdsThread::finish`] waits for the participant's teardown (the dispose messages
/// that tell peers we left, and RustDDS's threads joining) before the node exits without it;
/// peers then see it leave when its lease ends.
pub const TEARDOWN_GRACE: Duration = Duration::from_millis(1500);

impl DdsThread {
    /// Wakes the thread (its `stop` flag must be set), takes its report and waits for its
    /// teardown, both within `grace`. A thread that takes longer is left to the process's exit,
    /// with a warning that says so: a node must stop promptly when asked even if RustDDS does
    /// not.
    pub fn finish(self, grace: Duration) -> DdsReport {
        let _ = self.waker.wake();
        let t0 = Instant::now();
        // A thread stuck inside RustDDS (seen once after a 10 s network cut) must not keep
        // the node from exiting: its report is waited for within the same grace.
        let report = match self.report.recv_timeout(grace) {
            Ok(r) => r,
            Err(_) => {
                log::warn!(
                    "the DDS thread did not stop serving within {} ms of the stop; exiting \
                     without its report (its counts read 0)",
                    grace.as_millis()
                );
                return DdsReport::default();
            }
        };
        while !self.join.is_finished() && t0.elapsed() < grace {
            std::thread::sleep(Duration::from_millis(5));
        }
        if self.join.is_finished() {
            let _ = self.join.join();
        } else {
            log::warn!(
                "the DDS participant's teardown did not finish within {} ms; exiting without it \
                 (peers see the node leave when its lease ends)",
                grace.as_millis()
            );
        }
        report
    }
}

/// What the thread tells [`spawn`] once it has started: its waker and real-time notes.
type Ready = Result<(Arc<mio::Waker>, Vec<String>), NodeError>;

/// Starts the node on its own thread; returns once every entity exists (or why not). With `rt`
/// the thread (and RustDDS's event loop) runs under SCHED_FIFO where permitted, set once the
/// participant's own threads exist so that they do not inherit it.
pub fn spawn(
    id: NodeIdentity,
    endpoints: Endpoints,
    link: DdsEnd,
    stop: Arc<AtomicBool>,
    rt: Option<DdsRealtime>,
) -> Result<DdsThread, NodeError> {
    let (ready_tx, ready_rx) = std::sync::mpsc::channel();
    let (report_tx, report) = std::sync::mpsc::channel();
    let join = std::thread::Builder::new()
        .name("quadsim-dds".into())
        .spawn(move || run(&id, &endpoints, &link, &stop, rt, &ready_tx, &report_tx))
        .map_err(NodeError::Thread)?;
    match ready_rx.recv() {
        Ok(Ok((waker, notes))) => Ok(DdsThread {
            join,
            report,
            waker,
            notes,
        }),
        Ok(Err(e)) => Err(e),
        Err(_) => Err(NodeError::ThreadDied),
    }
}

/// The DDS thread's body: starts the node, says so (or why not), serves until stopped, sends
/// the report and tears the node down.
fn run(
    id: &NodeIdentity,
    endpoints: &Endpoints,
    link: &DdsEnd,
    stop: &AtomicBool,
    rt: Option<DdsRealtime>,
    ready_tx: &Sender<Ready>,
    report_tx: &Sender<DdsReport>,
) {
    let (ctx, mut node, mut e, poll, waker) = match start(id, endpoints) {
        Ok(started) => started,
        Err(err) => {
            let _ = ready_tx.send(Err(err));
            return;
        }
    };
    let notes = rt.map(setup_realtime).unwrap_or_default();
    let _ = ready_tx.send(Ok((waker, notes)));
    let store = ParamStore::new(endpoints.config.clone(), endpoints.use_sim_time);
    let mut grow = Grow {
        dp: ctx.domain_participant(),
        node: &mut node,
        endpoints,
    };
    let report = serve(&mut e, &mut grow, poll, link, stop, store);
    let _ = report_tx.send(report);
    teardown(e, node, ctx);
}

/// The participant, its node, the node's entities (registered with the poll) and the poll's
/// waker.
type Started = (
    Context,
    ros2_client::Node,
    Entities,
    mio::Poll,
    Arc<mio::Waker>,
);

/// Makes the participant, the node, its entities and the poll they are registered with.
fn start(id: &NodeIdentity, endpoints: &Endpoints) -> Result<Started, NodeError> {
    let ctx = Context::with_options(context_options(id.domain_id, id.enclave.as_ref()))
        .map_err(dds("context"))?;
    let mut node = ctx
        .new_node(
            NodeName::new(&id.namespace, &id.name).map_err(dds("node name"))?,
            NodeOptions::new()
                .enable_rosout(true)
                .start_parameter_services(false),
        )
        .map_err(dds("node"))?;
    let mut e = entities::create(&ctx, &mut node, id, endpoints)?;
    let poll = mio::Poll::new().map_err(dds("poll"))?;
    let waker = Arc::new(mio::Waker::new(poll.registry(), WAKE).map_err(dds("waker"))?);
    entities::register(&mut e, poll.registry()).map_err(dds("register"))?;
    Ok((ctx, node, e, poll, waker))
}

/// Drops the entities, the node and the participant in that order, timing each: a slow one is
/// logged by name (at `debug`, or `warn` past half of [`TEARDOWN_GRACE`]).
fn teardown(e: Entities, node: ros2_client::Node, ctx: Context) {
    let t0 = Instant::now();
    drop(e);
    let endpoints = t0.elapsed();
    drop(node);
    let node = t0.elapsed();
    drop(ctx);
    let all = t0.elapsed();
    let ms = |d: Duration| d.as_millis();
    let text = format!(
        "endpoints {} ms, node {} ms, participant {} ms",
        ms(endpoints),
        ms(node - endpoints),
        ms(all - node)
    );
    if all > TEARDOWN_GRACE / 2 {
        log::warn!("slow DDS teardown: {text}");
    } else {
        log::debug!("DDS teardown: {text}");
    }
}
