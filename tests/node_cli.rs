//! `quadsim run` end to end without a peer: fast and lockstep clocks, `--duration`, recording,
//! and the errors a user meets first. Opens DDS participants, so it refuses to run outside a
//! private network namespace (`tests/isolated`) unless QUADSIM_ALLOW_HOST_DDS=1.

#![allow(clippy::unwrap_used)] // a test (or bench) helper may unwrap

use std::path::PathBuf;
use std::process::{Command, Output};

fn quadsim() -> Command {
    let isolated = std::env::var("QUADSIM_DDS_ISOLATED").as_deref() == Ok("1");
    let allowed = std::env::var("QUADSIM_ALLOW_HOST_DDS").as_deref() == Ok("1");
    assert!(
        isolated || allowed,
        "REFUSING to open DDS participants on the host network: run this test through \
         `tests/isolated cargo test` (or set QUADSIM_ALLOW_HOST_DDS=1 to opt in)"
    );
    let mut c = Command::new(env!("CARGO_BIN_EXE_quadsim"));
    // Each test its own domain, so parallel tests never see each other.
    c.env("ROS_DOMAIN_ID", (100 + std::process::id() % 50).to_string());
    c
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("quadsim-node-cli-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d.join(name)
}

fn text(o: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

fn message_counts(path: &PathBuf) -> Vec<(String, u64)> {
    let bytes = std::fs::read(path).unwrap();
    let summary = mcap::Summary::read(&bytes)
        .unwrap()
        .expect("a finalized MCAP");
    let stats = summary.stats.expect("statistics");
    let mut v: Vec<(String, u64)> = summary
        .channels
        .values()
        .map(|c| {
            (
                c.topic.clone(),
                *stats.channel_message_counts.get(&c.id).unwrap_or(&0),
            )
        })
        .collect();
    v.sort();
    v
}

#[test]
fn fast_clock_runs_exactly_the_duration_and_records_every_tick() {
    let rec = tmp("fast.mcap");
    let o = quadsim()
        .args(["run", "--duration", "2", "--output"])
        .arg(&rec)
        .args([
            "--ros-args",
            "-p",
            "clock:=fast",
            "-p",
            "publish.tf_rate_hz:=50",
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o));
    assert!(text(&o).contains("quadsim run: 2000 ticks"), "{}", text(&o));
    let counts = message_counts(&rec);
    let get = |t: &str| counts.iter().find(|(n, _)| n == t).map(|c| c.1);
    // Tick 0 plus 2000 steps; /clock every tick, /tf at 50 Hz, /diagnostics at 1 Hz.
    assert_eq!(get("/quad/pose"), Some(2001), "{counts:?}");
    assert_eq!(get("/quad/imu"), Some(2001));
    assert_eq!(get("/clock"), Some(2001));
    assert_eq!(get("/tf"), Some(101));
    assert_eq!(get("/diagnostics"), Some(2));
}

#[test]
fn namespace_and_node_name_move_the_topics() {
    let rec = tmp("ns.mcap");
    let o = quadsim()
        .args(["run", "--duration", "0.2", "--output"])
        .arg(&rec)
        .args([
            "--ros-args",
            "-r",
            "__ns:=/drone1",
            "-r",
            "__node:=sim",
            "-p",
            "clock:=fast",
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o));
    assert!(text(&o).contains("node /drone1/sim up"), "{}", text(&o));
    let topics: Vec<String> = message_counts(&rec).into_iter().map(|c| c.0).collect();
    assert!(topics.contains(&"/drone1/pose".to_string()), "{topics:?}");
    assert!(
        !topics.iter().any(|t| t.starts_with("/quad/")),
        "{topics:?}"
    );
}

#[test]
fn an_unwritable_recording_path_fails_before_dds_naming_the_path() {
    let o = quadsim()
        .args(["run", "--duration", "1", "--output", "/proc/quadsim/x.mcap"])
        .output()
        .unwrap();
    assert!(!o.status.success());
    let t = text(&o);
    assert!(t.contains("cannot record to /proc/quadsim/x.mcap"), "{t}");
    assert!(
        !t.contains("up on domain"),
        "DDS started before the check: {t}"
    );
}

#[test]
fn bad_parameters_and_arguments_name_the_key() {
    let o = quadsim()
        .args([
            "run",
            "--no-record",
            "--ros-args",
            "-p",
            "airframe.mass:=-1",
        ])
        .output()
        .unwrap();
    assert!(!o.status.success());
    assert!(
        text(&o).contains("quadsim.ros__parameters.airframe.mass: must be > 0"),
        "{}",
        text(&o)
    );
    let o = quadsim()
        .args([
            "run",
            "--no-record",
            "--ros-args",
            "-r",
            "/quad/pose:=/x//y",
        ])
        .output()
        .unwrap();
    assert!(!o.status.success());
    assert!(
        text(&o).contains("remap rule `/quad/pose:=/x//y`: `/x//y` has an empty token"),
        "{}",
        text(&o)
    );
    let o = quadsim()
        .args(["run", "--no-record"])
        .env("ROS_DOMAIN_ID", "999")
        .output()
        .unwrap();
    assert!(!o.status.success());
    assert!(
        text(&o).contains("ROS_DOMAIN_ID must be 0..=232"),
        "{}",
        text(&o)
    );
}

#[test]
fn a_fleet_records_each_vehicle_under_its_name_in_one_node() {
    let rec = tmp("fleet.mcap");
    let o = quadsim()
        .args(["run", "--duration", "0.5", "--output"])
        .arg(&rec)
        .args(["--ros-args", "-p", "clock:=fast", "-p", "fleet.count:=3"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o));
    assert!(text(&o).contains("node /quadsim up"), "{}", text(&o));
    let counts = message_counts(&rec);
    let get = |t: &str| counts.iter().find(|(n, _)| n == t).map(|c| c.1);
    for v in ["quad0", "quad1", "quad2"] {
        for t in ["pose", "twist", "odom", "imu"] {
            assert_eq!(get(&format!("/{v}/{t}")), Some(501), "/{v}/{t}: {counts:?}");
        }
        assert_eq!(get(&format!("/{v}/cmd")), Some(0), "{counts:?}");
    }
    // One node: one /clock, one /tf (a transform per vehicle), one /diagnostics.
    assert_eq!(get("/clock"), Some(501));
    assert!(
        !counts.iter().any(|(t, _)| t.starts_with("/quad/")),
        "{counts:?}"
    );
}

#[test]
fn bad_fleets_fail_before_dds_naming_the_key() {
    for (params, want) in [
        (
            &["fleet.count:=0"][..],
            "fleet.count: must be 1..=128 (got 0)",
        ),
        (
            &["fleet.names:=[a, b, a]"][..],
            "fleet.names[2]: duplicates names[0]",
        ),
        (
            &["fleet.names:=[a, 9b]"][..],
            "fleet.names[1]: must be a ROS name",
        ),
        (
            &["fleet.count:=3", "fleet.names:=[a, b]"][..],
            "fleet.count: must equal the number of fleet.names",
        ),
        (
            &[
                "fleet.count:=2",
                "fleet.vehicles:={quad5: {airframe: {mass: 1.0}}}",
            ][..],
            "fleet.vehicles.quad5: no vehicle is named",
        ),
        (
            &["fleet.count:=2", "fleet.spacing:=0.0"][..],
            "fleet.spacing: must be > 0",
        ),
    ] {
        let mut c = quadsim();
        c.args(["run", "--no-record", "--ros-args"]);
        for p in params {
            c.args(["-p", p]);
        }
        let o = c.output().unwrap();
        let t = text(&o);
        assert!(!o.status.success(), "{params:?}: {t}");
        assert!(t.contains(want), "{params:?}: {t}");
        assert!(
            !t.contains("up on domain"),
            "DDS started before the check: {t}"
        );
    }
}

#[test]
fn state_topics_can_be_decimated_per_topic_while_physics_keeps_the_tick() {
    let rec = tmp("decimated.mcap");
    let o = quadsim()
        .args(["run", "--duration", "2", "--output"])
        .arg(&rec)
        .args([
            "--ros-args",
            "-p",
            "clock:=fast",
            "-p",
            "fleet.count:=2",
            "-p",
            "publish.rate_hz.pose:=100",
            "-p",
            "publish.rate_hz.imu:=250",
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o));
    assert!(text(&o).contains("quadsim run: 2000 ticks"), "{}", text(&o));
    let counts = message_counts(&rec);
    let get = |t: &str| counts.iter().find(|(n, _)| n == t).map(|c| c.1);
    for v in ["quad0", "quad1"] {
        assert_eq!(get(&format!("/{v}/pose")), Some(201), "{counts:?}");
        assert_eq!(get(&format!("/{v}/imu")), Some(501), "{counts:?}");
        assert_eq!(get(&format!("/{v}/twist")), Some(2001), "{counts:?}");
    }
    assert_eq!(get("/clock"), Some(2001));
    let resim = std::process::Command::new(env!("CARGO_BIN_EXE_quadsim"))
        .arg("resim")
        .arg(&rec)
        .output()
        .unwrap();
    assert!(resim.status.success(), "{}", text(&resim));
    for (p, want) in [
        (
            "publish.rate_hz.pose:=2000.0",
            "publish.rate_hz.pose: must be at most rate_hz",
        ),
        (
            "publish.rate_hz.imu:=0.0",
            "publish.rate_hz.imu: must be > 0",
        ),
        ("publish.rate_hz.cmd:=10.0", "cmd"),
    ] {
        let o = quadsim()
            .args(["run", "--no-record", "--ros-args", "-p", p])
            .output()
            .unwrap();
        assert!(!o.status.success(), "{p}");
        assert!(text(&o).contains(want), "{p}: {}", text(&o));
    }
}

/// Every file under `dir`, recursively (empty when `dir` is gone).
fn files_under(dir: &std::path::Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    for e in std::fs::read_dir(dir).into_iter().flatten() {
        let p = e.unwrap().path();
        if p.is_dir() {
            out.extend(files_under(&p));
        } else {
            out.push(p);
        }
    }
    out
}

#[test]
fn a_node_that_fails_to_start_leaves_no_recording_behind() {
    // The live view's address is taken: start-up fails after the recording was created (it is
    // created first, in the default `recordings/` of the working directory, which this start
    // made too).
    let cwd = tmp("failed-start");
    std::fs::create_dir_all(&cwd).unwrap();
    let taken = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let addr = taken.local_addr().unwrap().to_string();
    let o = quadsim()
        .current_dir(&cwd)
        .args(["run", "--duration", "1", "--live", &addr])
        .args(["--ros-args", "-p", "clock:=fast"])
        .output()
        .unwrap();
    let t = text(&o);
    assert!(!o.status.success(), "{t}");
    assert!(
        t.contains(&format!("live view: cannot listen on {addr}")),
        "{t}"
    );
    assert!(!t.contains("up on domain"), "{t}");
    assert_eq!(files_under(&cwd), Vec::<PathBuf>::new(), "{t}");
    assert!(!cwd.join("recordings").exists(), "{t}");
    // `--record` into an existing directory: the directory stays, empty.
    let dir = tmp("failed-start-dir");
    std::fs::create_dir_all(&dir).unwrap();
    let o = quadsim()
        .args(["run", "--duration", "1", "--live", &addr, "--output"])
        .arg(dir.join("x.mcap"))
        .output()
        .unwrap();
    assert!(!o.status.success(), "{}", text(&o));
    assert_eq!(files_under(&dir), Vec::<PathBuf>::new(), "{}", text(&o));
    assert!(dir.is_dir());
}

/// A DDS permission error: the node's enclave may publish nothing it needs, so creating its first
/// writer fails under Enforce, after the recording was created.
#[cfg(feature = "security")]
#[test]
fn a_node_denied_by_its_permissions_leaves_no_recording_behind() {
    let ks = tmp("denied-keystore");
    let _ = std::fs::remove_dir_all(&ks);
    for args in [
        &["create-keystore"][..],
        &[
            "create-enclave",
            "/quad/quadsim",
            "--allow-publish",
            "/elsewhere",
        ][..],
    ] {
        let mut c = Command::new(env!("CARGO_BIN_EXE_quadsim"));
        c.arg("security").arg(args[0]).arg(&ks).args(&args[1..]);
        let o = c.output().unwrap();
        assert!(o.status.success(), "{args:?}: {}", text(&o));
    }
    let dir = tmp("denied-recordings");
    let o = quadsim()
        .env("ROS_SECURITY_ENABLE", "true")
        .env("ROS_SECURITY_STRATEGY", "Enforce")
        .env("ROS_SECURITY_KEYSTORE", &ks)
        .args(["run", "--duration", "1", "--output"])
        .arg(dir.join("sub/x.mcap"))
        .args(["--ros-args", "-p", "clock:=fast"])
        .output()
        .unwrap();
    let t = text(&o);
    assert!(!o.status.success(), "{t}");
    assert!(
        t.contains("security: enclave /quad/quadsim (Enforce)"),
        "{t}"
    );
    assert!(
        t.contains("DDS: /quad/pose: Not allowed by security"),
        "{t}"
    );
    assert!(!t.contains("up on domain"), "{t}");
    assert_eq!(files_under(&dir), Vec::<PathBuf>::new(), "{t}");
    assert!(!dir.exists(), "the directories made for it stay: {t}");
}
