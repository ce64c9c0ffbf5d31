//! The recordings of `tests/data/golden`, written by the session code before the tick engine,
//! are what the current code writes for the same inputs: `quadsim sim` of the same scenario
//! writes the same messages (channel, log time, publish time, sequence, CDR bytes, in order),
//! and `quadsim resim` re-simulates the recorded node sessions bit for bit.

#![allow(clippy::unwrap_used)] // a test (or bench) helper may unwrap

use std::path::{Path, PathBuf};
use std::process::Command;

fn golden(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/golden")
        .join(name)
}

/// (topic, log time, publish time, sequence, data) of every message, in file order.
type Row = (String, u64, u64, u32, Vec<u8>);

fn messages(path: &Path) -> Vec<Row> {
    let bytes = std::fs::read(path).unwrap();
    mcap::MessageStream::new(&bytes)
        .unwrap()
        .map(|m| {
            let m = m.unwrap();
            (
                m.channel.topic.clone(),
                m.log_time,
                m.publish_time,
                m.sequence,
                m.data.into_owned(),
            )
        })
        .collect()
}

fn quadsim(args: &[&str]) -> (bool, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_quadsim"))
        .args(args)
        .output()
        .unwrap();
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    (out.status.success(), text)
}

#[test]
fn sim_writes_the_messages_the_old_code_wrote() {
    let dir = std::env::temp_dir().join(format!("quadsim-golden-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let out = dir.join("sim.mcap");
    let scenario = golden("scenario.yaml");
    let (ok, text) = quadsim(&[
        "sim",
        scenario.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
    ]);
    assert!(ok, "{text}");
    let (new, old) = (messages(&out), messages(&golden("sim.mcap")));
    std::fs::remove_dir_all(&dir).unwrap();
    assert_eq!(new.len(), old.len(), "message count");
    for (i, (n, o)) in new.iter().zip(&old).enumerate() {
        assert!(
            n == o,
            "message {i} differs: new ({}, log {}, publish {}, seq {}, {} bytes), old ({}, log {}, publish {}, seq {}, {} bytes)",
            n.0, n.1, n.2, n.3, n.4.len(), o.0, o.1, o.2, o.3, o.4.len()
        );
    }
}

#[test]
fn node_sessions_recorded_by_the_old_code_resimulate_bit_for_bit() {
    for (name, ticks, commands) in [
        ("node_realtime.mcap", "478 ticks", "149 commands"),
        ("node_lockstep.mcap", "360 ticks", "6 commands"),
    ] {
        let (ok, text) = quadsim(&["resim", golden(name).to_str().unwrap()]);
        assert!(ok, "{name}: {text}");
        assert!(text.contains("bit-identical"), "{name}: {text}");
        assert!(
            text.contains(ticks) && text.contains(commands),
            "{name}: {text}"
        );
    }
}
