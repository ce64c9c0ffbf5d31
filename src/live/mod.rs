//! The live view (`quadsim run --live`, `quadsim replay FILE --live`): a Foxglove WebSocket
//! server (the `foxglove` crate, Foxglove SDK) that Foxglove and Lichtblick open as "Open
//! connection → ws://127.0.0.1:8765", no ROS needed. Every topic goes out as a channel with its
//! ROS 2 schema (`ros2msg`) and the CDR bytes the node publishes and records, plus
//! `<ns>/scene` (`foxglove.SceneUpdate`, see [`scene`]) made from the markers.
//!
//! The loop never waits for it: [`LiveSink`] copies each tick's messages into a batch from a
//! fixed pool and hands it to the live thread without blocking; with no free batch, or a full
//! queue, the tick's messages are dropped and counted. The server's own per-client outboxes
//! drop a slow client's oldest messages, also counted (the vendored crate's first patch).
//!
//! A client may offer `foxglove.sdk.v1.1`, `foxglove.sdk.v1` or the classic
//! `foxglove.websocket.v1` (Foxglove Studio, `@foxglove/ws-protocol`, Lichtblick before Dec
//! 2025): the server picks the first of these it offers, in that order, and refuses any other
//! offer with a warning that says what was offered (the vendored crate's third patch).

mod scene;
pub mod sink;

use std::net::{SocketAddr, ToSocketAddrs};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc::{Receiver, RecvTimeoutError, SyncSender};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::Duration;

use foxglove::websocket::{ChannelView, Client, ServerListener};
use foxglove::{ChannelBuilder, Context, PartialMetadata, RawChannel, Schema, WebSocketServer};

use crate::ros::msgs::{from_cdr, MarkerArray};
use crate::ros::schema::MsgType;

pub use sink::LiveSink;

/// The default address of the live view.
pub const DEFAULT_ADDRESS: &str = "127.0.0.1:8765";

#[derive(Debug, thiserror::Error)]
pub enum LiveError {
    #[error("live view address {0:?}: {1} (expected HOST:PORT, e.g. 127.0.0.1:8765)")]
    Address(String, String),
    #[error("live view: cannot listen on {0}: {1}")]
    Bind(SocketAddr, String),
    #[error("live view: cannot start its thread")]
    Thread(#[source] std::io::Error),
}

/// `HOST:PORT` (a name, an IPv4 or a bracketed IPv6 address) resolved to one address.
pub fn parse_address(text: &str) -> Result<SocketAddr, LiveError> {
    let bad = |why: &str| LiveError::Address(text.to_string(), why.to_string());
    if let Ok(a) = text.parse::<SocketAddr>() {
        return Ok(a);
    }
    let (host, port) = text.rsplit_once(':').ok_or_else(|| bad("no port"))?;
    port.parse::<u16>()
        .map_err(|_| bad("the port is not 0..=65535"))?;
    if host.is_empty() {
        return Err(bad("no host"));
    }
    text.to_socket_addrs()
        .map_err(|e| bad(&format!("cannot resolve the host: {e}")))?
        .next()
        .ok_or_else(|| bad("the host resolves to no address"))
}

/// The scene's topic beside a markers topic: `/quad/scene` for `/quad/markers`.
pub fn scene_topic(markers: &str) -> String {
    match markers.strip_suffix("markers") {
        Some(prefix) => format!("{prefix}scene"),
        None => format!("{markers}_scene"),
    }
}

/// One channel the view serves: a topic and its ROS 2 message type.
#[derive(Clone, Debug)]
pub struct LiveChannel {
    pub topic: String,
    /// `pkg/msg/Type`.
    pub schema_name: String,
    /// The `ros2msg` schema text (the root definition, then each dependency).
    pub schema_text: String,
}

impl LiveChannel {
    pub fn of(topic: &str, ty: &MsgType) -> Self {
        LiveChannel {
            topic: topic.to_string(),
            schema_name: ty.name.to_string(),
            schema_text: ty.schema_text(),
        }
    }
}

/// What the view serves: its channels, which of them carries quadsim's markers (its scene is
/// served as `scene_topic`), and a latched message (the URDF) re-sent to each new subscriber.
#[derive(Clone, Debug, Default)]
pub struct LiveSpec {
    pub channels: Vec<LiveChannel>,
    pub markers: Option<usize>,
    pub scene_topic: Option<String>,
    pub latched: Option<(usize, u64, Vec<u8>)>,
}

/// One handoff from the producer: messages as (channel, log time [ns], byte range in `bytes`).
#[derive(Debug, Default)]
pub struct Batch {
    msgs: Vec<(u32, u64, u32, u32)>,
    bytes: Vec<u8>,
}

impl Batch {
    pub fn push(&mut self, channel: usize, log_time_ns: u64, data: &[u8]) {
        let start = self.bytes.len() as u32;
        self.bytes.extend_from_slice(data);
        self.msgs
            .push((channel as u32, log_time_ns, start, data.len() as u32));
    }

    pub fn clear(&mut self) {
        self.msgs.clear();
        self.bytes.clear();
    }

    pub fn len(&self) -> usize {
        self.msgs.len()
    }

    pub fn is_empty(&self) -> bool {
        self.msgs.is_empty()
    }

    fn each(&self) -> impl Iterator<Item = (usize, u64, &[u8])> {
        self.msgs
            .iter()
            .map(|&(c, t, s, n)| (c as usize, t, &self.bytes[s as usize..(s + n) as usize]))
    }
}

/// What the view dropped so far.
#[derive(Debug, Default)]
pub struct LiveCounters {
    /// Messages the producer could not hand over (no free batch, or a full queue).
    pub handoff_dropped: AtomicU64,
    /// Messages logged to the server.
    pub served: AtomicU64,
}

/// Batches in the pool (and the queue's depth): about a quarter second of ticks at 1 kHz.
pub const POOL: usize = 256;

/// Re-sends the latched message when a client subscribes to its channel.
struct Listener {
    latched_topic: Option<String>,
    resend: Arc<AtomicBool>,
}

impl ServerListener for Listener {
    fn on_subscribe(&self, _client: Client, channel: ChannelView) {
        if self.latched_topic.as_deref() == Some(channel.topic()) {
            self.resend.store(true, Ordering::Relaxed);
        }
    }
}

/// `c` as a raw channel of `ctx`: CDR with its `ros2msg` schema.
fn raw_channel(ctx: &Arc<Context>, c: &LiveChannel) -> Result<Arc<RawChannel>, String> {
    ChannelBuilder::new(&c.topic)
        .context(ctx)
        .message_encoding("cdr")
        .schema(Schema::new(
            &c.schema_name,
            "ros2msg",
            c.schema_text.clone().into_bytes(),
        ))
        .build_raw()
        .map_err(|e| format!("channel {}: {e}", c.topic))
}

/// The running view: its server, its thread and the producer's ends of the queues.
pub struct LiveServer {
    pub address: SocketAddr,
    /// The channels' context: they close when it goes.
    _context: Arc<Context>,
    server: Option<foxglove::WebSocketServerHandle>,
    thread: Option<JoinHandle<()>>,
    stop: Arc<AtomicBool>,
    pub counters: Arc<LiveCounters>,
    tx: Option<SyncSender<Batch>>,
    spare: Option<Receiver<Batch>>,
    added: Option<std::sync::mpsc::Sender<Vec<LiveChannel>>>,
    /// Channels at start (the producer numbers the ones it adds after them).
    channels: usize,
}

/// The live thread: serves each batch on its channels (and the scene made from the markers),
/// sends the latched message again when a client subscribes, and hands the batch back.
struct LiveThread {
    ctx: Arc<Context>,
    channels: Vec<Arc<RawChannel>>,
    /// Channels added after start (a vehicle spawned).
    added: Receiver<Vec<LiveChannel>>,
    /// A client subscribed to the latched topic: send it again.
    resend: Arc<AtomicBool>,
    /// (channel, log time, data) of the latched message (the robot description).
    latched: Option<(usize, u64, Vec<u8>)>,
    batches: Receiver<Batch>,
    /// Where a served batch goes back to the producer.
    spare: SyncSender<Batch>,
    stop: Arc<AtomicBool>,
    /// The markers' channel, from which the scene is made.
    markers: Option<usize>,
    scene: Option<foxglove::Channel<foxglove::messages::SceneUpdate>>,
    counters: Arc<LiveCounters>,
}

impl LiveThread {
    fn run(mut self) {
        let mut resent = false;
        loop {
            self.add_channels();
            if self.resend.swap(false, Ordering::Relaxed) || !resent {
                if let Some((c, t, data)) = &self.latched {
                    send(&self.channels, *c, *t, data);
                }
                resent = true;
            }
            let mut b = match self.batches.recv_timeout(Duration::from_millis(50)) {
                Ok(b) => b,
                Err(RecvTimeoutError::Timeout) if !self.stop.load(Ordering::Relaxed) => continue,
                Err(_) => break,
            };
            self.add_channels();
            for (c, t, data) in b.each() {
                send(&self.channels, c, t, data);
                if Some(c) == self.markers {
                    let s = from_cdr::<MarkerArray>(data)
                        .ok()
                        .and_then(|m| scene::scene(&m));
                    if let (Some(ch), Some(s)) = (&self.scene, s) {
                        ch.log_with_meta(&s, PartialMetadata { log_time: Some(t) });
                    }
                }
            }
            self.counters
                .served
                .fetch_add(b.len() as u64, Ordering::Relaxed);
            b.clear();
            let _ = self.spare.try_send(b);
        }
    }

    /// Makes the channels added (a vehicle spawned), before any batch sent after them.
    fn add_channels(&mut self) {
        for added in self.added.try_iter() {
            for c in &added {
                match raw_channel(&self.ctx, c) {
                    Ok(ch) => self.channels.push(ch),
                    Err(e) => {
                        log::warn!("live view: {e}");
                        // Keeps the indices the producer predicted.
                        if let Some(first) = self.channels.first() {
                            self.channels.push(first.clone());
                        }
                    }
                }
            }
        }
    }
}

/// Serves `data` on channel `c` (if it is one), logged at `t`.
fn send(channels: &[Arc<RawChannel>], c: usize, t: u64, data: &[u8]) {
    if let Some(ch) = channels.get(c) {
        ch.log_with_meta(data, PartialMetadata { log_time: Some(t) });
    }
}

impl LiveServer {
    /// Listens on `address` and starts the live thread; fails before anything is served if
    /// the address is taken or not this machine's. Warns when `address` is not loopback.
    pub fn start(address: SocketAddr, spec: LiveSpec) -> Result<Self, LiveError> {
        if !address.ip().is_loopback() {
            log::warn!(
                "live view on {address}: anyone who can reach this address can watch the \
                 vehicle (use 127.0.0.1 to keep it on this machine)"
            );
        }
        // Bind first with std to report a taken or foreign address clearly, then let the
        // server take the port.
        std::net::TcpListener::bind(address)
            .map_err(|e| LiveError::Bind(address, e.to_string()))?;
        let ctx = Context::new();
        let resend = Arc::new(AtomicBool::new(false));
        let latched_topic = spec
            .latched
            .as_ref()
            .and_then(|(c, _, _)| spec.channels.get(*c))
            .map(|c| c.topic.clone());
        let channels: Vec<Arc<RawChannel>> = spec
            .channels
            .iter()
            .map(|c| raw_channel(&ctx, c).map_err(|e| LiveError::Bind(address, e)))
            .collect::<Result<_, _>>()?;
        let scene = spec.scene_topic.as_ref().map(|t| {
            ChannelBuilder::new(t)
                .context(&ctx)
                .build::<foxglove::messages::SceneUpdate>()
        });
        let server = WebSocketServer::new()
            .name("quadsim")
            .context(&ctx)
            .bind(address.ip().to_string(), address.port())
            .listener(Arc::new(Listener {
                latched_topic,
                resend: resend.clone(),
            }))
            .start_blocking()
            .map_err(|e| LiveError::Bind(address, e.to_string()))?;
        let address = SocketAddr::new(address.ip(), server.port());
        let (tx, rx) = std::sync::mpsc::sync_channel::<Batch>(POOL);
        let (spare_tx, spare_rx) = std::sync::mpsc::sync_channel::<Batch>(POOL + 1);
        let (added_tx, added_rx) = std::sync::mpsc::channel::<Vec<LiveChannel>>();
        for _ in 0..POOL {
            let _ = spare_tx.try_send(Batch::default());
        }
        let stop = Arc::new(AtomicBool::new(false));
        let counters = Arc::new(LiveCounters::default());
        let n_channels = channels.len();
        let thread = LiveThread {
            ctx: ctx.clone(),
            channels,
            added: added_rx,
            resend,
            latched: spec.latched,
            batches: rx,
            spare: spare_tx,
            stop: stop.clone(),
            markers: spec.markers,
            scene,
            counters: counters.clone(),
        };
        let thread = std::thread::Builder::new()
            .name("quadsim-live".into())
            .spawn(move || thread.run())
            .map_err(LiveError::Thread)?;
        Ok(LiveServer {
            address,
            _context: ctx,
            server: Some(server),
            thread: Some(thread),
            stop,
            counters,
            tx: Some(tx),
            spare: Some(spare_rx),
            added: Some(added_tx),
            channels: n_channels,
        })
    }

    /// The producer's end (once: the loop's sink, or replay).
    pub fn sink(&mut self) -> Option<LiveSink> {
        Some(LiveSink::new(
            self.tx.take()?,
            self.spare.take()?,
            self.added.take()?,
            self.channels,
            self.counters.clone(),
        ))
    }

    /// Messages dropped so far: at the handoff, and from slow clients' outboxes.
    pub fn dropped(&self) -> (u64, u64) {
        (
            self.counters.handoff_dropped.load(Ordering::Relaxed),
            self.server.as_ref().map_or(0, |s| s.dropped_messages()),
        )
    }

    /// Stops the thread (after what was queued) and the server.
    pub fn finish(mut self) -> LiveSummary {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
        let (handoff, clients) = self.dropped();
        if let Some(s) = self.server.take() {
            let _ = s.stop();
        }
        LiveSummary {
            served: self.counters.served.load(Ordering::Relaxed),
            handoff_dropped: handoff,
            client_dropped: clients,
        }
    }
}

/// What the view did, for the exit summary.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct LiveSummary {
    pub served: u64,
    pub handoff_dropped: u64,
    pub client_dropped: u64,
}

impl std::fmt::Display for LiveSummary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "live view: {} messages served, {} dropped at the handoff, {} dropped for slow clients",
            self.served, self.handoff_dropped, self.client_dropped
        )
    }
}

#[cfg(test)]
mod handshake_tests;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn addresses_parse_or_say_why_not() {
        assert_eq!(
            parse_address("127.0.0.1:8765").expect("v4"),
            "127.0.0.1:8765".parse().expect("addr")
        );
        assert!(parse_address("[::1]:9000").expect("v6").ip().is_loopback());
        assert!(parse_address("localhost:8765")
            .expect("name")
            .ip()
            .is_loopback());
        for (bad, why) in [
            ("8765", "no port"),
            ("127.0.0.1:99999", "0..=65535"),
            (":8765", "no host"),
            ("no.such.host.invalid:8765", "resolve"),
        ] {
            let e = parse_address(bad).expect_err(bad).to_string();
            assert!(e.contains(why), "{bad}: {e}");
        }
    }

    #[test]
    fn a_taken_port_fails_at_start() {
        let taken = std::net::TcpListener::bind("127.0.0.1:0").expect("bind");
        let addr = taken.local_addr().expect("addr");
        let e = LiveServer::start(addr, LiveSpec::default())
            .err()
            .expect("taken");
        assert!(e.to_string().contains("cannot listen on"), "{e}");
    }
}
