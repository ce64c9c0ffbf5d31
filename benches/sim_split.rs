//! Where the time of `quadsim sim` goes: a 60 s scenario under the embedded default config, timed
//! in parts side by side in one run (medians of several repetitions):
//!
//! - (a) physics: the simulator stepping, no messages;
//! - (b) physics + message update + CDR encode of every recorded message;
//! - (c) the recorder alone: the same CDR bytes, encoded beforehand into memory, through
//!   `SessionLog::push_cdr` to the recorder thread and a file; (c1) the same bytes through a
//!   `Recorder` on one thread, no queue: compressing and writing them and nothing else, the
//!   limit of a recorded run. (c0) is (c) with uncompressed chunks: the write alone (framing,
//!   CRCs, the file).
//! - (e) (b) and (c) together the way the node will run them: each message encoded once on the
//!   caller's thread and its bytes pushed to the recorder;
//! - (d) the whole `runtime::offline::run` with recording to a file;
//! - the CLI end to end (`quadsim sim --scenario … --out …`), the old binary and this one.
//!
//! `cargo bench --bench sim_split -- [--reps N] [--sweep]`: `--sweep` also times (c) and (e) over
//! chunk sizes, zstd levels and a compressor thread beside the writer (how `RecordOptions::default` was chosen). The old
//! binary (an older build to compare with) is `$QUADSIM_BEFORE`, left out when unset.

#![allow(clippy::unwrap_used)] // a test (or bench) helper may unwrap

use std::collections::BTreeMap;
use std::fs::File;
use std::hint::black_box;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use nalgebra::Vector3;
use quadsim::command::{Command, Mode};
use quadsim::config::Config;
use quadsim::dynamics::RigidBody;
use quadsim::record::{Extras, RecordOptions, Recorder, SessionLog};
use quadsim::ros::convert::StateMessages;
use quadsim::ros::msgs::{self, to_cdr, Header};
use quadsim::ros::topics::{Topic, Topics};
use quadsim::runtime::offline;
use quadsim::scenario::{Scenario, TimedCommand};
use quadsim::sim::{Guarded, Simulator};
use quadsim::time::{SimTime, Stamp};

/// The seed's roll/pitch run, 60 s long: hover from t = 0, pulses at 1.0–1.2 s and 1.4–1.6 s.
const SCENARIO_YAML: &str = "\
duration: 60.0
initial_state: {position: [0, 0, 2]}
commands:
  - {t: 0.0, mode: mixer, u: [9.86, 0, 0, 0]}
  - {t: 1.0, mode: mixer, u: [9.86, 0.001, 0.001, 0]}
  - {t: 1.2, mode: mixer, u: [9.86, 0, 0, 0]}
  - {t: 1.4, mode: mixer, u: [9.86, -0.001, -0.001, 0]}
  - {t: 1.6, mode: mixer, u: [9.86, 0, 0, 0]}
";

/// [`SCENARIO_YAML`], built in code.
fn scenario() -> Scenario {
    let at = |t: f64, u: [f64; 4]| TimedCommand {
        t: SimTime::from_secs_f64(t).unwrap(),
        command: Command::new(Mode::Mixer, u),
        vehicle: None,
    };
    Scenario {
        duration: SimTime::from_secs_f64(60.0).unwrap(),
        initial: RigidBody::at_rest(Vector3::new(0.0, 0.0, 2.0)),
        commands: vec![
            at(0.0, [9.86, 0.0, 0.0, 0.0]),
            at(1.0, [9.86, 0.001, 0.001, 0.0]),
            at(1.2, [9.86, 0.0, 0.0, 0.0]),
            at(1.4, [9.86, -0.001, -0.001, 0.0]),
            at(1.6, [9.86, 0.0, 0.0, 0.0]),
        ],
    }
}

/// Messages per batch handed to the recorder (as `offline::run` hands them: 250 ticks of 4).
const BATCH_MESSAGES: usize = 1000;

/// The offline loop of `runtime::offline::run` (commands due, step, state at the next tick),
/// calling `emit(topic, t, cdr)` for every message it records when `encode` is set.
fn fly<F: FnMut(Topic, Stamp, &[u8])>(
    config: &Config,
    sc: &Scenario,
    encode: bool,
    mut emit: F,
) -> u64 {
    let period = config.period_ns();
    let dt = config.dt();
    let total = sc.duration.ceil_tick(period);
    let mut sim = Simulator::new(config.sim_params(), sc.initial);
    let (gs, as_) = quadsim::sensors::Imu::new(config.imu.clone()).noise_std(dt);
    let mut m = StateMessages::new(gs * gs, as_ * as_);
    let mut buf = Vec::with_capacity(1024);
    let mut current = Command::IDLE;
    let mut next = sc.commands.iter().peekable();
    let mut apply_due = |tick: u64, current: &mut Command, buf: &mut Vec<u8>, emit: &mut F| {
        while let Some(tc) = next.next_if(|tc| tc.t.ceil_tick(period) <= tick) {
            *current = tc.command;
            if encode {
                let c = msgs::Command {
                    header: Header {
                        stamp: Stamp::at(0, tc.t).into(),
                        frame_id: String::new(),
                    },
                    mode: tc.command.mode.wire(),
                    u: tc.command.u,
                };
                to_cdr(&c, buf);
                emit(Topic::Cmd, Stamp::from_nanos(tick * period), buf);
            }
        }
    };
    let state = |t: Stamp, m: &StateMessages, buf: &mut Vec<u8>, emit: &mut F| {
        to_cdr(&m.pose, buf);
        emit(Topic::Pose, t, buf);
        to_cdr(&m.twist, buf);
        emit(Topic::Twist, t, buf);
        to_cdr(&m.odom, buf);
        emit(Topic::Odom, t, buf);
        to_cdr(&m.imu, buf);
        emit(Topic::Imu, t, buf);
    };
    apply_due(0, &mut current, &mut buf, &mut emit);
    if sc.commands.first().is_some_and(|c| c.t == SimTime::ZERO) {
        sim.spin_up(&current);
    }
    let mut last = sim.observe(&current, dt);
    if encode {
        m.update(Stamp::ZERO, &last);
        state(Stamp::ZERO, &m, &mut buf, &mut emit);
    }
    for k in 0..total {
        if k > 0 {
            apply_due(k, &mut current, &mut buf, &mut emit);
        }
        match sim.step_guarded(&current, dt, config.on_non_finite) {
            Guarded::Finite(o) | Guarded::Reset(o) => last = o,
            Guarded::Stopped => break,
        }
        if encode {
            let t = Stamp::from_nanos((k + 1) * period);
            m.update(t, &last);
            state(t, &m, &mut buf, &mut emit);
        }
    }
    black_box(&last);
    total
}

/// Every recorded message of the run, encoded: (topic, log time, end offset in `data`).
struct Encoded {
    index: Vec<(Topic, Stamp, usize)>,
    data: Vec<u8>,
}

fn encode_all(config: &Config, sc: &Scenario) -> Encoded {
    let mut e = Encoded {
        index: Vec::new(),
        data: Vec::new(),
    };
    fly(config, sc, true, |topic, t, cdr| {
        e.data.extend_from_slice(cdr);
        e.index.push((topic, t, e.data.len()));
    });
    e
}

fn start_log(path: &Path, options: RecordOptions, config: &Config) -> SessionLog<BufWriter<File>> {
    let f = BufWriter::with_capacity(1 << 20, File::create(path).unwrap());
    let yaml = config.to_yaml();
    let metadata = BTreeMap::from([
        ("mode".into(), "sim".into()),
        ("config".into(), yaml.clone()),
    ]);
    SessionLog::start_with_options(
        f,
        options,
        std::slice::from_ref(&Topics::default()),
        &config.qos,
        Extras::default(),
        metadata,
        &yaml,
    )
    .unwrap()
}

/// (c): the pre-encoded bytes through the recorder to `path`.
fn record_encoded(e: &Encoded, path: &Path, options: RecordOptions, config: &Config) -> u64 {
    let mut log = start_log(path, options, config);
    let mut start = 0;
    for &(topic, t, end) in &e.index {
        log.push_cdr(topic, 0, t, &e.data[start..end]);
        start = end;
        if log.pending() >= BATCH_MESSAGES {
            log.hand_over().unwrap();
        }
    }
    log.finish(BTreeMap::new()).unwrap().1.messages
}

/// (c1): the pre-encoded bytes through a `Recorder` on this thread alone (no queue, no second
/// thread): compressing and writing them, nothing else.
fn write_encoded(e: &Encoded, path: &Path, options: RecordOptions, config: &Config) -> u64 {
    use quadsim::ros::schema;
    let f = BufWriter::with_capacity(1 << 20, File::create(path).unwrap());
    let mut rec = Recorder::with_options(f, options).unwrap();
    let (t, q) = (Topics::default(), &config.qos);
    let pose = rec
        .add_topic(&t.pose, &schema::POSE_STAMPED, &q.pose)
        .unwrap();
    let twist = rec
        .add_topic(&t.twist, &schema::TWIST_STAMPED, &q.twist)
        .unwrap();
    let odom = rec.add_topic(&t.odom, &schema::ODOMETRY, &q.odom).unwrap();
    let imu = rec.add_topic(&t.imu, &schema::IMU, &q.imu).unwrap();
    let cmd = rec.add_topic(&t.cmd, &schema::COMMAND, &q.cmd).unwrap();
    let mut start = 0;
    for &(topic, t, end) in &e.index {
        let ch = match topic {
            Topic::Pose => pose,
            Topic::Twist => twist,
            Topic::Odom => odom,
            Topic::Imu => imu,
            _ => cmd,
        };
        rec.write_raw(ch, t, t, &e.data[start..end]).unwrap();
        start = end;
    }
    rec.finish().unwrap().1.messages
}

/// (e): encode once on this thread, push the bytes, the recorder compresses and writes.
fn fly_and_record(config: &Config, sc: &Scenario, path: &Path, options: RecordOptions) -> u64 {
    let mut log = start_log(path, options, config);
    fly(config, sc, true, |topic, t, cdr| {
        log.push_cdr(topic, 0, t, cdr);
        if log.pending() >= BATCH_MESSAGES {
            log.hand_over().unwrap();
        }
    });
    log.finish(BTreeMap::new()).unwrap().1.messages
}

/// (d): the offline runner as `quadsim sim` calls it.
fn offline_run(config: &Config, sc: &Scenario, path: &Path) -> u64 {
    let f = BufWriter::with_capacity(1 << 20, File::create(path).unwrap());
    let names = offline::SimNames::default_for(config);
    let (summary, _) = offline::run(config, sc, SCENARIO_YAML, &names, Some(f), |_, _| {}).unwrap();
    summary.record.unwrap().messages
}

fn median(reps: usize, mut f: impl FnMut()) -> Duration {
    let mut v: Vec<Duration> = (0..reps)
        .map(|_| {
            let t0 = Instant::now();
            f();
            t0.elapsed()
        })
        .collect();
    v.sort();
    v[v.len() / 2]
}

/// CPU time this process and its waited-for children have used, all threads (ended ones
/// included) [ms]: utime, stime, cutime and cstime of /proc/self/stat, in ticks of 10 ms.
fn cpu_ms() -> f64 {
    let stat = std::fs::read_to_string("/proc/self/stat").unwrap();
    let after = &stat[stat.rfind(')').unwrap() + 2..];
    let f: Vec<&str> = after.split_whitespace().collect();
    let ticks: u64 = f[11..15].iter().map(|v| v.parse::<u64>().unwrap()).sum();
    ticks as f64 * 10.0
}

/// Medians of `reps` timings of each of `parts`, run in turn (one of each per round) so that a
/// change in the load of this shared machine weighs on all of them alike; and the mean CPU time
/// each used (all threads) [ms].
fn medians(reps: usize, parts: &mut [&mut dyn FnMut()]) -> (Vec<Duration>, Vec<f64>) {
    let mut t = vec![Vec::with_capacity(reps); parts.len()];
    let mut cpu = vec![0.0; parts.len()];
    for _ in 0..reps {
        for ((part, t), cpu) in parts.iter_mut().zip(&mut t).zip(&mut cpu) {
            let (t0, c0) = (Instant::now(), cpu_ms());
            part();
            t.push(t0.elapsed());
            *cpu += (cpu_ms() - c0) / reps as f64;
        }
    }
    let t = t
        .into_iter()
        .map(|mut v| {
            v.sort();
            v[v.len() / 2]
        })
        .collect();
    (t, cpu)
}

fn ms(d: Duration) -> f64 {
    d.as_secs_f64() * 1e3
}

fn cli(bin: &Path, scenario: &Path, out: &Path) {
    let st = std::process::Command::new(bin)
        .args(["sim", "--scenario"])
        .arg(scenario)
        .arg("--out")
        .arg(out)
        .stdout(std::process::Stdio::null())
        .status()
        .unwrap();
    assert!(st.success(), "{} failed", bin.display());
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let reps = args
        .iter()
        .position(|a| a == "--reps")
        .and_then(|i| args.get(i + 1)?.parse().ok())
        .unwrap_or(7);
    let sweep = args.iter().any(|a| a == "--sweep");
    // `--only c0|c|e`: that part alone, repeated (for a profiler).
    let only = args
        .iter()
        .position(|a| a == "--only")
        .and_then(|i| args.get(i + 1).cloned());
    let config = Config::default();
    let sc = scenario();
    assert_eq!(Scenario::from_yaml(SCENARIO_YAML).unwrap(), sc);
    let dir = std::env::temp_dir().join(format!("quadsim-sim-split-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = |name: &str| -> PathBuf { dir.join(name) };
    let sim_s = sc.duration.as_secs_f64();

    let enc = encode_all(&config, &sc);
    let (n, bytes) = (enc.index.len(), enc.data.len());
    println!(
        "60 s scenario, default config: {n} messages, {:.1} MB of CDR; medians of {reps}",
        bytes as f64 / 1e6
    );
    if let Some(part) = only {
        let o = match part.as_str() {
            "c0" => RecordOptions {
                level: None,
                ..RecordOptions::default()
            },
            _ => RecordOptions::default(),
        };
        let t = median(reps, || match part.as_str() {
            "e" => {
                fly_and_record(&config, &sc, &file("o.mcap"), o);
            }
            _ => {
                record_encoded(&enc, &file("o.mcap"), o, &config);
            }
        });
        println!("({part}) {:.1} ms", ms(t));
        std::fs::remove_dir_all(&dir).unwrap();
        return;
    }
    let chosen = RecordOptions::default();
    let none = RecordOptions {
        level: None,
        ..chosen
    };
    let (t, cpu) = medians(
        reps,
        &mut [
            &mut || {
                black_box(fly(&config, &sc, false, |_, _, _| {}));
            },
            &mut || {
                let mut sum = 0usize;
                fly(&config, &sc, true, |_, _, cdr| sum += cdr.len());
                assert_eq!(black_box(sum), bytes);
            },
            &mut || {
                record_encoded(&enc, &file("c0.mcap"), none, &config);
            },
            &mut || {
                let m = record_encoded(&enc, &file("c.mcap"), chosen, &config);
                assert_eq!(m, n as u64);
            },
            &mut || {
                let m = write_encoded(&enc, &file("c1.mcap"), chosen, &config);
                assert_eq!(m, n as u64);
            },
            &mut || {
                let m = fly_and_record(&config, &sc, &file("e.mcap"), chosen);
                assert_eq!(m, n as u64);
            },
            &mut || {
                assert_eq!(offline_run(&config, &sc, &file("d.mcap")), n as u64);
            },
        ],
    );
    let (a, b, c0, c, c1, e, d) = (t[0], t[1], t[2], t[3], t[4], t[5], t[6]);
    let cpu = [cpu[0], cpu[1], cpu[2], cpu[3], cpu[4], cpu[5], cpu[6]];
    let size = |name: &str| std::fs::metadata(file(name)).unwrap().len() as f64 / 1e6;
    println!("recorder options: {chosen:?}");
    println!("part                                        wall (median)   CPU, all threads (mean)");
    let rt = |d: Duration| format!("{:5.0}x real time", sim_s / d.as_secs_f64());
    let rows = [
        ("(a) physics only", a, String::new()),
        (
            "(b) physics + update + CDR encode",
            b,
            format!("encode {:.1} ms", ms(b.saturating_sub(a))),
        ),
        (
            "(c0) write alone, uncompressed chunks",
            c0,
            format!("{:.1} MB", size("c0.mcap")),
        ),
        (
            "(c) compress + write, recorder thread",
            c,
            format!(
                "{:.1} MB; compress ≈ {:.1} ms",
                size("c.mcap"),
                ms(c.saturating_sub(c0))
            ),
        ),
        (
            "(c1) compress + write, one thread",
            c1,
            format!("{:.1} MB", size("c1.mcap")),
        ),
        (
            "(e) encode once + push_cdr + recorder",
            e,
            format!(
                "{}  (e)/(c1) = {:.2}  (e)/(c) = {:.2}",
                rt(e),
                e.as_secs_f64() / c1.as_secs_f64(),
                e.as_secs_f64() / c.as_secs_f64()
            ),
        ),
        (
            "(d) offline::run with recording",
            d,
            format!(
                "{}  (d)/(c1) = {:.2}  (d)/(c) = {:.2}",
                rt(d),
                d.as_secs_f64() / c1.as_secs_f64(),
                d.as_secs_f64() / c.as_secs_f64()
            ),
        ),
    ];
    for (i, (name, t, extra)) in rows.iter().enumerate() {
        println!(
            "{name:42} {:8.1} ms     {:8.1} ms   {extra}",
            ms(*t),
            cpu[i]
        );
    }

    let scenario_file = file("scenario.yaml");
    std::fs::write(&scenario_file, SCENARIO_YAML).unwrap();
    let now = PathBuf::from(env!("CARGO_BIN_EXE_quadsim"));
    let mut bins = vec![("this", now)];
    if let Some(before) = std::env::var_os("QUADSIM_BEFORE").map(PathBuf::from) {
        bins.insert(0, ("before", before));
    }
    let mut runs: Vec<Box<dyn FnMut()>> = bins
        .iter()
        .map(|(_, bin)| {
            let (bin, sc, out) = (bin.clone(), scenario_file.clone(), file("cli.mcap"));
            Box::new(move || cli(&bin, &sc, &out)) as Box<dyn FnMut()>
        })
        .collect();
    let mut refs: Vec<&mut dyn FnMut()> = runs.iter_mut().map(|p| &mut **p as _).collect();
    let (t, cpu) = medians(reps, &mut refs);
    for (i, (name, bin)) in bins.iter().enumerate() {
        println!(
            "CLI {name:6} quadsim sim, end to end   {:8.1} ms     {:8.1} ms   {}  ({})",
            ms(t[i]),
            cpu[i],
            rt(t[i]),
            bin.display()
        );
    }

    if sweep {
        println!("sweep: chunk size, zstd level, compressor thread -> (c), (e) medians, size");
        let mut configs = Vec::new();
        for chunk_size in [256 << 10, 1 << 20, 4 << 20, 16 << 20] {
            for level in [-3, -1, 1, 3] {
                for compress_aside in [false, true] {
                    configs.push(RecordOptions {
                        chunk_size,
                        level: Some(level),
                        compress_aside,
                    });
                }
            }
        }
        let mut parts: Vec<Box<dyn FnMut()>> = Vec::new();
        for (i, &o) in configs.iter().enumerate() {
            let (enc, config, sc) = (&enc, &config, &sc);
            let path = file(&format!("s{i}.mcap"));
            let path2 = path.clone();
            parts.push(Box::new(move || {
                record_encoded(enc, &path, o, config);
            }));
            parts.push(Box::new(move || {
                fly_and_record(config, sc, &path2, o);
            }));
        }
        let mut refs: Vec<&mut dyn FnMut()> = parts.iter_mut().map(|p| &mut **p as _).collect();
        let (t, cpu) = medians(reps, &mut refs);
        drop(refs);
        drop(parts);
        for (i, o) in configs.iter().enumerate() {
            println!(
                "  chunk {:5} KiB level {:3} aside {:5}: (c) {:6.1} ms (CPU {:5.1})  (e) {:6.1} ms (CPU {:5.1})  {:5.1} MB",
                o.chunk_size >> 10,
                o.level.unwrap_or(0),
                o.compress_aside,
                ms(t[2 * i]),
                cpu[2 * i],
                ms(t[2 * i + 1]),
                cpu[2 * i + 1],
                size(&format!("s{i}.mcap"))
            );
        }
    }
    std::fs::remove_dir_all(&dir).unwrap();
}
