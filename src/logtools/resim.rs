//! `quadsim resim FILE`: re-runs the simulation a recording came from (its recorded config,
//! initial state, seed, and the commands at the ticks they took effect; resets at their ticks)
//! and compares the state streams message by message. Same code, same inputs: the CDR bytes must
//! be identical; the first difference is reported by tick, field and both values.

use std::collections::{BTreeMap, BTreeSet};
use std::io::Cursor;

use mcap::records::Record;

use crate::config::Config;
use crate::record::RecordError;
use crate::ros::convert::StateMessages;
use crate::ros::msgs::{self, from_cdr, to_cdr, Imu, Odometry, PoseStamped, TwistStamped};
use crate::ros::topics::Topics;
use crate::runtime::link::{link, Request};
use crate::runtime::offline;
use crate::runtime::session::Session;
use crate::scenario::Scenario;
use crate::time::SimTime;

#[derive(Debug, thiserror::Error)]
pub enum ResimError {
    #[error("not a quadsim recording: {0}")]
    NotQuadsim(String),
    #[error("the recorded config does not load: {0}")]
    Config(String),
    #[error("{0}")]
    Record(#[from] RecordError),
}

/// The first place where the re-simulation differs from the recording.
#[derive(Clone, Debug, PartialEq)]
pub struct Divergence {
    pub tick: u64,
    pub topic: String,
    pub field: String,
    pub recorded: String,
    pub resimulated: String,
}

/// The result of a re-simulation.
#[derive(Clone, Debug, PartialEq)]
pub struct ResimReport {
    pub mode: String,
    pub ticks: u64,
    pub messages: u64,
    pub divergence: Option<Divergence>,
}

/// (topic index, log_time, data) of the four state topics, in file order.
type Stream = Vec<(usize, u64, Vec<u8>)>;

struct Recording {
    meta: BTreeMap<String, String>,
    stats: BTreeMap<String, String>,
    state: Stream,
    /// (log_time, data) of /…/cmd.
    commands: Vec<(u64, Vec<u8>)>,
}

fn read(bytes: &[u8], topics: &Topics) -> Result<Recording, ResimError> {
    let names = [&topics.pose, &topics.twist, &topics.odom, &topics.imu];
    let mut channels: BTreeMap<u16, Option<usize>> = BTreeMap::new();
    let mut cmd_channel = None;
    let mut rec = Recording {
        meta: BTreeMap::new(),
        stats: BTreeMap::new(),
        state: Vec::new(),
        commands: Vec::new(),
    };
    let mut damage = None;
    for r in crate::record::records(bytes) {
        match r {
            Ok(Record::Channel(c)) => {
                if c.topic == topics.cmd {
                    cmd_channel = Some(c.id);
                }
                channels.insert(c.id, names.iter().position(|n| **n == c.topic));
            }
            Ok(Record::Message { header, data }) => {
                if Some(header.channel_id) == cmd_channel {
                    rec.commands.push((header.log_time, data.into_owned()));
                } else if let Some(Some(i)) = channels.get(&header.channel_id) {
                    rec.state.push((*i, header.log_time, data.into_owned()));
                }
            }
            Ok(Record::Metadata(m)) if m.name == "quadsim" => rec.meta = m.metadata,
            Ok(Record::Metadata(m)) if m.name == "quadsim.stats" => rec.stats = m.metadata,
            Ok(Record::DataEnd(_)) => break,
            // A damaged tail ends the recording there, as for a file cut short.
            Err(e) => {
                damage = Some(e);
                break;
            }
            Ok(_) => {}
        }
    }
    if rec.meta.is_empty() {
        return Err(ResimError::NotQuadsim(match damage {
            None => "no `quadsim` metadata record".into(),
            Some(e) => format!("no `quadsim` metadata record before the damage ({e})"),
        }));
    }
    Ok(rec)
}

fn meta<'a>(rec: &'a Recording, key: &str) -> Result<&'a str, ResimError> {
    rec.meta
        .get(key)
        .map(String::as_str)
        .ok_or_else(|| ResimError::NotQuadsim(format!("metadata `quadsim` lacks `{key}`")))
}

/// The flattened numeric fields of a state message, for naming a divergence.
fn fields(topic: usize, data: &[u8]) -> Vec<(String, f64)> {
    fn push(out: &mut Vec<(String, f64)>, name: &str, xs: &[f64]) {
        for (i, x) in xs.iter().enumerate() {
            out.push((format!("{name}[{i}]"), *x));
        }
    }
    let mut out = Vec::new();
    let stamp = |h: &msgs::Header| h.stamp.nanos() as f64;
    match topic {
        0 => {
            if let Ok(m) = from_cdr::<PoseStamped>(data) {
                let (p, q) = (m.pose.position, m.pose.orientation);
                push(&mut out, "header.stamp", &[stamp(&m.header)]);
                push(&mut out, "pose.position", &[p.x, p.y, p.z]);
                push(&mut out, "pose.orientation", &[q.x, q.y, q.z, q.w]);
            }
        }
        1 => {
            if let Ok(m) = from_cdr::<TwistStamped>(data) {
                let (l, a) = (m.twist.linear, m.twist.angular);
                push(&mut out, "header.stamp", &[stamp(&m.header)]);
                push(&mut out, "twist.linear", &[l.x, l.y, l.z]);
                push(&mut out, "twist.angular", &[a.x, a.y, a.z]);
            }
        }
        2 => {
            if let Ok(m) = from_cdr::<Odometry>(data) {
                let (p, q) = (m.pose.pose.position, m.pose.pose.orientation);
                let (l, a) = (m.twist.twist.linear, m.twist.twist.angular);
                push(&mut out, "header.stamp", &[stamp(&m.header)]);
                push(&mut out, "pose.pose.position", &[p.x, p.y, p.z]);
                push(&mut out, "pose.pose.orientation", &[q.x, q.y, q.z, q.w]);
                push(&mut out, "twist.twist.linear", &[l.x, l.y, l.z]);
                push(&mut out, "twist.twist.angular", &[a.x, a.y, a.z]);
            }
        }
        _ => {
            if let Ok(m) = from_cdr::<Imu>(data) {
                let (q, w, a) = (m.orientation, m.angular_velocity, m.linear_acceleration);
                push(&mut out, "header.stamp", &[stamp(&m.header)]);
                push(&mut out, "orientation", &[q.x, q.y, q.z, q.w]);
                push(&mut out, "angular_velocity", &[w.x, w.y, w.z]);
                push(&mut out, "linear_acceleration", &[a.x, a.y, a.z]);
            }
        }
    }
    out
}

fn compare(
    recorded: &Stream,
    resim: &Stream,
    topics: &Topics,
    tick_of: impl Fn(u64) -> u64,
) -> (u64, Option<Divergence>) {
    let names = [&topics.pose, &topics.twist, &topics.odom, &topics.imu];
    let mut compared = 0;
    for (a, b) in recorded.iter().zip(resim) {
        if a == b {
            compared += 1;
            continue;
        }
        let tick = tick_of(a.1.min(b.1));
        let (fa, fb) = (fields(a.0, &a.2), fields(b.0, &b.2));
        let (field, ra, rb) = fa
            .iter()
            .zip(&fb)
            .find(|(x, y)| x.1.to_bits() != y.1.to_bits())
            .map(|(x, y)| (x.0.clone(), format!("{:?}", x.1), format!("{:?}", y.1)))
            .unwrap_or_else(|| {
                (
                    "(message bytes)".into(),
                    format!("{} bytes", a.2.len()),
                    format!("{} bytes", b.2.len()),
                )
            });
        return (
            compared,
            Some(Divergence {
                tick,
                topic: names[a.0].clone(),
                field,
                recorded: ra,
                resimulated: rb,
            }),
        );
    }
    if recorded.len() > resim.len() {
        let a = &recorded[resim.len()];
        return (
            compared,
            Some(Divergence {
                tick: tick_of(a.1),
                topic: names[a.0].clone(),
                field: "(message)".into(),
                recorded: "present".into(),
                resimulated: "missing".into(),
            }),
        );
    }
    (compared, None)
}

fn cdr<T: serde::Serialize>(m: &T) -> Vec<u8> {
    let mut buf = Vec::new();
    to_cdr(m, &mut buf);
    buf
}

fn state_stream(t: u64, m: &StateMessages, out: &mut Stream) {
    out.push((0, t, cdr(&m.pose)));
    out.push((1, t, cdr(&m.twist)));
    out.push((2, t, cdr(&m.odom)));
    out.push((3, t, cdr(&m.imu)));
}

/// Re-simulates the recording in `bytes` and compares.
pub fn resim(bytes: &[u8]) -> Result<ResimReport, ResimError> {
    // Topic names: from the node name in the metadata (`/<ns>/<name>`), else the default.
    let first = read(bytes, &Topics::default())?;
    let ns = first
        .meta
        .get("node")
        .and_then(|n| n.rsplit_once('/').map(|(ns, _)| ns.to_string()))
        .unwrap_or_else(|| crate::ros::topics::DEFAULT_NAMESPACE.to_string());
    let topics = Topics::new(&ns);
    let rec = if ns.trim_matches('/') == crate::ros::topics::DEFAULT_NAMESPACE {
        first
    } else {
        read(bytes, &topics)?
    };
    let config =
        Config::from_yaml(meta(&rec, "config")?).map_err(|e| ResimError::Config(e.to_string()))?;
    let period = config.period_ns();
    let mode = meta(&rec, "mode")?.to_string();
    let offset: u64 = match rec.meta.get("stamp_offset_ns") {
        None => 0,
        Some(s) => s.parse().map_err(|_| {
            ResimError::NotQuadsim(format!(
                "metadata `quadsim` has stamp_offset_ns = {s:?}, not a number of nanoseconds"
            ))
        })?,
    };
    let tick_of = |t: u64| t.saturating_sub(offset) / period;
    let last_tick = rec.state.iter().map(|s| tick_of(s.1)).max().unwrap_or(0);
    // The comparison is positional, four state messages a tick from tick 0, so it never needs
    // more ticks than the recording has messages for, however far a (corrupted) log time
    // points: re-simulate that many, not `last_tick`.
    // (offset + end_tick · period is at most the last log time: every stamp below fits.)
    let end_tick = last_tick.min((rec.state.len() as u64).div_ceil(4));

    let mut resimulated: Stream = Vec::new();
    if mode == "sim" {
        let text = meta(&rec, "scenario")?;
        let mut scenario =
            Scenario::from_yaml(text).map_err(|e| ResimError::Config(e.to_string()))?;
        scenario.duration = scenario.duration.min(SimTime::from_tick(end_tick, period));
        let (_, out) = offline::run(
            &config,
            &scenario,
            text,
            Some(Cursor::new(Vec::new())),
            |_, _| {},
        )?;
        let again = read(&out.expect("recorded").into_inner(), &topics)?;
        resimulated = again.state;
    } else {
        let (loop_end, dds_end) = link(16, rec.commands.len().max(1));
        let mut session = Session::new(&config, loop_end, None, offset, String::new());
        state_stream(offset, session.state_messages(), &mut resimulated);
        let resets: BTreeSet<u64> = match rec.stats.get("reset_ticks").map(String::as_str) {
            None | Some("") => BTreeSet::new(),
            Some(s) => s
                .split(',')
                .map(|t| t.parse())
                .collect::<Result<_, _>>()
                .map_err(|_| {
                    ResimError::NotQuadsim(format!(
                        "metadata `quadsim.stats` has reset_ticks = {s:?}, not ticks separated \
                         by commas"
                    ))
                })?,
        };
        let mut cmds = rec.commands.iter().peekable();
        // A session that stops on a non-finite state (`on_non_finite: stop`) ends there.
        while session.tick() < end_tick && session.halted_at.is_none() {
            let k = session.tick();
            if resets.contains(&k) {
                let _ = dds_end.requests.send(Request::Reset { token: 0 });
                session.handle_requests();
            }
            while let Some((_, data)) = cmds.next_if(|(t, _)| tick_of(*t) <= k) {
                if let Ok(c) = from_cdr::<msgs::Command>(data) {
                    dds_end.commands.push(c);
                }
            }
            session.step(None, false);
            state_stream(
                offset + session.tick() * period,
                session.state_messages(),
                &mut resimulated,
            );
            while dds_end.outgoing.pop().is_some() {}
        }
    }
    let (messages, divergence) = compare(&rec.state, &resimulated, &topics, tick_of);
    Ok(ResimReport {
        mode,
        ticks: last_tick,
        messages,
        divergence,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn offline_recording() -> Vec<u8> {
        let config = Config::default();
        let text = "duration: 2.0\ninitial_state: {position: [0, 0, 2]}\ncommands:\n\
                    - {t: 0.0, mode: rates, u: [9.81, 0, 0, 0]}\n\
                    - {t: 0.5, mode: rates, u: [10.5, 0.3, -0.2, 0.5]}\n";
        let scenario = Scenario::from_yaml(text).unwrap();
        let (_, out) = offline::run(
            &config,
            &scenario,
            text,
            Some(Cursor::new(Vec::new())),
            |_, _| {},
        )
        .unwrap();
        out.unwrap().into_inner()
    }

    #[test]
    fn an_offline_run_resimulates_bit_for_bit() {
        let r = resim(&offline_recording()).unwrap();
        assert_eq!(r.mode, "sim");
        assert_eq!(r.ticks, 2000);
        assert_eq!(r.messages, 4 * 2001);
        assert_eq!(r.divergence, None);
    }

    /// A `run` recording: `quadsim` metadata (default config) with `extra`, poses at `times`.
    fn run_recording(times: &[u64], extra: &[(&str, &str)], stats: &[(&str, &str)]) -> Vec<u8> {
        use crate::record::Recorder;
        use crate::ros::{qos::Qos, schema};
        let map = |kv: &[(&str, &str)]| {
            kv.iter()
                .map(|(k, v)| (k.to_string(), v.to_string()))
                .collect()
        };
        let yaml = Config::default().to_yaml();
        let mut meta = vec![("mode", "run"), ("config", yaml.as_str())];
        meta.extend_from_slice(extra);
        let mut rec = Recorder::new(Cursor::new(Vec::new())).unwrap();
        let ch = rec
            .add_topic("/quad/pose", &schema::POSE_STAMPED, &Qos::STATE)
            .unwrap();
        rec.metadata("quadsim", map(&meta)).unwrap();
        for &t in times {
            rec.write(ch, SimTime::from_nanos(t), &PoseStamped::default())
                .unwrap();
        }
        rec.metadata("quadsim.stats", map(stats)).unwrap();
        rec.finish().unwrap().0.into_inner()
    }

    #[test]
    fn a_log_time_far_ahead_does_not_resimulate_up_to_it() {
        // Two poses, the second stamped 10⁶ s in: `last_tick` is 10⁹. Re-simulating up to it
        // took hours and gigabytes; the positional comparison needs one tick.
        let bytes = run_recording(&[0, 1_000_000_000_000_000], &[], &[]);
        let r = resim(&bytes).unwrap();
        assert_eq!((r.mode.as_str(), r.ticks), ("run", 1_000_000_000));
        let d = r.divergence.expect("the recording is no real run");
        assert_eq!(d.topic, "/quad/pose");
    }

    #[test]
    fn a_session_that_stops_on_a_non_finite_state_ends_the_resim_there() {
        // Drag on a 1e-300 kg vehicle overflows on the first step; with `on_non_finite: stop`
        // the session never advances, so resim must not wait for it to reach the last tick.
        let config = Config::from_yaml(
            "quadsim:\n  ros__parameters:\n    airframe: {mass: 1.0e-300}\n    \
             on_non_finite: stop\n    initial_state: {velocity: [1, 0, 0]}\n",
        )
        .unwrap()
        .to_yaml();
        let times: Vec<u64> = (0..=10).map(|k| k * 1_000_000).collect();
        let bytes = run_recording(&times, &[("config", config.as_str())], &[]);
        let r = resim(&bytes).unwrap();
        assert_eq!(r.ticks, 10);
        assert!(
            r.divergence.is_some(),
            "a recording past the stop cannot match"
        );
    }

    #[test]
    fn malformed_session_metadata_is_named() {
        let bytes = run_recording(&[0], &[("stamp_offset_ns", "-1")], &[]);
        let e = resim(&bytes).unwrap_err().to_string();
        assert!(e.contains("stamp_offset_ns = \"-1\""), "{e}");
        let bytes = run_recording(&[0], &[], &[("reset_ticks", "3,x")]);
        let e = resim(&bytes).unwrap_err().to_string();
        assert!(e.contains("reset_ticks = \"3,x\""), "{e}");
        let bytes = run_recording(&[0, 1_000_000], &[], &[("reset_ticks", "")]);
        assert!(resim(&bytes).is_ok());
    }

    #[test]
    fn an_altered_recording_is_caught_at_the_right_tick() {
        let bytes = offline_recording();
        let original = read(&bytes, &Topics::default()).unwrap().state;
        // One pose changed at tick 1234, by one part in 10¹².
        let mut altered = original.clone();
        let at = altered
            .iter()
            .position(|s| s.0 == 0 && s.1 == 1_234_000_000)
            .unwrap();
        let mut pose: PoseStamped = from_cdr(&altered[at].2).unwrap();
        let was = pose.pose.position.z;
        pose.pose.position.z *= 1.0 + 1e-12;
        altered[at].2 = cdr(&pose);
        let (n, d) = compare(&altered, &original, &Topics::default(), |t| t / 1_000_000);
        let d = d.expect("caught");
        assert_eq!(d.tick, 1234);
        assert_eq!(d.topic, "/quad/pose");
        assert_eq!(d.field, "pose.position[2]");
        assert_eq!(d.resimulated, format!("{was:?}"));
        assert_eq!(n, at as u64);
    }
}
