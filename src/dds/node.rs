//! The DDS side of `quadsim run` (ros2-client): one thread that owns the node, publishes what
//! the loop queues, takes each vehicle's commands, serves `~/reset`, `~/step`, the parameter
//! and Simulation Interfaces services and each fleet vehicle's `/<name>/reset`, and makes (or
//! drops) a vehicle's endpoints when one is spawned (or deleted). Nothing here runs on the loop
//! thread: `publish()` and `take()` cost microseconds and a stalled reliable reader could
//! otherwise block the loop.

use ros2_client::dds::rustdds::{self, DomainParticipant, QosPolicies, TopicKind};
use ros2_client::qos::{
    Durability as DdsDurability, History, Reliability as DdsReliability, WhenFull,
};
use ros2_client::{
    Context, ContextOptions, MessageTypeName, NodeName, NodeOptions, Publisher, QosProfile,
    Subscription,
};
use std::collections::HashMap;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::Receiver;
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use crate::config::{ClockMode, Config, ParamValue, QosParams};
use crate::dds::link::{DdsEnd, Reply, Request, VehicleEndpoints};
use crate::dds::raw::RawCdr;
use crate::dds::service::{DualServer, ReplyTo};
use crate::engine::VehicleCommand;
use crate::os;
use crate::ros::msgs::{from_cdr, to_cdr, Command, StepRequest, StepResponse, TriggerResponse};
use crate::ros::params::{ParamService, ParamStore};
use crate::ros::qos::{Durability, Qos, Reliability};
use crate::ros::schema::{self, type_hash_user_data, MsgType, SrvType};
use crate::ros::sim_interfaces::{SimRequest, SimResponse, SimService};
use crate::ros::topics::Topics;
use crate::stats::Histogram;

macro_rules! messages {
    ($($t:ty),*) => { $(impl ros2_client::Message for $t {})* };
}
messages!(WireCommand);

/// A `quadsim_msgs/Command` as the subscription takes it (the core's type, decoded as is).
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(transparent)]
pub struct WireCommand(pub Command);

/// The node's identity in the ROS graph.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct NodeIdentity {
    /// Absolute namespace, `/quad` by default (`/` for the root).
    pub namespace: String,
    pub name: String,
    pub domain_id: u16,
    /// The SROS2 enclave the participant authenticates with (`None`: unsecured).
    pub enclave: Option<crate::dds::security::Enclave>,
}

impl NodeIdentity {
    pub fn fully_qualified(&self) -> String {
        if self.namespace == "/" {
            format!("/{}", self.name)
        } else {
            format!("{}/{}", self.namespace, self.name)
        }
    }
}

/// Normalizes a namespace to absolute form without a trailing slash (`quad/` → `/quad`).
pub fn absolute_namespace(ns: &str) -> String {
    let t = ns.trim_matches('/');
    if t.is_empty() {
        "/".into()
    } else {
        format!("/{t}")
    }
}

#[derive(Debug, thiserror::Error)]
pub enum NodeError {
    /// Creating `what` (an entity, or the topic or service it is for) failed.
    #[error("DDS: {what}")]
    Dds {
        what: String,
        #[source]
        source: DdsCause,
    },
    /// A recorded channel's type name is not `pkg/msg/Type`.
    #[error("DDS: type {0} is not pkg/msg/Type")]
    TypeName(String),
    #[error("DDS: cannot start the DDS thread")]
    Thread(#[source] std::io::Error),
    #[error("DDS: the DDS thread died while starting")]
    ThreadDied,
    #[error("ROS_DOMAIN_ID must be 0..=232 (got {0:?})")]
    DomainId(String),
    #[error("DDS: a node needs at least one vehicle")]
    NoVehicle,
}

/// The ros2-client (or mio) error behind a [`NodeError::Dds`].
#[derive(Debug, thiserror::Error)]
pub enum DdsCause {
    #[error(transparent)]
    Create(#[from] ros2_client::CreateError),
    #[error(transparent)]
    Node(#[from] ros2_client::NodeCreateError),
    #[error("invalid name: {0}")]
    Name(#[from] ros2_client::names::NameError),
    #[error(transparent)]
    Io(#[from] std::io::Error),
    /// A raw RustDDS entity (the services' readers and writers).
    #[error(transparent)]
    Dds(#[from] ros2_client::dds::rustdds::dds::CreateError),
}

/// The DDS domain from `ROS_DOMAIN_ID` (0 when unset or empty), as rcl reads it.
pub fn domain_from_env() -> Result<u16, NodeError> {
    match std::env::var("ROS_DOMAIN_ID") {
        Ok(v) if !v.trim().is_empty() => v
            .trim()
            .parse::<u16>()
            .ok()
            .filter(|d| *d <= 232)
            .ok_or(NodeError::DomainId(v)),
        _ => Ok(0),
    }
}

/// A participant's options: its domain and, with an enclave, DDS Security from its files.
pub(crate) fn context_options(
    domain_id: u16,
    enclave: Option<&crate::dds::security::Enclave>,
) -> ContextOptions {
    let opts = ContextOptions::new().domain_id(domain_id);
    #[cfg(feature = "security")]
    if let Some(e) = enclave {
        // sros2 writes the private key unencrypted.
        return opts.enable_security(&e.dir, String::new());
    }
    #[cfg(not(feature = "security"))]
    let _ = enclave;
    opts
}

/// `map_err(dds(what))`: the error of creating `what`, with its cause.
pub(crate) fn dds<E: Into<DdsCause>>(what: &str) -> impl FnOnce(E) -> NodeError + '_ {
    move |e| NodeError::Dds {
        what: what.to_owned(),
        source: e.into(),
    }
}

/// What a reliable writer does when a reader has not acknowledged what it holds.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum WriterFlow {
    /// Never waits: keep-last keeps the newest `depth` samples, acknowledged or not, and a
    /// reader that fell behind (an outage) is repaired from those (real time: the newest state
    /// matters, and the repair after any outage is bounded by the depth).
    KeepLast,
    /// Keeps every unacknowledged sample (up to RustDDS's 8192) and waits up to 100 ms for
    /// acknowledgements when that window is full: every sample reaches a matched reader
    /// (lockstep and fast: time waits for the subscribers instead of losing states).
    Lossless,
}

pub(crate) fn profile(q: &Qos, flow: WriterFlow) -> QosProfile {
    QosProfile::publisher_default()
        .reliability(match q.reliability {
            Reliability::Reliable => DdsReliability::Reliable {
                when_full: match flow {
                    // max_blocking_time 0: the vendored RustDDS replaces the oldest sample
                    // (vendor/rustdds/QUADSIM_PATCH.md); a full send backlog fails at once
                    // and the DDS thread counts it.
                    WriterFlow::KeepLast => WhenFull::Fail,
                    WriterFlow::Lossless => WhenFull::Wait(Duration::from_millis(100)),
                },
            },
            Reliability::BestEffort => DdsReliability::BestEffort,
        })
        .durability(match q.durability {
            Durability::Volatile => DdsDurability::Volatile,
            Durability::TransientLocal => DdsDurability::TransientLocal,
        })
        .history(History::KeepLast {
            depth: q.depth as usize,
        })
}

/// Splits `/a/b/name` into (`/a/b`, `name`), `/name` into (`/`, `name`).
pub(crate) fn split_name(topic: &str) -> (&str, &str) {
    match topic.rsplit_once('/') {
        Some(("", base)) => ("/", base),
        Some((ns, base)) => (ns, base),
        None => ("/", topic),
    }
}

/// Counts of what the DDS thread did, for the exit summary and /diagnostics.
#[derive(Clone, Debug, Default)]
pub struct DdsReport {
    pub published: u64,
    /// `publish()` errors (a reliable reader's window was full).
    pub publish_errors: u64,
    pub commands_received: u64,
    /// Commands that arrived but failed to decode (`take()` errors); the session counts them
    /// as rejected (they reach it through [`DdsEnd::undecodable`]).
    pub command_errors: u64,
    pub requests: u64,
    /// Service requests that failed to decode (`receive_request()` errors).
    pub request_errors: u64,
    /// Service replies that could not be sent (`send_response()` errors).
    pub reply_errors: u64,
    pub handoff: Handoff,
}

/// Where a tick's state spends its time on the way out [ns], per published tick: from its
/// header stamp (the tick's wall-clock due time) until the loop queued it (the loop's wake-up
/// lateness and the step), from there until the DDS thread took it (its wake-up), and the
/// `publish()` calls of the tick (each stamps its sample's RTPS source timestamp as it starts).
#[derive(Clone, Debug, Default)]
pub struct Handoff {
    pub stamp_to_queued: Histogram,
    pub queued_to_taken: Histogram,
    pub publish: Histogram,
}

/// The DDS thread's real-time setup (see `runtime::driver::ThreadPlan`): SCHED_FIFO at
/// `priority`, below the loop's, on the loop's CPU; RustDDS's event loop at
/// `event_loop_priority` on any CPU.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct DdsRealtime {
    pub priority: u32,
    pub cpu: Option<usize>,
    pub event_loop_priority: Option<u32>,
}

/// Applies `rt` to the calling thread and the participant's event loop; says what took effect.
fn setup_realtime(rt: DdsRealtime) -> Vec<String> {
    let mut notes = Vec::new();
    let p = rt.priority;
    match os::set_fifo_priority(p) {
        Ok(()) => {
            notes.push(format!("DDS thread SCHED_FIFO priority {p}"));
            if let Some(cpu) = rt.cpu {
                match os::pin_to_cpu(cpu) {
                    Ok(()) => notes.push(format!("on CPU {cpu}")),
                    Err(e) => notes.push(format!("not pinned to CPU {cpu} ({e})")),
                }
            }
        }
        Err(e) => notes.push(format!("DDS thread SCHED_FIFO not permitted ({e})")),
    }
    let Some(ep) = rt.event_loop_priority else {
        return notes;
    };
    // RustDDS names it "RustDDS Participant <n> event loop" (`comm` keeps 15 bytes).
    let event_loops = os::threads_named("RustDDS Partici");
    if event_loops.is_empty() {
        notes.push("RustDDS event loop not found (normal scheduling)".into());
    }
    for tid in event_loops {
        match os::set_thread_fifo_priority(tid, ep) {
            Ok(()) => notes.push(format!("RustDDS event loop SCHED_FIFO priority {ep}")),
            Err(e) => notes.push(format!("RustDDS event loop SCHED_FIFO not permitted ({e})")),
        }
        // On the DDS thread's CPU, below it: it runs once the DDS thread has published the
        // whole tick and sleeps, and sends the tick's samples in one wake-up.
        if let Some(cpu) = rt.cpu {
            match os::set_thread_affinity(tid, &[cpu]) {
                Ok(()) => notes.push(format!("RustDDS event loop on CPU {cpu}")),
                Err(e) => notes.push(format!("RustDDS event loop not pinned ({e})")),
            }
        }
    }
    notes
}

/// One vehicle's writers, its `cmd` subscription and, in a named fleet, its `/<name>/reset`.
struct VehicleEntities {
    pose: Publisher<RawCdr>,
    twist: Publisher<RawCdr>,
    odom: Publisher<RawCdr>,
    imu: Publisher<RawCdr>,
    cmd: Subscription<WireCommand>,
    reset: Option<DualServer>,
}

/// The state, /tf, /clock and /diagnostics writers publish the CDR the loop encoded (the bytes
/// the recorder wrote).
struct Entities {
    /// One per vehicle, in the engine's order (`None`: deleted).
    vehicles: Vec<Option<VehicleEntities>>,
    tf: Publisher<RawCdr>,
    clock: Publisher<RawCdr>,
    diagnostics: Publisher<RawCdr>,
    markers: Publisher<RawCdr>,
    /// Transient local, written once at start: held so that it serves every late joiner.
    _robot_description: Publisher<RawCdr>,
    reset: DualServer,
    step: DualServer,
    /// The parameter services, and `/parameter_events`.
    params: Vec<(ParamService, DualServer)>,
    parameter_events: Publisher<RawCdr>,
    /// The ROS 2 Simulation Interfaces services.
    sim: Vec<(SimService, DualServer)>,
}

/// What the node's topics and services are, and how its writers behave.
pub struct Endpoints {
    /// Each vehicle's (the global topics are the first's).
    pub topics: Vec<Topics>,
    /// Each vehicle has its own `/<name>/reset` (a named fleet).
    pub vehicle_resets: bool,
    pub qos: QosParams,
    pub flow: WriterFlow,
    /// The config in effect: what the parameter services start from.
    pub config: Config,
    /// `use_sim_time` as given at start.
    pub use_sim_time: bool,
    /// The CDR of `robot_description` (`std_msgs/String` of the URDF).
    pub robot_description: Vec<u8>,
}

fn create(
    ctx: &Context,
    node: &mut ros2_client::Node,
    id: &NodeIdentity,
    endpoints: &Endpoints,
) -> Result<Entities, NodeError> {
    let Endpoints {
        topics: fleet,
        qos,
        flow,
        vehicle_resets,
        ..
    } = endpoints;
    let flow = *flow;
    let topics = fleet.first().ok_or(NodeError::NoVehicle)?;
    let dp = ctx.domain_participant();
    let vehicles = fleet
        .iter()
        .map(|t| vehicle_entities(&dp, node, t, qos, flow, *vehicle_resets).map(Some))
        .collect::<Result<_, _>>()?;
    let mut publisher =
        |name: &str, ty: &MsgType, q: &Qos| raw_publisher(&dp, node, name, ty, q, flow);
    let fq = id.fully_qualified();
    let server = |base: &str, ty: &SrvType| dual_server(&dp, &format!("{fq}/{base}"), ty);
    let tf = publisher(&topics.tf, &schema::TF_MESSAGE, &qos.tf)?;
    let clock = publisher(&topics.clock, &schema::CLOCK, &qos.clock)?;
    let diagnostics = publisher(
        &topics.diagnostics,
        &schema::DIAGNOSTIC_ARRAY,
        &qos.diagnostics,
    )?;
    let parameter_events = publisher(
        &topics.parameter_events,
        &schema::PARAMETER_EVENT,
        &Qos::PARAMETER_EVENTS,
    )?;
    let markers = publisher(&topics.markers, &schema::MARKER_ARRAY, &Qos::MARKERS)?;
    let robot_description = publisher(&topics.robot_description, &schema::STRING, &Qos::LATCHED)?;
    robot_description
        .publish(RawCdr::of(&endpoints.robot_description))
        .map_err(|e| NodeError::Dds {
            what: topics.robot_description.clone(),
            source: DdsCause::Io(std::io::Error::other(format!("{e:?}"))),
        })?;
    Ok(Entities {
        vehicles,
        tf,
        clock,
        diagnostics,
        markers,
        _robot_description: robot_description,
        parameter_events,
        reset: server("reset", &schema::TRIGGER)?,
        step: server("step", &schema::STEP)?,
        params: ParamService::ALL
            .into_iter()
            .map(|s| Ok((s, server(s.name(), s.srv_type())?)))
            .collect::<Result<_, NodeError>>()?,
        sim: SimService::ALL
            .into_iter()
            .map(|s| Ok((s, server(s.name(), s.srv_type())?)))
            .collect::<Result<_, NodeError>>()?,
    })
}

/// One vehicle's endpoints: its four state writers, its `cmd` subscription and, with
/// `reset`, its `/<name>/reset` server.
fn vehicle_entities(
    dp: &DomainParticipant,
    node: &mut ros2_client::Node,
    t: &Topics,
    qos: &QosParams,
    flow: WriterFlow,
    reset: bool,
) -> Result<VehicleEntities, NodeError> {
    let mut publisher =
        |name: &str, ty: &MsgType, q: &Qos| raw_publisher(dp, node, name, ty, q, flow);
    let (pose, twist) = (
        publisher(&t.pose, &schema::POSE_STAMPED, &qos.pose)?,
        publisher(&t.twist, &schema::TWIST_STAMPED, &qos.twist)?,
    );
    let (odom, imu) = (
        publisher(&t.odom, &schema::ODOMETRY, &qos.odom)?,
        publisher(&t.imu, &schema::IMU, &qos.imu)?,
    );
    let p = profile(&qos.cmd, flow);
    let topic = typed_topic(dp, &t.cmd, &schema::COMMAND, &p).map_err(dds(&t.cmd))?;
    let cmd = node
        .create_subscription(&topic, Some(p))
        .map_err(dds(&t.cmd))?;
    let reset = reset
        .then(|| dual_server(dp, &t.reset, &schema::TRIGGER))
        .transpose()?;
    Ok(VehicleEntities {
        pose,
        twist,
        odom,
        imu,
        cmd,
        reset,
    })
}

/// A writer of the CDR the loop encoded on topic `name` of `ty` (its type hash in USER_DATA,
/// as Jazzy's rmw announces it: vendor/rustdds patch 4).
fn raw_publisher(
    dp: &DomainParticipant,
    node: &mut ros2_client::Node,
    name: &str,
    ty: &MsgType,
    q: &Qos,
    flow: WriterFlow,
) -> Result<Publisher<RawCdr>, NodeError> {
    let p = profile(q, flow);
    let t = typed_topic(dp, name, ty, &p).map_err(dds(name))?;
    node.create_publisher(&t, Some(p)).map_err(dds(name))
}

/// The service `name` (absolute) of `ty`, serving both request forms.
fn dual_server(dp: &DomainParticipant, name: &str, ty: &SrvType) -> Result<DualServer, NodeError> {
    DualServer::new(dp, name, ty).map_err(|e| NodeError::Dds {
        what: name.to_string(),
        source: e.into(),
    })
}

/// The topic `name` (absolute) of `ty`, its type hash in USER_DATA (`typehash=RIHS01_...;`),
/// as `ros2_client::Node::create_topic` would make it otherwise.
fn typed_topic(
    dp: &DomainParticipant,
    name: &str,
    ty: &MsgType,
    p: &QosProfile,
) -> rustdds::dds::CreateResult<rustdds::Topic> {
    let (pkg, short) = ty.name.split_once("/msg/").unwrap_or(("", ty.name));
    dp.create_topic(
        format!("rt{name}"),
        MessageTypeName::new(pkg, short).dds_msg_type(),
        &QosPolicies::from(p).with_user_data(type_hash_user_data(ty.hash)),
        TopicKind::NoKey,
    )
}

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

const WAKE: mio::Token = mio::Token(0);
const RESET: mio::Token = mio::Token(1);
const STEP: mio::Token = mio::Token(2);
/// The parameter services' tokens follow, one each, then the Simulation Interfaces', then two
/// per vehicle (its `cmd`, its reset).
const PARAMS: usize = 3;

/// The token of parameter service `i`.
fn param_token(i: usize) -> mio::Token {
    mio::Token(PARAMS + i)
}

/// The token of Simulation Interfaces service `i`, after `params` parameter services.
fn sim_token(params: usize, i: usize) -> mio::Token {
    mio::Token(PARAMS + params + i)
}

/// Registers vehicle `v`'s reader and server (if it has them) with the DDS thread's poll.
fn register_vehicle(e: &mut Entities, v: usize, r: &mio::Registry) -> std::io::Result<()> {
    let (cmd, reset) = vehicle_tokens(e, v);
    let Some(ve) = e.vehicles.get_mut(v).and_then(Option::as_mut) else {
        return Ok(());
    };
    r.register(&mut ve.cmd, cmd, mio::Interest::READABLE)?;
    match &mut ve.reset {
        Some(s) => r.register(&mut s.requests, reset, mio::Interest::READABLE),
        None => Ok(()),
    }
}

/// The tokens of vehicle `v`'s `cmd` subscription and reset service.
fn vehicle_tokens(e: &Entities, v: usize) -> (mio::Token, mio::Token) {
    let base = PARAMS + e.params.len() + e.sim.len() + 2 * v;
    (mio::Token(base), mio::Token(base + 1))
}

/// A token's bit in the DDS thread's readiness mask (tokens past 63 share the last bit).
fn bit(t: mio::Token) -> u64 {
    1u64 << t.0.min(63)
}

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
    let (endpoints_config, use_sim_time) = (endpoints.config.clone(), endpoints.use_sim_time);
    let join = std::thread::Builder::new()
        .name("quadsim-dds".into())
        .spawn(move || {
            let setup = (|| {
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
                let mut e = create(&ctx, &mut node, &id, &endpoints)?;
                let poll = mio::Poll::new().map_err(dds("poll"))?;
                let waker = Arc::new(mio::Waker::new(poll.registry(), WAKE).map_err(dds("waker"))?);
                let r = poll.registry();
                r.register(&mut e.reset.requests, RESET, mio::Interest::READABLE)
                    .and_then(|()| {
                        (0..e.vehicles.len()).try_for_each(|v| register_vehicle(&mut e, v, r))
                    })
                    .and_then(|()| r.register(&mut e.step.requests, STEP, mio::Interest::READABLE))
                    .and_then(|()| {
                        e.params.iter_mut().enumerate().try_for_each(|(i, (_, s))| {
                            r.register(&mut s.requests, param_token(i), mio::Interest::READABLE)
                        })
                    })
                    .and_then(|()| {
                        let n = e.params.len();
                        e.sim.iter_mut().enumerate().try_for_each(|(i, (_, s))| {
                            let token = sim_token(n, i);
                            r.register(&mut s.requests, token, mio::Interest::READABLE)
                        })
                    })
                    .map_err(dds("register"))?;
                Ok::<_, NodeError>((ctx, node, e, poll, waker))
            })();
            match setup {
                Ok((ctx, mut node, mut e, poll, waker)) => {
                    let notes = rt.map(setup_realtime).unwrap_or_default();
                    let _ = ready_tx.send(Ok((waker, notes)));
                    let store = ParamStore::new(endpoints_config, use_sim_time);
                    let mut grow = Grow {
                        dp: ctx.domain_participant(),
                        node: &mut node,
                        endpoints: &endpoints,
                    };
                    let report = serve(&mut e, &mut grow, poll, &link, &stop, store);
                    let _ = report_tx.send(report);
                    teardown(e, node, ctx);
                }
                Err(err) => {
                    let _ = ready_tx.send(Err(err));
                }
            }
        })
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

enum Pending {
    /// `~/reset` (None) or vehicle `v`'s `/<name>/reset`.
    Reset(Option<usize>, ReplyTo),
    Step(ReplyTo),
    /// The index of the service in `Entities::sim`.
    Sim(usize, ReplyTo),
}

/// What the DDS thread needs to make a spawned vehicle's endpoints.
struct Grow<'a> {
    dp: DomainParticipant,
    node: &'a mut ros2_client::Node,
    endpoints: &'a Endpoints,
}

impl Grow<'_> {
    /// Makes (or drops) the endpoints of a vehicle spawned (or deleted); says why not.
    fn apply(
        &mut self,
        e: &mut Entities,
        change: &VehicleEndpoints,
        r: &mio::Registry,
    ) -> Result<(), String> {
        match change {
            VehicleEndpoints::Spawned { vehicle, topics } => {
                let ep = self.endpoints;
                let ve = vehicle_entities(&self.dp, self.node, topics, &ep.qos, ep.flow, true)
                    .map_err(|err| err.to_string())?;
                if e.vehicles.len() <= *vehicle {
                    e.vehicles.resize_with(*vehicle + 1, || None);
                }
                e.vehicles[*vehicle] = Some(ve);
                register_vehicle(e, *vehicle, r).map_err(|err| err.to_string())
            }
            VehicleEndpoints::Deleted { vehicle } => {
                if let Some(slot) = e.vehicles.get_mut(*vehicle) {
                    *slot = None; // drops its writers, reader and server: they leave the graph
                }
                Ok(())
            }
        }
    }
}

fn serve(
    e_mut: &mut Entities,
    grow: &mut Grow<'_>,
    mut poll: mio::Poll,
    link: &DdsEnd,
    stop: &AtomicBool,
    mut store: ParamStore,
) -> DdsReport {
    let mut r = DdsReport::default();
    let mut events = mio::Events::with_capacity(32);
    // The readers to take from on this pass (bit = mio token); all of them at first.
    let (mut fired, mut wakes) = (u64::MAX, 0u64);
    let mut pending: HashMap<u64, Pending> = HashMap::new();
    let mut next_token = 0u64;
    let count = |ok: bool, r: &mut DdsReport| {
        if ok {
            r.published += 1;
        } else {
            r.publish_errors += 1;
        }
    };
    let mut warn_reply = RateLimit::default();
    let mut warn_request = RateLimit::default();
    let wall_stamps = store.config().clock == ClockMode::Realtime;
    loop {
        let stopping = stop.load(Ordering::Relaxed);
        // Replies first, then the queue: whatever the loop queued before a reply (the last
        // pose of a step) goes out before the reply does.
        let replies: Vec<Reply> = link.replies.try_iter().collect();
        // A spawned vehicle's endpoints exist before its first state goes out.
        for reply in &replies {
            if let Reply::Sim {
                change: Some(c), ..
            } = reply
            {
                if let Err(err) = grow.apply(e_mut, c, poll.registry()) {
                    log::error!("the endpoints of {c:?} could not be made: {err}");
                }
            }
        }
        let e: &Entities = e_mut;
        while let Some(b) = link.outgoing.pop() {
            let taken = os::monotonic_ns();
            let raw = |p: &Publisher<RawCdr>, cdr: &[u8], r: &mut DdsReport| {
                count(p.publish(RawCdr::of(cdr)).is_ok(), r);
            };
            if b.state {
                let wall = os::realtime_ns();
                let waited = taken.saturating_sub(b.queued_ns);
                let h = &mut r.handoff;
                h.queued_to_taken.record(waited);
                // Only wall-clock stamps (realtime) say when the tick was due.
                if wall_stamps {
                    let lag = wall as i64 - b.stamp_ns as i64 - waited as i64;
                    h.stamp_to_queued.record(lag.max(0) as u64);
                }
                // `publish()` takes its message: the copies of the bytes are made here, and
                // the box goes back to the loop to be refilled.
                let live = b.cdr.states.iter().zip(&e.vehicles);
                for (s, v) in live.filter_map(|(s, v)| Some((s, v.as_ref()?))) {
                    let writers = [&v.pose, &v.twist, &v.odom, &v.imu];
                    for ((w, cdr), due) in writers.into_iter().zip(s.each()).zip(b.cdr.due) {
                        if due {
                            raw(w, cdr, &mut r);
                        }
                    }
                }
                if let Some(tf) = &b.cdr.tf {
                    raw(&e.tf, tf, &mut r);
                }
                if let Some(m) = &b.cdr.markers {
                    raw(&e.markers, m, &mut r);
                }
                r.handoff
                    .publish
                    .record(os::monotonic_ns().saturating_sub(taken));
            }
            if let Some(c) = &b.cdr.clock {
                raw(&e.clock, c, &mut r);
            }
            if let Some(d) = &b.cdr.diagnostics {
                raw(&e.diagnostics, d, &mut r);
            }
            if let Some(p) = &b.cdr.parameter_event {
                raw(&e.parameter_events, p, &mut r);
            }
            link.spare.push(b);
        }
        if stopping {
            return r;
        }
        // Only the readers that poll said are readable (or that were left with samples), and
        // all of them on a sweep: each take on a reader costs even when it has nothing.
        let due = |t: mio::Token| fired & bit(t) != 0;
        let mut again = 0u64;
        let mut more = |t: mio::Token, bounded: bool| {
            if bounded {
                again |= bit(t);
            }
        };
        let (mut received, mut undecodable) = (0, 0);
        for (v, ve) in e.vehicles.iter().enumerate() {
            let Some(ve) = ve else { continue };
            let (token, _) = vehicle_tokens(e, v);
            if !due(token) {
                continue;
            }
            let bounded = drain(
                || ve.cmd.take(),
                |(WireCommand(msg), _info)| {
                    received += 1;
                    link.commands.push(VehicleCommand { vehicle: v, msg });
                },
                |_| undecodable += 1,
            );
            more(token, bounded);
        }
        r.commands_received += received;
        r.command_errors += undecodable;
        // The session counts these as rejected commands, and warns.
        link.undecodable.fetch_add(undecodable, Ordering::Relaxed);
        let mut request_error = |what: &str, err: String, r: &mut DdsReport| {
            r.request_errors += 1;
            if warn_request.ready() {
                log::warn!(
                    "~/{what} request failed to decode ({err}); {} so far",
                    r.request_errors
                );
            }
        };
        let mut reset_errors = Vec::new();
        let vehicle_resets = e.vehicles.iter().enumerate().filter_map(|(v, ve)| {
            let server = ve.as_ref()?.reset.as_ref()?;
            Some((Some(v), server, vehicle_tokens(e, v).1))
        });
        for (vehicle, server, token) in [(None, &e.reset, RESET)].into_iter().chain(vehicle_resets)
        {
            if !due(token) {
                continue;
            }
            let bounded = drain(
                || server.receive().map_err(|e| e.to_string()),
                |req| {
                    next_token += 1;
                    r.requests += 1;
                    pending.insert(next_token, Pending::Reset(vehicle, req.reply_to));
                    let _ = link.requests.send(Request::Reset {
                        token: next_token,
                        vehicle,
                    });
                },
                |err| reset_errors.push(err),
            );
            more(token, bounded);
        }
        for err in reset_errors {
            request_error("reset", err, &mut r);
        }
        let mut step_errors = Vec::new();
        let bounded = due(STEP)
            && drain(
                || {
                    let req = e.step.receive().map_err(|e| e.to_string())?;
                    req.map(|req| {
                        from_cdr::<StepRequest>(&req.cdr)
                            .map(|s| (req.reply_to, s))
                            .map_err(|e| e.to_string())
                    })
                    .transpose()
                },
                |(reply_to, req)| {
                    next_token += 1;
                    r.requests += 1;
                    pending.insert(next_token, Pending::Step(reply_to));
                    let _ = link.requests.send(Request::Step {
                        token: next_token,
                        ticks: req.ticks,
                    });
                },
                |err| step_errors.push(err),
            );
        more(STEP, bounded);
        for err in step_errors {
            request_error("step", err, &mut r);
        }
        for (i, (service, server)) in e.params.iter().enumerate() {
            let token = param_token(i);
            if !due(token) {
                continue;
            }
            let (mut errors, mut bad, mut failed) = (Vec::new(), Vec::new(), Vec::new());
            let mut answered = 0;
            let bounded = drain(
                || server.receive().map_err(|e| e.to_string()),
                |req| {
                    answered += 1;
                    let mut cdr = Vec::new();
                    match store.serve(*service, &req.cdr, &mut cdr) {
                        Ok(accepted) => {
                            if !accepted.is_empty() {
                                log::info!("parameters set: {}", changes_text(&accepted));
                                let _ = link.requests.send(Request::Parameters(accepted));
                            }
                            if let Err(err) = server.reply(req.reply_to, &cdr) {
                                failed.push(err.to_string());
                            }
                        }
                        Err(e) => bad.push(e.to_string()),
                    }
                },
                |err| errors.push(err),
            );
            more(token, bounded);
            r.requests += answered;
            for err in errors.into_iter().chain(bad) {
                request_error(service.name(), err, &mut r);
            }
            reply_failed(service.name(), failed, &mut r, &mut warn_reply);
        }
        for (i, (service, server)) in e.sim.iter().enumerate() {
            let token = sim_token(e.params.len(), i);
            if !due(token) {
                continue;
            }
            let (mut errors, mut failed) = (Vec::new(), Vec::new());
            let mut answered = 0;
            let bounded = drain(
                || {
                    let req = server.receive().map_err(|e| e.to_string())?;
                    req.map(|req| {
                        service
                            .decode(&req.cdr)
                            .map(|s| (req.reply_to, s))
                            .map_err(|e| e.to_string())
                    })
                    .transpose()
                },
                |(reply_to, req)| {
                    answered += 1;
                    if req == SimRequest::Features {
                        let mut cdr = Vec::new();
                        SimResponse::features().to_cdr(&mut cdr);
                        if let Err(err) = server.reply(reply_to, &cdr) {
                            failed.push(err.to_string());
                        }
                    } else {
                        next_token += 1;
                        pending.insert(next_token, Pending::Sim(i, reply_to));
                        let _ = link.requests.send(Request::Sim {
                            token: next_token,
                            req,
                        });
                    }
                },
                |err| errors.push(err),
            );
            more(token, bounded);
            r.requests += answered;
            for err in errors {
                request_error(service.name(), err, &mut r);
            }
            reply_failed(service.name(), failed, &mut r, &mut warn_reply);
        }
        for reply in replies {
            let mut cdr = Vec::new();
            let token = reply.token();
            let sent = match (reply, pending.remove(&token)) {
                (Reply::Reset { .. }, Some(Pending::Reset(vehicle, to))) => {
                    let m = TriggerResponse {
                        success: true,
                        message: "reset to the initial state".into(),
                    };
                    to_cdr(&m, &mut cdr);
                    let server = vehicle
                        .and_then(|v| e.vehicles.get(v)?.as_ref()?.reset.as_ref())
                        .unwrap_or(&e.reset);
                    server
                        .reply(to, &cdr)
                        .map_err(|err| ("reset", err.to_string()))
                }
                (Reply::Step { success, tick, .. }, Some(Pending::Step(to))) => {
                    to_cdr(&StepResponse { success, tick }, &mut cdr);
                    e.step
                        .reply(to, &cdr)
                        .map_err(|err| ("step", err.to_string()))
                }
                (Reply::Sim { resp, .. }, Some(Pending::Sim(i, to))) => {
                    let (service, server) = &e.sim[i];
                    resp.to_cdr(&mut cdr);
                    server
                        .reply(to, &cdr)
                        .map_err(|err| (service.name(), err.to_string()))
                }
                _ => Ok(()),
            };
            if let Err((what, err)) = sent {
                reply_failed(what, vec![err], &mut r, &mut warn_reply);
            }
        }
        // Wakes when a command or request arrives (so it reaches the loop before its next tick)
        // and when the loop has queued a tick's messages; the timeout is only a safety net.
        // A reader left with samples after `MAX_TAKES` is drained again at once.
        let timeout = if again != 0 {
            Duration::ZERO
        } else {
            Duration::from_millis(10)
        };
        let _ = poll.poll(&mut events, Some(timeout));
        wakes += 1;
        fired = again | events.iter().fold(0u64, |m, ev| m | bit(ev.token()));
        if events.is_empty() || wakes % SWEEP_EVERY == 0 {
            fired = u64::MAX;
        }
    }
}

/// Counts replies that could not be sent, warning at most once a second.
fn reply_failed(what: &str, failed: Vec<String>, r: &mut DdsReport, warn: &mut RateLimit) {
    for err in failed {
        r.reply_errors += 1;
        if warn.ready() {
            log::warn!(
                "~/{what} reply not sent ({err}); {} failed replies so far",
                r.reply_errors
            );
        }
    }
}

/// Every this many wake-ups the DDS thread takes from every reader, readable or not (a
/// notification missed would otherwise leave a request waiting; at 1 kHz, 32 ms at most).
const SWEEP_EVERY: u64 = 32;

/// The most samples (or errors) taken from one reader per wake-up: a reader that keeps
/// failing cannot hold the thread, and what it still holds is taken on the next pass.
const MAX_TAKES: usize = 256;

/// Takes from `take` until it has nothing (`Ok(None)`) or `MAX_TAKES` times, passing each
/// sample to `ok` and each error to `err` (an error does not stop the draining). Says whether
/// it stopped at the bound (the reader may hold more).
fn drain<T, E>(
    mut take: impl FnMut() -> Result<Option<T>, E>,
    mut ok: impl FnMut(T),
    mut err: impl FnMut(E),
) -> bool {
    for _ in 0..MAX_TAKES {
        match take() {
            Ok(Some(x)) => ok(x),
            Ok(None) => return false,
            Err(e) => err(e),
        }
    }
    true
}

/// Lets a warning through at most once a second.
#[derive(Default)]
struct RateLimit {
    last: Option<std::time::Instant>,
}

impl RateLimit {
    fn ready(&mut self) -> bool {
        let now = std::time::Instant::now();
        let ready = self
            .last
            .is_none_or(|t| now.duration_since(t) >= Duration::from_secs(1));
        if ready {
            self.last = Some(now);
        }
        ready
    }
}

/// `key=value, ...` for the log.
fn changes_text(changes: &[(String, ParamValue)]) -> String {
    changes
        .iter()
        .map(|(k, v)| format!("{k}={v:?}"))
        .collect::<Vec<_>>()
        .join(", ")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_resolve_to_absolute_forms() {
        assert_eq!(absolute_namespace("quad"), "/quad");
        assert_eq!(absolute_namespace("/quad/"), "/quad");
        assert_eq!(absolute_namespace("/"), "/");
        assert_eq!(split_name("/quad/pose"), ("/quad", "pose"));
        assert_eq!(split_name("/a/b/imu"), ("/a/b", "imu"));
        assert_eq!(split_name("/tf"), ("/", "tf"));
        let id = NodeIdentity {
            namespace: "/".into(),
            name: "quadsim".into(),
            domain_id: 0,
            enclave: None,
        };
        assert_eq!(id.fully_qualified(), "/quadsim");
    }

    #[test]
    fn drain_counts_errors_and_keeps_going() {
        let mut script = vec![Ok(Some(1)), Err("bad"), Ok(Some(2)), Err("bad"), Ok(None)];
        script.reverse();
        let (mut got, mut errors) = (Vec::new(), 0);
        let more = drain(
            || script.pop().unwrap_or(Ok(None)),
            |x| got.push(x),
            |_| errors += 1,
        );
        assert!(!more);
        assert_eq!(got, [1, 2]);
        assert_eq!(errors, 2);
        assert!(script.is_empty());
    }

    #[test]
    fn drain_is_bounded_under_persistent_errors() {
        let mut calls = 0;
        let more = drain(
            || {
                calls += 1;
                Err::<Option<()>, _>("bad")
            },
            |_| {},
            |_| {},
        );
        assert!(more);
        assert_eq!(calls, MAX_TAKES);
    }

    #[test]
    fn rate_limit_lets_one_warning_a_second_through() {
        let mut w = RateLimit::default();
        assert!(w.ready());
        assert!(!w.ready());
        w.last = w.last.and_then(|t| t.checked_sub(Duration::from_secs(2)));
        assert!(w.ready());
    }

    #[test]
    fn errors_name_what_failed_and_keep_the_cause() {
        let e = dds::<ros2_client::names::NameError>("/quad/pose")(
            ros2_client::names::NameError::Empty,
        );
        assert!(e.to_string().contains("/quad/pose"), "{e}");
        assert!(std::error::Error::source(&e).is_some());
    }
}
