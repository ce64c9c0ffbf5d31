//! The node's entities: the writers of its published topics as the table of
//! [`crate::ros::outputs`] declares them (the state, /tf, /clock, /diagnostics, markers,
//! /parameter_events and robot_description), the `~/reset`, `~/step`, parameter and Simulation
//! Interfaces servers, and per vehicle its four state writers, its `cmd` subscription and, in
//! a named fleet, its `/<name>/reset`; how they are made ([`create`]), registered with the DDS
//! thread's poll, and made (or dropped) for a vehicle spawned (or deleted) ([`Grow`]). The
//! servers are raw RustDDS entities, made beside the ros2-client node: their endpoints are added
//! to the node's `ros_discovery_info` entry ([`list_servers`]), so `ros2 node info` and rclpy's
//! `get_service_names_and_types_by_node` count them as the node's, and a deleted vehicle's are
//! taken out before they are dropped.

use ros2_client::dds::rustdds::{self, DomainParticipant, QosPolicies, TopicKind, GUID};
use ros2_client::{Context, Publisher, QosProfile, Subscription};

use crate::config::{Config, QosParams};
use crate::dds::error::{dds, DdsCause, NodeError};
use crate::dds::link::VehicleEndpoints;
use crate::dds::names::NodeIdentity;
use crate::dds::options::{profile, WriterFlow};
use crate::dds::raw::RawCdr;
use crate::dds::service::DualServer;
use crate::ros::msgs::Command;
use crate::ros::outputs::{self, Scope};
use crate::ros::params::ParamService;
use crate::ros::qos::Qos;
use crate::ros::schema::{self, type_hash_user_data, MsgType, SrvType};
use crate::ros::sim_interfaces::SimService;
use crate::ros::simulate_steps;
use crate::ros::topics::{ByTopic, Topic, Topics};

use super::action::{ActionService, StepsAction};
use super::ready::{self, action_token, param_token, sim_token, RESET, STEP};

macro_rules! messages {
    ($($t:ty),*) => { $(impl ros2_client::Message for $t {})* };
}
messages!(WireCommand);

/// A `quadsim_msgs/Command` as the subscription takes it (the core's type, decoded as is).
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(transparent)]
pub struct WireCommand(pub Command);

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

/// A writer per published topic (indexed by `Topic as usize`), as the table of
/// [`outputs`] declares them: each writes the CDR the loop encoded (the bytes the recorder
/// wrote).
#[derive(Default)]
pub(super) struct Writers(ByTopic<Publisher<RawCdr>>);

impl Writers {
    pub fn get(&self, t: Topic) -> Option<&Publisher<RawCdr>> {
        self.0[t as usize].as_ref()
    }
}

/// One vehicle's writers, its `cmd` subscription and, in a named fleet, its `/<name>/reset`.
pub(super) struct VehicleEntities {
    pub writers: Writers,
    pub cmd: Subscription<WireCommand>,
    pub reset: Option<DualServer>,
}

impl VehicleEntities {
    /// The GUIDs of its readers and of its writers (its reset server's included), as the node's
    /// `ros_discovery_info` entry lists them.
    fn guids(&self) -> (Vec<GUID>, Vec<GUID>) {
        let mut readers = vec![self.cmd.guid()];
        let mut writers: Vec<GUID> = self.writers.0.iter().flatten().map(|w| w.guid()).collect();
        if let Some((r, w)) = self.reset.as_ref().map(DualServer::guids) {
            readers.push(r);
            writers.push(w);
        }
        (readers, writers)
    }
}

pub(super) struct Entities {
    /// One per vehicle, in the engine's order (`None`: deleted).
    pub vehicles: Vec<Option<VehicleEntities>>,
    /// The node's: /tf, /clock, /diagnostics, /parameter_events, markers and
    /// robot_description (transient local, written once at start: held so that it serves
    /// every late joiner).
    pub node: Writers,
    pub reset: DualServer,
    pub step: DualServer,
    /// The parameter services.
    pub params: Vec<(ParamService, DualServer)>,
    /// The ROS 2 Simulation Interfaces services.
    pub sim: Vec<(SimService, DualServer)>,
    /// The Simulation Interfaces `SimulateSteps` action (`~/simulate_steps`).
    pub action: StepsAction,
    /// The participant, whose event loop a frame's writes wake once
    /// ([`FramePublisher`](super::frames::FramePublisher)).
    pub dp: DomainParticipant,
}

/// Makes a writer of the loop's CDR: (topic name, type, QoS) → the writer.
type MakeWriter<'a> = dyn FnMut(&str, &MsgType, &Qos) -> Result<Publisher<RawCdr>, NodeError> + 'a;

/// The writers of the published topics of `scope`, named as in `t`.
fn writers(
    scope: Scope,
    t: &Topics,
    qos: &QosParams,
    publisher: &mut MakeWriter<'_>,
) -> Result<Writers, NodeError> {
    let mut w = Writers::default();
    for o in outputs::each(scope, |o| o.published) {
        w.0[o.topic as usize] = Some(publisher(t.name(o.topic), o.ty, &(o.qos)(qos))?);
    }
    Ok(w)
}

impl Entities {
    /// The tokens of vehicle `v`'s `cmd` subscription and reset service.
    pub fn vehicle_tokens(&self, v: usize) -> (mio::Token, mio::Token) {
        ready::vehicle_tokens(self.params.len(), self.sim.len(), v)
    }

    /// Every server, with its name for warnings: `~/reset`, `~/step`, the parameter and
    /// Simulation Interfaces services, each vehicle's `/<name>/reset`.
    pub fn servers(&self) -> impl Iterator<Item = (&str, &DualServer)> {
        let fixed = [("reset", &self.reset), ("step", &self.step)];
        let params = self.params.iter().map(|(s, d)| (s.name(), d));
        let sim = self.sim.iter().map(|(s, d)| (s.name(), d));
        let action = ActionService::ALL.map(|s| (s.name(), self.action.server(s)));
        let vehicles = self
            .vehicles
            .iter()
            .filter_map(|v| Some(("reset", v.as_ref()?.reset.as_ref()?)));
        let fixed = fixed.into_iter().chain(params).chain(sim).chain(action);
        fixed.chain(vehicles)
    }

    /// The node's own servers (`~/reset`, `~/step`, the parameter and Simulation Interfaces
    /// services, the action's; not the vehicles' resets).
    pub fn node_servers(&self) -> impl Iterator<Item = &DualServer> {
        let params = self.params.iter().map(|(_, s)| s);
        let sim = self.sim.iter().map(|(_, s)| s);
        let action = ActionService::ALL.map(|s| self.action.server(s));
        [&self.reset, &self.step]
            .into_iter()
            .chain(params)
            .chain(sim)
            .chain(action)
    }

    /// The server of `~/reset` (`None`) or of vehicle `v`'s `/<name>/reset`; `~/reset`'s when
    /// that vehicle (or its server) is gone.
    pub fn reset_server(&self, vehicle: Option<usize>) -> &DualServer {
        vehicle
            .and_then(|v| self.vehicles.get(v)?.as_ref()?.reset.as_ref())
            .unwrap_or(&self.reset)
    }
}

/// Makes every entity of the node: the global writers and servers (the global topics are the
/// first vehicle's) and each vehicle's.
pub(super) fn create(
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
    // `~/<base>`, remapped (`--ros-args -r`); the action's services follow its name.
    let service =
        |base: &str, ty: &SrvType| dual_server(&dp, &id.remaps.apply(&format!("{fq}/{base}")), ty);
    let dual = |name: &str, ty: &SrvType| dual_server(&dp, name, ty);
    let node_writers = writers(Scope::Node, topics, qos, &mut publisher)?;
    let action_name = id.remaps.apply(&format!("{fq}/{}", simulate_steps::NAME));
    let action = steps_action(&action_name, &mut publisher, &dual)?;
    if let Some(w) = node_writers.get(Topic::RobotDescription) {
        w.publish(RawCdr::of(&endpoints.robot_description))
            .map_err(|e| NodeError::Dds {
                what: topics.robot_description.clone(),
                source: DdsCause::Io(std::io::Error::other(format!("{e:?}"))),
            })?;
    }
    let e = Entities {
        vehicles,
        node: node_writers,
        reset: service("reset", &schema::TRIGGER)?,
        step: service("step", &schema::STEP)?,
        params: ParamService::ALL
            .into_iter()
            .map(|s| Ok((s, service(s.name(), s.srv_type())?)))
            .collect::<Result<_, NodeError>>()?,
        sim: SimService::ALL
            .into_iter()
            .map(|s| Ok((s, service(s.name(), s.srv_type())?)))
            .collect::<Result<_, NodeError>>()?,
        action,
        dp: dp.clone(),
    };
    list_servers(node, e.node_servers());
    Ok(e)
}

/// Adds the endpoints of `servers` (each one's request reader and reply writer) to the node's
/// `ros_discovery_info` entry (vendor/ros2-client patch 1), re-published once.
pub(super) fn list_servers<'a>(
    node: &mut ros2_client::Node,
    servers: impl IntoIterator<Item = &'a DualServer>,
) {
    let (readers, writers): (Vec<GUID>, Vec<GUID>) =
        servers.into_iter().map(DualServer::guids).unzip();
    node.add_external_endpoints(readers, writers);
}

/// The action `name` (absolute: `~/simulate_steps`, remapped): its services under `_action/`,
/// and its feedback (the services' QoS) and status (reliable, transient local, keep last 1:
/// rcl's action status profile) writers.
fn steps_action(
    name: &str,
    publisher: &mut MakeWriter<'_>,
    server: &dyn Fn(&str, &SrvType) -> Result<DualServer, NodeError>,
) -> Result<StepsAction, NodeError> {
    let base = format!("{name}/_action");
    let servers = [
        server(&format!("{base}/send_goal"), &simulate_steps::SEND_GOAL)?,
        server(&format!("{base}/get_result"), &simulate_steps::GET_RESULT)?,
        server(&format!("{base}/cancel_goal"), &simulate_steps::CANCEL_GOAL)?,
    ];
    let name = |t: &str| format!("{base}/{t}");
    let feedback = publisher(&name("feedback"), &simulate_steps::FEEDBACK, &Qos::STATE)?;
    let status = publisher(&name("status"), &simulate_steps::STATUS, &Qos::LATCHED)?;
    Ok(StepsAction::new(servers, feedback, status))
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
    let writers = writers(Scope::Vehicle, t, qos, &mut publisher)?;
    let cmd = outputs::of(Topic::Cmd);
    let p = profile(&(cmd.qos)(qos), flow);
    let topic = typed_topic(dp, &t.cmd, cmd.ty, &p).map_err(dds(&t.cmd))?;
    let cmd = node
        .create_subscription(&topic, Some(p))
        .map_err(dds(&t.cmd))?;
    let reset = reset
        .then(|| dual_server(dp, &t.reset, &schema::TRIGGER))
        .transpose()?;
    list_servers(node, reset.as_ref());
    Ok(VehicleEntities {
        writers,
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
    dp.create_topic(
        format!("rt{name}"),
        dds_type_name(ty.name),
        &QosPolicies::from(p).with_user_data(type_hash_user_data(ty.hash)),
        TopicKind::NoKey,
    )
}

/// The DDS type name of ROS type `pkg/kind/Type` (`msg` or `action`), as rmw names it:
/// `pkg::kind::dds_::Type_`.
fn dds_type_name(ros: &str) -> String {
    let (pkg, kind, ty) = schema::parts(ros);
    format!("{pkg}::{kind}::dds_::{ty}_")
}

/// Registers every reader of `e` with the DDS thread's poll, each under its own token.
pub(super) fn register(e: &mut Entities, r: &mio::Registry) -> std::io::Result<()> {
    let readable = mio::Interest::READABLE;
    r.register(&mut e.reset.requests, RESET, readable)?;
    (0..e.vehicles.len()).try_for_each(|v| register_vehicle(e, v, r))?;
    r.register(&mut e.step.requests, STEP, readable)?;
    for (i, (_, s)) in e.params.iter_mut().enumerate() {
        r.register(&mut s.requests, param_token(i), readable)?;
    }
    let n = e.params.len();
    for (i, (_, s)) in e.sim.iter_mut().enumerate() {
        r.register(&mut s.requests, sim_token(n, i), readable)?;
    }
    let a = &mut e.action;
    let action = [&mut a.send_goal, &mut a.get_result, &mut a.cancel_goal];
    for (i, s) in action.into_iter().enumerate() {
        r.register(&mut s.requests, action_token(n, e.sim.len(), i), readable)?;
    }
    Ok(())
}

/// Registers vehicle `v`'s reader and server (if it has them) with the DDS thread's poll.
fn register_vehicle(e: &mut Entities, v: usize, r: &mio::Registry) -> std::io::Result<()> {
    let (cmd, reset) = e.vehicle_tokens(v);
    let Some(ve) = e.vehicles.get_mut(v).and_then(Option::as_mut) else {
        return Ok(());
    };
    r.register(&mut ve.cmd, cmd, mio::Interest::READABLE)?;
    match &mut ve.reset {
        Some(s) => r.register(&mut s.requests, reset, mio::Interest::READABLE),
        None => Ok(()),
    }
}

/// What the DDS thread needs to make a spawned vehicle's endpoints.
pub(super) struct Grow<'a> {
    pub dp: DomainParticipant,
    pub node: &'a mut ros2_client::Node,
    pub endpoints: &'a Endpoints,
}

impl Grow<'_> {
    /// Makes (or drops) the endpoints of a vehicle spawned (or deleted); says why not.
    pub fn apply(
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
                if let Some(ve) = e.vehicles.get_mut(*vehicle).and_then(Option::take) {
                    // Out of the node's `ros_discovery_info` entry first, then dropped (its
                    // writers, reader and server leave the DDS graph).
                    let (readers, writers) = ve.guids();
                    self.node.remove_external_endpoints(readers, writers);
                }
                Ok(())
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ros2_client::entities_info::NodeEntitiesInfo;
    use ros2_client::{ContextOptions, Gid, NodeName, NodeOptions};

    fn listed(entry: &NodeEntitiesInfo, readers: &[GUID], writers: &[GUID]) -> bool {
        readers
            .iter()
            .all(|r| entry.readers().contains(&Gid::from(*r)))
            && writers
                .iter()
                .all(|w| entry.writers().contains(&Gid::from(*w)))
    }

    fn unlisted(entry: &NodeEntitiesInfo, readers: &[GUID], writers: &[GUID]) -> bool {
        readers
            .iter()
            .all(|r| !entry.readers().contains(&Gid::from(*r)))
            && writers
                .iter()
                .all(|w| !entry.writers().contains(&Gid::from(*w)))
    }

    #[test]
    fn the_nodes_discovery_entry_lists_every_server_and_drops_a_deleted_vehicles_endpoints() {
        // Opens a DDS participant: only in a private network namespace (as tests/node_cli.rs).
        let isolated = std::env::var("QUADSIM_DDS_ISOLATED").as_deref() == Ok("1");
        let allowed = std::env::var("QUADSIM_ALLOW_HOST_DDS").as_deref() == Ok("1");
        assert!(
            isolated || allowed,
            "REFUSING to open a DDS participant on the host network: run this test through \
             `tests/isolated cargo test` (or set QUADSIM_ALLOW_HOST_DDS=1 to opt in)"
        );
        let domain = (150 + std::process::id() % 50) as u16;
        let ctx = Context::with_options(ContextOptions::new().domain_id(domain)).unwrap();
        let name = NodeName::new("/", "quadsim").unwrap();
        let options = NodeOptions::new()
            .enable_rosout(true)
            .start_parameter_services(false);
        let mut node = ctx.new_node(name, options).unwrap();
        let config = Config::default();
        let endpoints = Endpoints {
            topics: vec![Topics::vehicle("/", "quad0"), Topics::vehicle("/", "quad1")],
            vehicle_resets: true,
            qos: config.qos.clone(),
            flow: WriterFlow::KeepLast,
            config,
            use_sim_time: false,
            robot_description: vec![0, 1, 0, 0, 1, 0, 0, 0, 0, 0, 0, 0],
        };
        let id = NodeIdentity {
            namespace: "/".into(),
            name: "quadsim".into(),
            domain_id: domain,
            enclave: None,
            remaps: Default::default(),
        };
        let mut e = create(&ctx, &mut node, &id, &endpoints).unwrap();
        let entry = || {
            let info = ctx.participant_entities_info();
            let ours = info
                .nodes()
                .iter()
                .find(|n| n.fully_qualified_name() == "/quadsim");
            ours.cloned().expect("the node's entry")
        };
        let (readers, writers): (Vec<GUID>, Vec<GUID>) =
            e.node_servers().map(|s| s.guids()).unzip();
        assert_eq!(readers.len(), 2 + 6 + 11 + 3); // with the action's three services
        assert!(listed(&entry(), &readers, &writers));
        let vehicle = |e: &Entities, v: usize| e.vehicles[v].as_ref().expect("live").guids();
        let (r0, w0) = vehicle(&e, 0);
        let (r1, w1) = vehicle(&e, 1);
        // cmd and reset's requests; four state writers and reset's replies.
        assert_eq!((r1.len(), w1.len()), (2, 5));
        assert!(listed(&entry(), &r0, &w0) && listed(&entry(), &r1, &w1));

        let poll = mio::Poll::new().unwrap();
        register(&mut e, poll.registry()).unwrap();
        let mut grow = Grow {
            dp: ctx.domain_participant(),
            node: &mut node,
            endpoints: &endpoints,
        };
        let deleted = VehicleEndpoints::Deleted { vehicle: 1 };
        grow.apply(&mut e, &deleted, poll.registry()).unwrap();
        assert!(e.vehicles[1].is_none());
        let after = entry();
        assert!(unlisted(&after, &r1, &w1));
        assert!(listed(&after, &r0, &w0) && listed(&after, &readers, &writers));

        let spawned = VehicleEndpoints::Spawned {
            vehicle: 2,
            topics: Box::new(Topics::vehicle("/", "scout")),
        };
        grow.apply(&mut e, &spawned, poll.registry()).unwrap();
        let (r2, w2) = vehicle(&e, 2);
        assert!(listed(&entry(), &r2, &w2));
    }
}
