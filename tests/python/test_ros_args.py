"""ROS argument habits (``--ros-args``) on every command: ``sim`` applies ``-p``,
``--params-file``, ``-r __ns:=``/``__node:=`` and remaps (recorded so, and ``resim`` re-derives
the names); ``replay`` takes remaps and refuses parameters; the other commands refuse ROS
arguments instead of dropping them; ``run -r from:=to`` renames topics, services and the action
as rcl does, recorded under the new names; a ROS flag without ``--ros-args`` gets a hint; the old
spellings (``--record``, ``--scenario``, ``--out``, salvage's second argument) still work; and
``--help`` shows the ROS arguments and the subcommands in the order of use."""

from __future__ import annotations

import os
import re
import subprocess
import time
from pathlib import Path

import yaml
from mcap.reader import make_reader
from quadsim_commander.dds_types import PoseStamped_

from conftest import SCENARIO_DIR, SEED_CONFIG, find_quadsim_bin
from node_util import read_recording

SCENARIO = SCENARIO_DIR / "seed_yaw.yaml"


def quadsim(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess:
    return subprocess.run(
        [str(find_quadsim_bin()), *args], capture_output=True, text=True, timeout=120, cwd=cwd
    )


def metadata(path: Path) -> dict[str, str]:
    """The recording's ``quadsim`` metadata record."""
    with open(path, "rb") as f:
        for m in make_reader(f).iter_metadata():
            if m.name == "quadsim":
                return dict(m.metadata)
    raise AssertionError(f"{path}: no quadsim metadata")


def recorded_config(path: Path) -> dict:
    return yaml.safe_load(metadata(path)["config"])["quadsim"]["ros__parameters"]


def channels(path: Path) -> set[str]:
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None
    return {c.topic for c in summary.channels.values()}


# ---- sim ---------------------------------------------------------------------------------------


def test_sim_refuses_bad_parameters_instead_of_dropping_them(tmp_path):
    """Was: exit 0 with the default config."""
    out = tmp_path / "x.mcap"
    for bad, named in (("airframe.mass:=-1", "airframe.mass"), ("bogus:=3", "bogus")):
        r = quadsim("sim", str(SCENARIO), "-o", str(out), "--ros-args", "-p", bad)
        assert r.returncode != 0, r.stdout
        assert named in r.stderr, r.stderr
        assert not out.exists()


def test_sim_applies_parameters_params_files_and_names(tmp_path):
    params = tmp_path / "params.yaml"
    params.write_text("quadsim:\n  ros__parameters:\n    seed: 4242\n")
    out = tmp_path / "named.mcap"
    r = quadsim(
        "sim",
        str(SCENARIO),
        "--config",
        str(SEED_CONFIG),
        "-o",
        str(out),
        "--ros-args",
        "-p",
        "airframe.mass:=1.5",
        "--params-file",
        str(params),
        "-r",
        "__ns:=/drone1",
        "-r",
        "__node:=sim1",
        "-r",
        "pose:=/mocap/pose",
        "-r",
        "other_node:twist:=/nope",
    )
    assert r.returncode == 0, r.stderr
    cfg = recorded_config(out)
    assert cfg["airframe"]["mass"] == 1.5
    assert cfg["seed"] == 4242
    meta = metadata(out)
    assert meta["node"] == "/drone1/sim1"
    assert meta["scenario_name"] == "seed_yaw"
    assert meta["remaps"] == "/drone1/pose:=/mocap/pose\n"
    names = channels(out)
    assert {"/mocap/pose", "/drone1/twist", "/drone1/odom", "/drone1/imu"} <= names, names
    assert "/drone1/pose" not in names and "/nope" not in names
    # resim re-derives the names from the recording and finds every state stream.
    assert_resim_identical(out)


def assert_resim_identical(path: Path) -> None:
    r = quadsim("resim", str(path))
    assert r.returncode == 0, r.stdout + r.stderr
    m = re.search(r"resim: bit-identical: \d+ ticks, (\d+) state messages", r.stdout)
    assert m and int(m[1]) > 0, r.stdout


def test_a_parameter_reaches_the_physics():
    """-p changes the flight, not only the recorded config: with gravity 5 m/s^2 instead of
    9.81 the same thrust commands end higher."""
    runs = [
        quadsim("sim", str(SCENARIO), "--no-record", *extra)
        for extra in ((), ("--ros-args", "-p", "gravity:=5.0"))
    ]
    assert all(r.returncode == 0 for r in runs), [r.stderr for r in runs]
    final_z = [float(re.search(r"final p=\[[^,]+, [^,]+, ([^\]]+)\]", r.stdout)[1]) for r in runs]
    assert final_z[1] > final_z[0] + 0.1, final_z


def test_commands_without_ros_arguments_refuse_them(tmp_path):
    golden = Path(__file__).resolve().parents[1] / "data" / "golden" / "sim.mcap"
    for cmd in (
        ["info", str(golden)],
        ["plot", str(golden), "-o", str(tmp_path / "p.png")],
        ["resim", str(golden)],
        ["salvage", str(golden), "-o", str(tmp_path / "s.mcap")],
        ["security", "create-keystore", str(tmp_path / "ks")],
    ):
        r = quadsim(*cmd, "--ros-args", "-p", "x:=1")
        assert r.returncode == 2, (cmd, r.stdout, r.stderr)
        assert f"`quadsim {cmd[0]}` takes no ROS arguments (got `-p x:=1`)" in r.stderr
    assert not (tmp_path / "p.png").exists() and not (tmp_path / "ks").exists()


def test_replay_refuses_parameters():
    golden = Path(__file__).resolve().parents[1] / "data" / "golden" / "sim.mcap"
    r = quadsim("replay", str(golden), "--ros-args", "-p", "clock:=fast")
    assert r.returncode != 0
    assert "replay has no parameters" in r.stderr, r.stderr


# ---- run: errors -------------------------------------------------------------------------------


def test_bad_remap_rules_and_names_are_named():
    for rule, says in (
        ("pose:=a b", "remap rule `pose:=a b`: `a b` holds ' '"),
        ("/quad//pose:=/x", "remap rule `/quad//pose:=/x`: `/quad//pose` has an empty token"),
        ("pose:=/x/9", "`/x/9` has a token that starts with a digit"),
        ("__node:=9x", "-r __node:=9x: a node name is letters"),
        ("pose=/x", "`pose=/x` must look like name:=value"),
    ):
        r = quadsim("run", "--no-record", "--ros-args", "-r", rule)
        assert r.returncode != 0, rule
        assert says in r.stderr, (rule, r.stderr)
        assert "not supported" not in r.stderr


def test_a_ros_flag_without_ros_args_gets_a_hint():
    """Was clap's bare "unexpected argument '-p'"."""
    r = quadsim("run", "-p", "clock:=fast")
    assert r.returncode == 2
    assert "unexpected argument '-p'" in r.stderr
    assert "hint: `-p` is a ROS argument: put it after --ros-args" in r.stderr, r.stderr
    r = quadsim("sim", str(SCENARIO), "--params-file", "x.yaml")
    assert "hint: `--params-file` is a ROS argument" in r.stderr, r.stderr
    assert "`quadsim sim --ros-args" in r.stderr


def test_help_shows_ros_arguments_and_commands_in_order_of_use():
    top = quadsim("--help").stdout
    listed = re.findall(r"^  (\w+)\s{2,}", top, re.MULTILINE)
    assert listed[:8] == ["run", "sim", "info", "plot", "replay", "resim", "salvage", "security"]
    for cmd in ("run", "sim"):
        h = quadsim(cmd, "--help").stdout
        assert f"quadsim {cmd} [OPTIONS]" in h and "[--ros-args ROS_ARGS... [--]]" in h, h
        for flag in ("-p, --param [NODE:]KEY:=VALUE", "--params-file FILE", "-r, --remap"):
            assert flag in h, (cmd, flag)
        assert "-o, --output <FILE>" in h
    assert "-r, --remap [NODE:]FROM:=TO" in quadsim("replay", "--help").stdout


def test_old_spellings_still_work(tmp_path):
    out = tmp_path / "old.mcap"
    r = quadsim("sim", "--scenario", str(SCENARIO), "--out", str(out))
    assert r.returncode == 0, r.stderr
    assert out.is_file()
    for args in ([str(out), str(tmp_path / "a.mcap")], [str(out), "-o", str(tmp_path / "b.mcap")]):
        r = quadsim("salvage", *args)
        assert r.returncode == 0, (args, r.stderr)
    assert (tmp_path / "a.mcap").is_file() and (tmp_path / "b.mcap").is_file()
    assert "--record" not in quadsim("run", "--help").stdout  # hidden, not gone:


def test_run_takes_its_old_record_flag(tmp_path, dds_domain):
    out = tmp_path / "old_flag.mcap"
    r = subprocess.run(
        [str(find_quadsim_bin()), "run", "--record", str(out), "--duration", "0.2"],
        env=dict(os.environ, ROS_DOMAIN_ID=str(dds_domain)),
        capture_output=True, text=True, timeout=60,
    )  # fmt: skip
    assert r.returncode == 0, r.stderr
    assert len(read_recording(out).topic("/quad/pose")) >= 190


# ---- run: remaps on the wire and in the recording ------------------------------------------------


def test_remapped_topics_services_and_action_are_served_and_recorded_so(start_node, make_peer):
    node = start_node(
        params={"clock": "lockstep"},
        ros_args=(
            "-r",
            "pose:=/mocap/pose",
            "-r",
            "quadsim:~/reset:=/reset_all",
            "-r",
            "~/step:=step_here",
            "-r",
            "someone_else:imu:=/nope",
        ),
    )
    assert "recording to " in node.stderr()
    peer = make_peer()
    moved = peer.subscribe("/mocap/pose", PoseStamped_)
    old = peer.subscribe("/quad/pose", PoseStamped_)
    imu = peer.state("imu")
    # The moved ~/step (relative: under the namespace) and ~/reset (absolute) answer; the
    # steps' poses arrive under the new name (the readers are matched once a step shows up).
    for _ in range(20):
        reply = peer.call("/quad/step_here", _step(50), _step_reply(), timeout=10)
        assert reply.success, reply
        if peer.wait_for(lambda: len(moved) > 0 and len(imu) > 0, 0.5):
            break
    before = len(moved)
    assert peer.call("/quad/step_here", _step(50), _step_reply(), timeout=10).success
    assert peer.wait_for(lambda: len(moved) >= before + 50, 10), (before, len(moved))
    assert peer.call_reset(srv="/reset_all").success
    time.sleep(0.3)
    assert len(old) == 0, "the old name still carries poses"
    node.stop()
    rec = read_recording(node.record)
    names = set(rec.messages)
    assert "/mocap/pose" in names and "/quad/pose" not in names, names
    assert "/quad/imu" in names and "/nope" not in names
    assert metadata(node.record)["remaps"].splitlines() == [
        "/quad/pose:=/mocap/pose",
        "/quad/quadsim/reset:=/reset_all",
        "/quad/quadsim/step:=/quad/step_here",
    ]
    assert_resim_identical(node.record)


def test_replay_republishes_under_remapped_names(tmp_path, dds_domain, make_peer):
    golden = Path(__file__).resolve().parents[1] / "data" / "golden" / "sim.mcap"
    env = dict(os.environ, ROS_DOMAIN_ID=str(dds_domain))
    peer = make_peer()
    moved = peer.subscribe("/replayed/pose", PoseStamped_)
    p = subprocess.Popen(
        [str(find_quadsim_bin()), "replay", str(golden), "--loop", "--ros-args", "-r",
         "/quad/pose:=/replayed/pose", "-r", "__node:=player"],
        env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        assert peer.wait_for(lambda: len(moved) > 20, 15), "no replayed pose under its new name"
        names = peer.node_names(timeout=5, expect=("/", "player"))
        assert ("/", "player") in names and ("/", "quadsim_replay") not in names, names
    finally:
        p.terminate()
        _, err = p.communicate(timeout=10)
    assert p.returncode == 0, err


# ---- run: a closed stdout ------------------------------------------------------------------------


def test_a_closed_stdout_does_not_crash_the_node(tmp_path, dds_domain):
    """``quadsim run | head -1`` panicked (``failed printing to stdout: Broken pipe``, exit
    101) on its exit summary's second line."""
    out = tmp_path / "piped.mcap"
    env = dict(os.environ, ROS_DOMAIN_ID=str(dds_domain))
    p = subprocess.Popen(
        [str(find_quadsim_bin()), "run", "--duration", "1", "-o", str(out)],
        env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
    )  # fmt: skip
    assert p.stdout is not None and p.stderr is not None
    first = p.stdout.readline()
    p.stdout.close()  # what `head -1` does after its line
    err = p.stderr.read().decode(errors="replace")
    assert p.wait(30) == 0, err
    assert first.startswith(b"quadsim run: "), first
    assert "panicked" not in err and "Broken pipe" not in err, err
    assert f"recording to {out}" in err
    rec = read_recording(out, finalized=True)
    assert len(rec.topic("/quad/pose")) >= 990


def _step(ticks: int):
    from quadsim_commander.dds_types import Step_Request_

    return Step_Request_(ticks=ticks)


def _step_reply():
    from quadsim_commander.dds_types import Step_Response_

    return Step_Response_
