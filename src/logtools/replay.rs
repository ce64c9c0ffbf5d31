//! `quadsim replay FILE`: republishes a recording's topics over DDS with their recorded timing,
//! like `ros2 bag play`. Messages go out as recorded (their CDR bytes untouched), paced by
//! absolute deadlines on the monotonic clock: message i at `start + (log_time_i − t0) / rate`,
//! the node's pacing rule ([`crate::runtime::pacing::Playback`], [`os::sleep_until`]). The file
//! streams through [`Recording::messages`] in log-time order, one chunk resident at a time; each
//! pass of `repeat` reads it again.

use std::collections::BTreeMap;
use std::io::{Read, Seek};
use std::sync::atomic::{AtomicBool, Ordering};

use crate::dds::error::NodeError;
use crate::dds::options::WriterFlow;
use crate::dds::publisher::{CdrNode, CdrPublisher};
use crate::os;
use crate::record::{ReadError, Recording};
use crate::ros::msgs::{to_cdr, Clock, Time};
use crate::ros::qos::{Durability, Qos, Reliability};
use crate::runtime::pacing::Playback;
use crate::time::Stamp;

/// What to replay and how.
#[derive(Clone, Debug)]
pub struct ReplayOptions {
    /// Playback speed (1 = recorded timing).
    pub rate: f64,
    /// Start again at the end, until stopped.
    pub repeat: bool,
    /// Only these topics (all when empty).
    pub topics: Vec<String>,
    /// Publish `/clock` with the recorded time (for `use_sim_time` subscribers).
    pub clock: bool,
    pub domain_id: u16,
    /// The SROS2 enclave to replay in (`None`: unsecured).
    pub enclave: Option<crate::dds::security::Enclave>,
    /// The replay node's namespace (absolute) and name (`/quadsim_replay` by default).
    pub namespace: String,
    pub node: String,
    /// The recorded topics' names as republished (`--ros-args -r from:=to`).
    pub remaps: crate::ros::remap::Remaps,
    /// Also serve the recording to the live view on this address.
    pub live: Option<std::net::SocketAddr>,
}

#[derive(Debug, thiserror::Error)]
pub enum ReplayError {
    #[error("not a readable MCAP: {0}")]
    NotMcap(String),
    #[error("nothing to replay (topics: {0:?})")]
    Empty(Vec<String>),
    #[error(transparent)]
    Node(#[from] NodeError),
    #[error(transparent)]
    Live(#[from] crate::live::LiveError),
}

/// What was replayed.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ReplayReport {
    pub published: u64,
    pub errors: u64,
    /// Late publications: p99 and max lateness behind their deadline [ns].
    pub late_p99_ns: u64,
    pub late_max_ns: u64,
    pub passes: u64,
    /// What the live view served and dropped.
    pub live: Option<crate::live::LiveSummary>,
}

struct Channel {
    topic: String,
    type_name: String,
    qos: Qos,
}

fn qos_of(metadata: &BTreeMap<String, String>) -> Qos {
    let offered = metadata
        .get("offered_qos_profiles")
        .map_or("", String::as_str);
    Qos {
        reliability: if offered.contains("reliability: best_effort") {
            Reliability::BestEffort
        } else {
            Reliability::Reliable
        },
        durability: Durability::Volatile,
        depth: 10,
    }
}

fn not_mcap(e: ReadError) -> ReplayError {
    ReplayError::NotMcap(e.to_string())
}

/// The channels to replay (those of `only`, or all, with a known type) and the log time of the
/// first message on one of them.
fn channels<R: Read + Seek>(
    rec: &mut Recording<R>,
    only: &[String],
) -> Result<(BTreeMap<u16, Channel>, u64), ReplayError> {
    let channels: BTreeMap<u16, Channel> = rec
        .channels()
        .map_err(not_mcap)?
        .into_values()
        .filter(|c| !c.type_name.is_empty() && (only.is_empty() || only.contains(&c.topic)))
        .map(|c| {
            let ch = Channel {
                topic: c.topic.clone(),
                type_name: c.type_name.clone(),
                qos: qos_of(&c.metadata),
            };
            (c.id, ch)
        })
        .collect();
    let first = rec
        .messages()
        .map_err(not_mcap)?
        .map_while(Result::ok)
        .find(|m| m.data.len() >= 4 && channels.contains_key(&m.header.channel_id));
    match first {
        Some(m) => Ok((channels, m.header.log_time)),
        None => Err(ReplayError::Empty(only.to_vec())),
    }
}

/// Replays the recording in `file` until done (or, with `repeat`, until `stop`).
pub fn replay<R: Read + Seek>(
    file: R,
    opts: &ReplayOptions,
    stop: &AtomicBool,
) -> Result<ReplayReport, ReplayError> {
    let mut rec = Recording::open(file).map_err(not_mcap)?;
    let (channels, t0) = channels(&mut rec, &opts.topics)?;
    // The live view listens before any DDS traffic: a taken address fails here.
    let (mut live, routes) = match opts.live {
        Some(addr) => {
            let (server, routes) = start_live(&mut rec, &channels, addr)?;
            (Some(server), routes)
        }
        None => (None, BTreeMap::new()),
    };
    let live_sink = live.as_mut().and_then(|l| l.sink());
    let out = Outputs::new(&channels, opts)?;
    // Give subscribers a moment to match before the first message, as ros2 bag play does.
    std::thread::sleep(std::time::Duration::from_millis(500));

    // The same pacing tools as the node's loop; without privileges they just stay off.
    let _ = os::set_timer_slack_ns(1);
    let _ = os::set_fifo_priority(crate::config::RealtimeParams::default().priority);
    let mut player = Player {
        out,
        live: live_sink,
        routes,
        clock_cdr: Vec::new(),
        last_clock: None,
        late: crate::stats::Histogram::default(),
        report: ReplayReport::default(),
    };
    loop {
        let pace = |start_ns| Playback {
            start_ns,
            origin_ns: t0,
            rate: opts.rate,
        };
        if !player.pass(&mut rec, pace, stop)? {
            break;
        }
        player.report.passes += 1;
        if !opts.repeat {
            break;
        }
    }
    let p = player.late.percentiles();
    let mut report = player.report;
    report.late_p99_ns = p.p99_ns;
    report.late_max_ns = p.max_ns;
    // Let reliable readers fetch what was just sent (and have lost samples repaired, which
    // takes a heartbeat and its answer) before the writers go.
    std::thread::sleep(std::time::Duration::from_millis(1000));
    player.out.close();
    drop(player.live);
    report.live = live.map(crate::live::LiveServer::finish);
    Ok(report)
}

/// Starts the live view of `channels` on `addr`; says which live channel each recorded
/// channel id goes to.
fn start_live<R: Read + Seek>(
    rec: &mut Recording<R>,
    channels: &BTreeMap<u16, Channel>,
    addr: std::net::SocketAddr,
) -> Result<(crate::live::LiveServer, BTreeMap<u16, usize>), ReplayError> {
    let (mut spec, routes) = live_spec(channels);
    // The URDF is recorded once, at the start: a viewer that subscribes later gets it
    // too, as from the node's transient-local topic.
    let described = channels
        .iter()
        .find(|(_, c)| c.type_name == crate::ros::schema::STRING.name)
        .map(|(id, _)| *id);
    if let Some(id) = described {
        let first = rec
            .messages()
            .map_err(not_mcap)?
            .map_while(Result::ok)
            .find(|m| m.header.channel_id == id);
        spec.latched = first.map(|m| (routes[&id], m.header.log_time, m.data));
    }
    let server = crate::live::LiveServer::start(addr, spec)?;
    log::info!(target: "quadsim", "live view on ws://{}", server.address);
    Ok((server, routes))
}

/// The replay's DDS node and its writers: one per replayed channel, and `/clock`.
struct Outputs {
    pubs: BTreeMap<u16, CdrPublisher>,
    clock: Option<CdrPublisher>,
    node: CdrNode,
}

impl Outputs {
    fn new(channels: &BTreeMap<u16, Channel>, opts: &ReplayOptions) -> Result<Self, NodeError> {
        let mut node = CdrNode::new(
            &opts.namespace,
            &opts.node,
            opts.domain_id,
            opts.enclave.as_ref(),
        )?;
        let mut pubs = BTreeMap::new();
        for (id, c) in channels {
            // Every recorded message reaches a matched reliable reader: unacknowledged samples
            // stay for repair (a reader that stalled ~130 ms lost 129 of 2001 poses with
            // keep-last eviction), and a full window makes the write wait rather than drop.
            let topic = opts.remaps.apply(&c.topic);
            let w = node.publisher(&topic, &c.type_name, &c.qos, WriterFlow::Lossless)?;
            pubs.insert(*id, w);
        }
        let clock = opts
            .clock
            .then(|| {
                let q = Qos {
                    reliability: Reliability::BestEffort,
                    durability: Durability::Volatile,
                    depth: 1,
                };
                node.publisher(
                    &opts.remaps.apply("/clock"),
                    crate::ros::schema::CLOCK.name,
                    &q,
                    WriterFlow::KeepLast,
                )
            })
            .transpose()?;
        Ok(Outputs { pubs, clock, node })
    }

    /// Drops the channels' writers, the clock's, then the node and its participant.
    fn close(self) {
        drop(self.pubs);
        drop(self.clock);
        drop(self.node);
    }
}

/// A replay under way: where each message goes and what was done.
struct Player {
    out: Outputs,
    live: Option<crate::live::LiveSink>,
    /// The live channel of each recorded channel id.
    routes: BTreeMap<u16, usize>,
    clock_cdr: Vec<u8>,
    /// The log time last published on `/clock`.
    last_clock: Option<u64>,
    /// Lateness behind each message's deadline [ns].
    late: crate::stats::Histogram,
    report: ReplayReport,
}

impl Player {
    /// One pass over the file, paced by `pace(start)` from its start; false when stopped.
    fn pass<R: Read + Seek>(
        &mut self,
        rec: &mut Recording<R>,
        pace: impl Fn(u64) -> Playback,
        stop: &AtomicBool,
    ) -> Result<bool, ReplayError> {
        // A damaged tail ends the pass, as the end of the file does.
        let mut messages = rec
            .messages()
            .map_err(not_mcap)?
            .map_while(Result::ok)
            .peekable();
        // The first chunk is read and unpacked before the clock starts: the first messages
        // go out on time, not in a burst after it.
        let _ = messages.peek();
        let pace = pace(os::monotonic_ns());
        for m in messages {
            let (id, t) = (m.header.channel_id, m.header.log_time);
            if m.data.len() < 4 || !self.out.pubs.contains_key(&id) {
                continue;
            }
            if stop.load(Ordering::Relaxed) {
                return Ok(false);
            }
            let deadline = pace.deadline(t);
            os::sleep_until(deadline);
            self.late.record(pace.lateness(t, os::monotonic_ns()));
            self.clock(t);
            self.show(id, t, &m.data);
            let sent = self.out.pubs.get(&id).map(|w| w.publish_owned(m.data));
            match sent {
                Some(Ok(())) => self.report.published += 1,
                _ => self.report.errors += 1,
            }
        }
        Ok(true)
    }

    /// Publishes the recorded time `t` on `/clock` (when replayed) if it is new.
    fn clock(&mut self, t: u64) {
        let Some(c) = &self.out.clock else { return };
        if self.last_clock != Some(t) {
            let clock = Clock {
                clock: Time::from(Stamp::from_nanos(t)),
            };
            to_cdr(&clock, &mut self.clock_cdr);
            let _ = c.publish(&self.clock_cdr);
            self.last_clock = Some(t);
        }
    }

    /// Sends the message `data` of channel `id` logged at `t` to the live view, if it shows it.
    fn show(&mut self, id: u16, t: u64, data: &[u8]) {
        if let (Some(sink), Some(&c)) = (&mut self.live, self.routes.get(&id)) {
            match sink.batch() {
                Some(mut b) => {
                    b.push(c, t, data);
                    sink.send(b);
                }
                None => sink.drop_messages(1),
            }
        }
    }
}

/// The live view of a recording: each replayed channel of a type quadsim records (by its
/// recorded topic), the scene beside the first markers channel; and which live channel each
/// recorded channel id goes to.
fn live_spec(channels: &BTreeMap<u16, Channel>) -> (crate::live::LiveSpec, BTreeMap<u16, usize>) {
    use crate::live::{LiveChannel, LiveSpec};
    let mut spec = LiveSpec::default();
    let mut routes = BTreeMap::new();
    for (id, c) in channels {
        let Some(ty) = crate::ros::schema::by_name(&c.type_name) else {
            continue;
        };
        routes.insert(*id, spec.channels.len());
        if ty.name == crate::ros::schema::MARKER_ARRAY.name && spec.markers.is_none() {
            spec.markers = Some(spec.channels.len());
            spec.scene_topic = Some(crate::live::scene_topic(&c.topic));
        }
        spec.channels.push(LiveChannel::of(&c.topic, ty));
    }
    (spec, routes)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn channels_to_replay_and_the_first_log_time_come_from_the_stream() {
        let bytes = crate::record::pose_recording(250, &[("mode", "sim")], &[]);
        let cut = &bytes[..bytes.len() / 2];
        for b in [&bytes[..], cut] {
            let mut rec = Recording::open(std::io::Cursor::new(b)).unwrap();
            let (chs, t0) = channels(&mut rec, &[]).unwrap();
            assert_eq!(t0, 0);
            let c = &chs[&1];
            assert_eq!(
                (c.topic.as_str(), c.type_name.as_str()),
                ("/quad/pose", "geometry_msgs/msg/PoseStamped")
            );
            let e = channels(&mut rec, &["/nope".into()]).map(|_| ());
            assert!(matches!(e, Err(ReplayError::Empty(_))), "{e:?}");
        }
    }
}
