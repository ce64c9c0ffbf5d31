"""Numerical safety: a step that produces a non-finite state (here an absurd airframe, inertia
1e-300 kg m², under a roll-torque mixer command: ω̇ = τ/I overflows on the first step) is caught on
that step, is never published or recorded, is reported, and the run resets the vehicle or stops,
as ``on_non_finite`` says. Offline (``quadsim sim``) and node (``quadsim run``, lockstep) alike."""

from __future__ import annotations

import math
import subprocess
import time
from pathlib import Path

from quadsim_commander.dds_types import MODE_MIXER, DiagnosticArray_, PoseStamped_

from conftest import read_mcap
from node_util import NOISE_OFF, NS_PER_MS, diag_values, read_recording, stamp_ns

ABSURD = {"airframe.inertia": [1e-300, 1e-300, 1e-300]}
ROLL_TORQUE = [9.81, 1.0, 0.0, 0.0]  # mixer: hover thrust, 1 N m of roll torque

SCENARIO = """\
duration: 0.5
initial_state: {position: [0, 0, 2]}
commands:
  - {t: 0.0, mode: mixer, u: [9.81, 0, 0, 0]}
  - {t: 0.1, mode: mixer, u: [9.81, 1.0, 0, 0]}
"""


def _config(tmp_path: Path, policy: str) -> Path:
    p = tmp_path / f"absurd_{policy}.yaml"
    p.write_text(
        "quadsim:\n  ros__parameters:\n"
        "    airframe: {inertia: [1.0e-300, 1.0e-300, 1.0e-300]}\n"
        f"    on_non_finite: {policy}\n"
    )
    return p


def _all_finite(data) -> None:
    for topic, d in data.items():
        for name, arr in d.fields.items():
            assert all(math.isfinite(x) for x in arr.ravel()), f"{topic} {name} not finite"


def _sim(quadsim_bin, tmp_path: Path, policy: str) -> tuple[subprocess.CompletedProcess, Path]:
    out = tmp_path / f"{policy}.mcap"
    scen = tmp_path / "s.yaml"
    scen.write_text(SCENARIO)
    r = subprocess.run(
        [
            quadsim_bin,
            "sim",
            "--scenario",
            scen,
            "--config",
            _config(tmp_path, policy),
            "--out",
            out,
        ],
        capture_output=True,
        text=True,
        timeout=60,
    )
    return r, out


def test_sim_non_finite_reset_keeps_the_run_finite(quadsim_bin, tmp_path):
    r, out = _sim(quadsim_bin, tmp_path, "reset")
    assert r.returncode == 0, r.stderr
    # Ticks 101..500 each overflow and are reset: 400 of them, reported.
    assert "400 steps produced a non-finite state" in r.stderr, r.stderr
    data = read_mcap(out)
    assert len(data["/quad/pose"]) == 501
    _all_finite(data)
    # Before the torque the vehicle hovers; after it, every published tick is the initial state.
    z = data["/quad/pose"]["p"][:, 2]
    assert abs(z[100] - 2.0) < 1e-3 and all(abs(v - 2.0) < 1e-12 for v in z[101:]), z[95:110]


def test_sim_non_finite_stop_ends_the_run_at_the_last_finite_tick(quadsim_bin, tmp_path):
    r, out = _sim(quadsim_bin, tmp_path, "stop")
    assert r.returncode == 1, (r.returncode, r.stdout, r.stderr)
    assert "non-finite state at tick 101; stopped (on_non_finite: stop)" in r.stderr, r.stderr
    assert "quadsim sim: 100 ticks" in r.stdout, r.stdout
    data = read_mcap(out)  # finalized: a complete, readable file
    assert len(data["/quad/pose"]) == 101
    _all_finite(data)


def _node_run(start_node, make_peer, policy: str):
    node = start_node(
        params={
            **NOISE_OFF,
            **ABSURD,
            "clock": "lockstep",
            "on_non_finite": policy,
            "command.initial": "hover",
            "command.timeout": 10.0,  # no failsafe hover to end the overflow
            "initial_state.position": [0.0, 0.0, 2.0],
        }
    )
    peer = make_peer()
    poses = peer.subscribe("pose", PoseStamped_)
    diags = peer.subscribe("/diagnostics", DiagnosticArray_)
    assert peer.wait_command_matched(), "the node's cmd subscription never matched"
    assert peer.step(5).success
    peer.send(MODE_MIXER, ROLL_TORQUE)
    # The command is taken at the next tick boundary once it has arrived.
    time.sleep(0.3)
    return node, peer, poses, diags


def test_node_non_finite_reset_publishes_only_finite_states(start_node, make_peer):
    node, peer, poses, diags = _node_run(start_node, make_peer, "reset")
    rep = peer.step(1000)  # reaches tick 1005: /diagnostics at tick 1000
    assert rep.success and rep.tick == 1005, rep
    assert peer.wait_for(lambda: len(poses) >= 1005 and diags.latest() is not None, 3)
    d = diags.latest()
    values = diag_values(d)
    assert int(values["non-finite states"]) >= 990, values
    assert d.status[0].level == 2 and "non-finite" in d.status[0].message, d.status[0]
    for p in poses.values():
        pos, q = p.pose.position, p.pose.orientation
        v = [pos.x, pos.y, pos.z, q.w, q.x, q.y, q.z]
        assert all(math.isfinite(x) for x in v), p
        assert abs(pos.z - 2.0) < 1e-6, p  # hovering, or just reset to the initial state
    summary = node.stop()
    assert "non-finite states: " in summary.text and "(vehicle reset)" in summary.text
    rec = read_recording(node.record)
    n = int(rec.stats["non_finite"])
    assert n >= 990 and len(rec.stats["reset_ticks"].split(",")) == n, rec.stats
    for _, m in rec.topic("/quad/imu"):
        acc = m.linear_acceleration
        assert all(math.isfinite(x) for x in (acc.x, acc.y, acc.z)), m


def test_node_non_finite_stop_ends_the_run_and_exits_non_zero(start_node, make_peer):
    node, peer, poses, diags = _node_run(start_node, make_peer, "stop")
    rep = peer.step(10)
    assert not rep.success and rep.tick == 5, rep  # tick 6 would have been non-finite
    rc = node.proc.wait(10)
    assert rc == 1, f"exit {rc}\n{node.describe()}"
    assert "non-finite state at tick 6; stopped (on_non_finite: stop)" in node.stderr()
    assert "(run stopped at tick 6)" in node.stdout()
    assert peer.wait_for(lambda: diags.latest() is not None, 2), "no final /diagnostics"
    d = diags.latest()
    assert d.status[0].level == 2 and d.status[0].message == "stopped: non-finite state"
    stamps = [stamp_ns(p) for p in poses.values()]
    assert stamps[-5:] == [t * NS_PER_MS for t in range(1, 6)], stamps  # nothing after tick 5
    assert all(math.isfinite(p.pose.position.z) for p in poses.values())
    rec = read_recording(node.record)  # finalized
    assert rec.stats["halted_at"] == "6" and rec.stats["ticks"] == "5", rec.stats
    assert len(rec.topic("/quad/pose")) == 6
