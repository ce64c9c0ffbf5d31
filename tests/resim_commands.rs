//! `quadsim resim` of a `sim` recording takes its inputs from the recorded /quad/cmd messages,
//! each at the tick it took effect (its log time), and checks them against the recording's
//! scenario. A real offline recording is copied record by record with one command changed (its
//! CDR decoded and re-encoded with quadsim's own message type); resim must name that command
//! and its tick, and the first state tick it changes. The unchanged copy stays bit-identical.

#![allow(clippy::unwrap_used)] // a test (or bench) helper may unwrap

use std::io::Cursor;
use std::process::Command as Process;

use mcap::records::{MessageHeader, Record};
use quadsim::config::Config;
use quadsim::logtools::resim::{resim, ResimReport};
use quadsim::ros::msgs::{self, from_cdr, to_cdr};
use quadsim::runtime::offline;
use quadsim::scenario::Scenario;

/// The third command's `t` (400.5 ms) is between ticks: it takes effect at tick 401, which is
/// its log time; its header stamp keeps the scenario's `t`.
const SCENARIO: &str = "duration: 1.0\n\
initial_state: {position: [0, 0, 2]}\n\
commands:\n\
  - {t: 0.0, mode: rates, u: [9.81, 0, 0, 0]}\n\
  - {t: 0.2, mode: rates, u: [10.5, 0.3, -0.2, 0.5]}\n\
  - {t: 0.4005, mode: rates, u: [9.0, 0, 0.1, 0]}\n\
  - {t: 0.7, mode: mixer, u: [9.81, 0, 0, 0]}\n";

const THIRD_TICK: u64 = 401;

fn sim_recording() -> Vec<u8> {
    let scenario = Scenario::from_yaml(SCENARIO).unwrap();
    let out = Some(Cursor::new(Vec::new()));
    let config = Config::default();
    let names = offline::SimNames::default_for(&config);
    let (_, out) = offline::run(&config, &scenario, SCENARIO, &names, out, |_, _| {}).unwrap();
    out.unwrap().into_inner()
}

/// A copy of the MCAP `bytes` (header, schemas, channels, metadata, attachments, messages, in
/// file order) with the `nth` command (from 1) decoded, passed to `change` with its log time,
/// and re-encoded.
fn with_command_changed(
    bytes: &[u8],
    nth: usize,
    change: impl FnOnce(&mut u64, &mut msgs::Command),
) -> Vec<u8> {
    let mut change = Some(change);
    let mut w: Option<mcap::Writer<Cursor<Vec<u8>>>> = None;
    let (mut schemas, mut channels) = (Vec::new(), Vec::new());
    let mut cmd_channel = None;
    let mut seen = 0;
    for r in quadsim::record::records(bytes) {
        let r = r.unwrap();
        if let Record::Header(h) = &r {
            let opts = mcap::WriteOptions::new()
                .profile(h.profile.clone())
                .library(h.library.clone());
            w = Some(opts.create(Cursor::new(Vec::new())).unwrap());
            continue;
        }
        let w = w.as_mut().expect("the header comes first");
        match r {
            Record::Schema { header, data } => {
                let id = w.add_schema(&header.name, &header.encoding, &data).unwrap();
                schemas.push((header.id, id));
            }
            Record::Channel(c) => {
                let schema = schemas.iter().find(|s| s.0 == c.schema_id).unwrap().1;
                let id = w
                    .add_channel(schema, &c.topic, &c.message_encoding, &c.metadata)
                    .unwrap();
                channels.push((c.id, id));
                if c.topic == "/quad/cmd" {
                    cmd_channel = Some(c.id);
                }
            }
            Record::Message { header, data } => {
                let is_cmd = Some(header.channel_id) == cmd_channel;
                let mut header = MessageHeader {
                    channel_id: channels
                        .iter()
                        .find(|c| c.0 == header.channel_id)
                        .unwrap()
                        .1,
                    ..header
                };
                let mut data = data.into_owned();
                if is_cmd {
                    seen += 1;
                    if seen == nth {
                        let mut c: msgs::Command = from_cdr(&data).unwrap();
                        (change.take().unwrap())(&mut header.log_time, &mut c);
                        to_cdr(&c, &mut data);
                    }
                }
                w.write_to_known_channel(&header, &data).unwrap();
            }
            Record::Metadata(m) => w.write_metadata(&m).unwrap(),
            Record::Attachment { header, data, .. } => w
                .attach(&mcap::Attachment {
                    log_time: header.log_time,
                    create_time: header.create_time,
                    name: header.name,
                    media_type: header.media_type,
                    data,
                })
                .unwrap(),
            Record::DataEnd(_) => break,
            _ => {}
        }
    }
    assert!(seen >= nth, "the recording has {seen} commands, not {nth}");
    let mut w = w.unwrap();
    w.finish().unwrap();
    w.into_inner().into_inner()
}

/// `quadsim resim` on `bytes`: (exit code, stdout).
fn resim_cli(name: &str, bytes: &[u8]) -> (i32, String) {
    let dir = std::env::temp_dir().join(format!("quadsim-resim-commands-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(name);
    std::fs::write(&path, bytes).unwrap();
    let out = Process::new(env!("CARGO_BIN_EXE_quadsim"))
        .arg("resim")
        .arg(&path)
        .output()
        .unwrap();
    let _ = std::fs::remove_file(&path);
    let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
    let stderr = String::from_utf8_lossy(&out.stderr);
    (out.status.code().unwrap(), format!("{stdout}{stderr}"))
}

fn report(bytes: &[u8]) -> ResimReport {
    resim(bytes).unwrap()
}

#[test]
fn an_unaltered_sim_recording_and_its_copy_are_bit_identical() {
    let bytes = sim_recording();
    // The copy re-encodes the third command unchanged: the copying itself changes nothing.
    let copy = with_command_changed(&bytes, 3, |_, _| {});
    for (name, b) in [("original.mcap", &bytes), ("copy.mcap", &copy)] {
        let r = report(b);
        assert_eq!(
            (r.ticks, r.messages, r.commands),
            (1000, 4 * 1001, 4),
            "{name}"
        );
        assert_eq!((r.command_divergence, r.divergence), (None, None), "{name}");
        let (code, out) = resim_cli(name, b);
        assert_eq!(code, 0, "{out}");
        assert!(out.contains("resim: bit-identical: 1000 ticks"), "{out}");
    }
}

#[test]
fn a_changed_command_is_reported_at_its_tick_and_drives_the_resimulation() {
    let altered = with_command_changed(&sim_recording(), 3, |_, c| c.u[0] += 0.5);
    let r = report(&altered);
    let c = r
        .command_divergence
        .expect("the command differs from the scenario's");
    assert_eq!(
        (c.tick, c.number, c.topic.as_str()),
        (THIRD_TICK, 3, "/quad/cmd")
    );
    assert_eq!(
        (c.field.as_str(), c.recorded.as_str(), c.scenario.as_str()),
        ("u[0]", "9.5", "9.0")
    );
    // The re-simulation flew the recorded 9.5, the recording's states the scenario's 9.0: they
    // part at the first state the command changes, the one after the tick it took effect at.
    let d = r.divergence.expect("the states differ");
    assert_eq!(d.tick, THIRD_TICK + 1, "{d:?}");
    assert_eq!(
        r.messages,
        4 * (THIRD_TICK + 1),
        "every state before it identical"
    );

    let (code, out) = resim_cli("altered.mcap", &altered);
    assert_eq!(code, 1, "{out}");
    assert!(!out.contains("bit-identical"), "{out}");
    assert!(
        out.contains(
            "resim: DIVERGED from the scenario at tick 401 on /quad/cmd command 3 field u[0]: \
             recorded 9.5 vs scenario 9.0"
        ),
        "{out}"
    );
    assert!(
        out.contains("resim: DIVERGED at tick 402 on /quad/"),
        "{out}"
    );
}

#[test]
fn the_tick_of_a_command_is_its_log_time_not_its_header_stamp() {
    let bytes = sim_recording();
    // A header stamp moved by 2 ms: the scenario disagrees, the states do not (the command still
    // took effect at the tick of its log time).
    let stamped = with_command_changed(&bytes, 3, |_, c| {
        c.header.stamp = msgs::Time::from(quadsim::time::Stamp::from_nanos(402_500_000));
    });
    let r = report(&stamped);
    let c = r
        .command_divergence
        .expect("the stamp differs from the scenario's t");
    assert_eq!(
        (
            c.tick,
            c.field.as_str(),
            c.recorded.as_str(),
            c.scenario.as_str()
        ),
        (THIRD_TICK, "header.stamp", "402500000", "400500000")
    );
    assert_eq!(r.divergence, None, "the stamp is no input");
    let (code, out) = resim_cli("stamped.mcap", &stamped);
    assert_eq!(code, 1, "{out}");
    assert!(out.contains("the states match the re-simulation"), "{out}");

    // The log time moved one tick later: the command took effect a tick late.
    let late = with_command_changed(&bytes, 3, |t, _| *t += 1_000_000);
    let r = report(&late);
    let c = r
        .command_divergence
        .expect("the tick differs from the scenario's");
    assert_eq!(
        (c.tick, c.field.as_str()),
        (THIRD_TICK, "log_time"),
        "{c:?}"
    );
    assert_eq!(c.recorded, "402000000 ns (tick 402)");
    assert_eq!(c.scenario, "401000000 ns (tick 401)");
    let d = r.divergence.expect("applied a tick late");
    assert_eq!(d.tick, THIRD_TICK + 1, "{d:?}");
}
