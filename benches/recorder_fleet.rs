//! The recorder alone at a fleet's message rate: 100 vehicles' pose, twist, odom and imu at 1 kHz
//! (400 k messages/s of 100-700 B of CDR), what `quadsim run` hands its recorder at N = 100 with
//! every state topic at full rate. The messages are the engine's (default config: RK4, IMU
//! noise on, each vehicle under its own command), encoded once beforehand into memory; then, for
//! each of a few recorder settings (zstd level or none, chunk size, compressor thread), timed side
//! by side in one run (medians of `--reps` rounds, the settings interleaved in each round):
//!
//! - (t) as the node records: `SessionLog::push_cdr` of every message, the batch handed to the
//!   writer thread every 100 ticks (`record.flush_interval` 0.1 s), then a chunk flush; to a file.
//!   The writer's CPU is the process's minus this thread's (so the compressor thread counts).
//! - (1) a `Recorder` on this thread alone (`write_raw`, a flush every 100 ticks): the cost of
//!   framing, compressing and writing, nothing else.
//!
//! Prints per setting: messages/s the writer can take (messages / its CPU time), CPU per message,
//! whether it keeps up with 400 k/s on one core, the file size.
//!
//!     cargo bench --bench recorder_fleet -- [--vehicles 100] [--seconds 2] [--reps 3]
//!
//! The recorder has no lz4: chunks are zstd or uncompressed (`record::RecordOptions`).

#![allow(clippy::unwrap_used)] // a test (or bench) helper may unwrap

#[path = "common/fleet_commands.rs"]
mod fleet_commands;
use fleet_commands::fleet_commands;
use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::Path;
use std::time::Instant;

use quadsim::config::Config;
use quadsim::engine::{Engine, EngineSpec, Inputs, Tick, VehicleSpec};
use quadsim::record::{Extras, RecordOptions, Recorder, SessionLog};
use quadsim::ros::encoded::Encoded;
use quadsim::ros::schema;
use quadsim::ros::topics::{fleet_topics, Topic};
use quadsim::time::Stamp;

const TOPICS: [Topic; 4] = [Topic::Pose, Topic::Twist, Topic::Odom, Topic::Imu];
/// Ticks between hand-overs and chunk flushes (`record.flush_interval` 0.1 s at 1 kHz).
const FLUSH_TICKS: usize = 100;

/// Every state message of `ticks` ticks of `n` vehicles, encoded: per tick, per vehicle, the
/// four in topic order; (end offset in `data`) for each.
struct Messages {
    n: usize,
    ticks: usize,
    period_ns: u64,
    ends: Vec<usize>,
    data: Vec<u8>,
}

impl Messages {
    fn each(&self, mut f: impl FnMut(usize, usize, usize, Stamp, &[u8])) {
        let mut start = 0;
        let mut i = 0;
        for tick in 0..self.ticks {
            let t = Stamp::from_nanos((tick as u64 + 1) * self.period_ns);
            for v in 0..self.n {
                for k in 0..4 {
                    let end = self.ends[i];
                    f(tick, v, k, t, &self.data[start..end]);
                    start = end;
                    i += 1;
                }
            }
        }
    }
}

fn config(n: usize) -> Config {
    let mut c = Config::default();
    c.fleet.count = Some(n);
    c.initial_state.position = [0.0, 0.0, 5.0];
    c
}

fn encode(c: &Config, n: usize, ticks: usize) -> Messages {
    let mut e = Engine::new(
        EngineSpec::node(c, 0, "/quadsim"),
        &VehicleSpec::fleet(c),
        &Inputs::default(),
    );
    let mut cdr = Encoded::default();
    let mut inputs = Inputs::default();
    let mut m = Messages {
        n,
        ticks,
        period_ns: c.period_ns(),
        ends: Vec::with_capacity(ticks * n * 4),
        data: Vec::new(),
    };
    for k in 0..ticks {
        fleet_commands(&mut inputs, k, n);
        let Tick::Stepped(o) = e.tick(&inputs) else {
            panic!("halted")
        };
        cdr.encode(&o, None);
        assert!(cdr.due.iter().all(|d| *d), "every state topic every tick");
        for s in &cdr.states {
            for b in s.each() {
                m.data.extend_from_slice(b);
                m.ends.push(m.data.len());
            }
        }
    }
    m
}

/// Whose CPU time [`cpu_ns`] reads.
#[derive(Clone, Copy)]
enum Cpu {
    /// The process: all its threads, ended ones included.
    Process,
    /// The calling thread.
    Thread,
}

/// CPU time [ns] (utime + stime of /proc/self/stat or /proc/thread-self/stat, in ticks of
/// 10 ms: each run here takes 0.3-3 s of CPU).
fn cpu_ns(who: Cpu) -> u64 {
    let path = match who {
        Cpu::Process => "/proc/self/stat",
        Cpu::Thread => "/proc/thread-self/stat",
    };
    let stat = std::fs::read_to_string(path).unwrap();
    let after = &stat[stat.rfind(')').unwrap() + 2..];
    let f: Vec<&str> = after.split_whitespace().collect();
    let ticks: u64 = f[11..13].iter().map(|v| v.parse::<u64>().unwrap()).sum();
    ticks * 10_000_000
}

/// One timing: wall [s], the writer's CPU [s], messages written, file bytes.
#[derive(Clone, Copy, Default)]
struct Run {
    wall: f64,
    writer_cpu: f64,
    messages: u64,
    bytes: u64,
}

fn file(path: &Path) -> BufWriter<File> {
    BufWriter::with_capacity(1 << 20, File::create(path).unwrap())
}

/// (t): through `SessionLog` and its writer thread, as the node records.
fn thread_path(m: &Messages, c: &Config, o: RecordOptions, path: &Path) -> Run {
    let topics = fleet_topics("/", c);
    assert_eq!(topics.len(), m.n);
    let (p0, t0, w0) = (cpu_ns(Cpu::Process), cpu_ns(Cpu::Thread), Instant::now());
    let mut log = SessionLog::start_with_options(
        file(path),
        o,
        &topics,
        &c.qos,
        Extras::default(),
        BTreeMap::new(),
        "",
    )
    .unwrap();
    m.each(|tick, v, k, t, cdr| {
        log.push_cdr(TOPICS[k], v, t, cdr);
        if v == m.n - 1 && k == 3 && (tick + 1) % FLUSH_TICKS == 0 {
            // Waiting for room (nothing lost), then the chunk closed as the node closes it.
            log.hand_over().unwrap();
            log.hand_over_now().unwrap();
        }
    });
    let (_, stats) = log.finish(BTreeMap::new()).unwrap();
    let wall = w0.elapsed().as_secs_f64();
    let process = cpu_ns(Cpu::Process) - p0;
    let this = cpu_ns(Cpu::Thread) - t0;
    Run {
        wall,
        writer_cpu: process.saturating_sub(this) as f64 / 1e9,
        messages: stats.messages,
        bytes: std::fs::metadata(path).unwrap().len(),
    }
}

/// (1): a `Recorder` on this thread alone.
fn one_thread(m: &Messages, c: &Config, o: RecordOptions, path: &Path) -> Run {
    let topics = fleet_topics("/", c);
    let (t0, w0) = (cpu_ns(Cpu::Thread), Instant::now());
    let mut rec = Recorder::with_options(file(path), o).unwrap();
    let q = &c.qos;
    let mut ch = Vec::new();
    for t in &topics {
        ch.push([
            rec.add_topic(&t.pose, &schema::POSE_STAMPED, &q.pose)
                .unwrap(),
            rec.add_topic(&t.twist, &schema::TWIST_STAMPED, &q.twist)
                .unwrap(),
            rec.add_topic(&t.odom, &schema::ODOMETRY, &q.odom).unwrap(),
            rec.add_topic(&t.imu, &schema::IMU, &q.imu).unwrap(),
        ]);
    }
    m.each(|tick, v, k, t, cdr| {
        rec.write_raw(ch[v][k], t, t, cdr).unwrap();
        if v == m.n - 1 && k == 3 && (tick + 1) % FLUSH_TICKS == 0 {
            rec.flush().unwrap();
        }
    });
    let (_, stats) = rec.finish().unwrap();
    // With compress_aside the compression runs on another thread: count the process then.
    let cpu = if o.compress_aside {
        f64::NAN
    } else {
        (cpu_ns(Cpu::Thread) - t0) as f64 / 1e9
    };
    Run {
        wall: w0.elapsed().as_secs_f64(),
        writer_cpu: cpu,
        messages: stats.messages,
        bytes: std::fs::metadata(path).unwrap().len(),
    }
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn arg<T: std::str::FromStr>(args: &[String], name: &str, default: T) -> T {
    args.iter()
        .position(|a| a == name)
        .and_then(|i| args.get(i + 1)?.parse().ok())
        .unwrap_or(default)
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let n: usize = arg(&args, "--vehicles", 100);
    let seconds: f64 = arg(&args, "--seconds", 2.0);
    let reps: usize = arg(&args, "--reps", 3);
    let c = config(n);
    let ticks = (seconds * 1e9 / c.period_ns() as f64).round() as usize;
    let t0 = Instant::now();
    let m = encode(&c, n, ticks);
    let count = m.ends.len() as u64;
    let offered = count as f64 / seconds;
    let mut sizes = [0usize; 4];
    let mut start = 0;
    for (i, &end) in m.ends.iter().take(4).enumerate() {
        sizes[i] = end - start;
        start = end;
    }
    println!(
        "{n} vehicles x 4 state topics x {ticks} ticks = {count} messages, {:.1} MB of CDR \
         ({:.0} B each on average; pose/twist/odom/imu {sizes:?} B), encoded in {:.1} s; \
         {offered:.0} messages/s offered in real time; medians of {reps}",
        m.data.len() as f64 / 1e6,
        m.data.len() as f64 / count as f64,
        t0.elapsed().as_secs_f64()
    );

    let d = RecordOptions::default();
    let settings: Vec<(String, RecordOptions)> = [
        (None, 1 << 20, false),
        (Some(-3), 1 << 20, false),
        (Some(-1), 1 << 20, false),
        (Some(1), 1 << 20, false),
        (Some(3), 1 << 20, false),
        (Some(-3), 256 << 10, false),
        (Some(-3), 4 << 20, false),
        (Some(-3), 16 << 20, false),
        (Some(-3), 4 << 20, true),
    ]
    .into_iter()
    .map(|(level, chunk_size, compress_aside)| {
        let o = RecordOptions {
            chunk_size,
            level,
            compress_aside,
        };
        let name = format!(
            "{} chunk {:>5} KiB{}{}",
            level.map_or("none   ".to_string(), |l| format!("zstd {l:>2}")),
            chunk_size >> 10,
            if compress_aside { " aside" } else { "      " },
            if o == d { " (default)" } else { "" }
        );
        (name, o)
    })
    .collect();

    let dir = std::env::temp_dir().join(format!("quadsim-recorder-fleet-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("r.mcap");
    let mut runs: Vec<[Vec<Run>; 2]> = settings.iter().map(|_| [vec![], vec![]]).collect();
    for _ in 0..reps {
        for (i, (_, o)) in settings.iter().enumerate() {
            for (j, part) in [thread_path, one_thread].iter().enumerate() {
                let r = part(&m, &c, *o, &path);
                assert_eq!(r.messages, count);
                std::fs::remove_file(&path).unwrap();
                runs[i][j].push(r);
            }
        }
    }
    std::fs::remove_dir_all(&dir).unwrap();

    println!(
        "{:<40} | (t) writer thread, as the node: {:>9} {:>7} {:>6} {:>7} | (1) one thread: {:>9} {:>7} | {:>7} {:>6}",
        "setting", "msgs/CPU-s", "ns/msg", "core %", "wall s", "msgs/CPU-s", "ns/msg", "file MB", "ratio"
    );
    for ((name, _), r) in settings.iter().zip(&runs) {
        let cpu_t = median(r[0].iter().map(|x| x.writer_cpu).collect());
        let wall_t = median(r[0].iter().map(|x| x.wall).collect());
        let cpu_1 = median(r[1].iter().map(|x| x.writer_cpu).collect());
        let bytes = r[0][0].bytes as f64;
        println!(
            "{name:<40} | {:>41.0} {:>7.0} {:>6.1} {:>7.2} | {:>25.0} {:>7.0} | {:>7.1} {:>6.2}",
            count as f64 / cpu_t,
            cpu_t * 1e9 / count as f64,
            // Of one core, at the real-time rate (400 k/s for 100 vehicles).
            100.0 * cpu_t / seconds,
            wall_t,
            count as f64 / cpu_1,
            cpu_1 * 1e9 / count as f64,
            bytes / 1e6,
            m.data.len() as f64 / bytes,
        );
    }
}
