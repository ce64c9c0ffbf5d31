"""A mixed graph: in one run of a lockstep node, one rclpy client on rmw_fastrtps_cpp and one on
rmw_cyclonedds_cpp (two processes, rmw_client.py, started at once; Cyclone when a Jazzy build of it
is in the venv, tests/python/rmw.py) subscribe to /quad/pose and call ``~/step`` (paused: lockstep
starts paused) and ``get_entity_state``: each alone, then both at once. Every reply arrives, every
step is served exactly once (the ticks of both clients' replies are 1..N with none twice), each
client gets the pose of every tick it stepped, and neither process prints an RMW warning. The step round trip from rclpy on each RMW
is printed (a figure, not asserted)."""

from __future__ import annotations

import json
import select
import subprocess
import sys
import time
from pathlib import Path

import pytest

from commander_testing import rclpy_missing
from conftest import find_quadsim_bin, take_dds_domain
from rmw import RMWS, cyclonedds_missing, rmw_env, rmw_warnings
from rmw_client import MARK

WHY = rclpy_missing() or cyclonedds_missing()
pytestmark = pytest.mark.skipif(WHY is not None, reason=f"rclpy on both RMWs not here: {WHY}")

CLIENT = Path(__file__).with_name("rmw_client.py")
SOLO, BOTH = 150, 300  # rounds (a step and a get_entity_state each) alone, then both at once


def _line(p: subprocess.Popen, what: str, other: list[str], timeout: float = 60.0) -> dict:
    """The client's next result line; the lines before it (what the RMW printed on stdout: Fast
    DDS logs there) go to ``other``."""
    end = time.monotonic() + timeout
    while (left := end - time.monotonic()) > 0:
        ready, _, _ = select.select([p.stdout], [], [], left)
        line = p.stdout.readline() if ready else ""
        if not line:
            break
        if line.startswith(MARK):
            return json.loads(line[len(MARK) :])
        other.append(line.rstrip("\n"))
    raise AssertionError(f"{what}: no answer in {timeout} s (exit {p.poll()})\n" + "\n".join(other))


@pytest.fixture(scope="module")
def mixed(tmp_path_factory):
    """The run: node, both clients, their results per phase and their stderr."""
    from quadsim_dds.launch import NodeProcess

    domain = take_dds_domain()
    tmp = tmp_path_factory.mktemp("mixed")
    node = NodeProcess(find_quadsim_bin(), domain, tmp, params={"clock": "lockstep"})
    node.start()
    procs, errs = {}, {}
    stdout: dict[str, list[str]] = {rmw: [] for rmw in RMWS}
    try:
        for rmw in RMWS:
            errs[rmw] = tmp / f"{rmw}.stderr"
            with open(errs[rmw], "wb") as err:
                procs[rmw] = subprocess.Popen(
                    [sys.executable, str(CLIENT), str(domain)],
                    stdin=subprocess.PIPE,
                    stdout=subprocess.PIPE,
                    stderr=err,
                    text=True,
                    env=rmw_env(rmw),
                )
        out: dict = {
            rmw: {"ready": _line(p, f"{rmw} ready", stdout[rmw])} for rmw, p in procs.items()
        }
        for rmw, p in procs.items():  # each alone: the round trip of that RMW
            p.stdin.write(f"run {SOLO}\n")
            p.stdin.flush()
            out[rmw]["solo"] = _line(p, f"{rmw} solo", stdout[rmw])
        for p in procs.values():  # both at once
            p.stdin.write(f"run {BOTH}\n")
            p.stdin.flush()
        for rmw, p in procs.items():
            out[rmw]["both"] = _line(p, f"{rmw} both", stdout[rmw])
        for rmw, p in procs.items():
            p.stdin.write("quit\n")
            p.stdin.flush()
            rest, _ = p.communicate(timeout=15)
            stdout[rmw] += rest.splitlines()
            out[rmw]["exit"] = p.returncode
        out["summary"] = node.stop()
        for rmw in RMWS:
            # What the client printed but its results: the RMW's own output, on either stream.
            out[rmw]["printed"] = (
                "\n".join(stdout[rmw]) + "\n" + errs[rmw].read_text("utf-8", "replace")
            )
        yield out
    finally:
        for p in procs.values():
            if p.poll() is None:
                p.kill()
                p.wait(5)
        node.kill()


def test_both_rmws_get_every_reply_and_pose_and_each_step_is_served_once(mixed):
    for rmw in RMWS:
        r = mixed[rmw]
        assert r["ready"]["ready"] == rmw, r["ready"]  # the RMW the environment asked for
        assert r["exit"] == 0, (rmw, r["printed"][-2000:])
        for phase in ("solo", "both"):
            got = r[phase]
            assert got["missing"] == {"step": 0, "get_entity_state": 0}, (rmw, phase, got)
            assert got["bad"] == [], (rmw, phase, got["bad"][:5])
            assert got["no_pose"] == [], (rmw, phase, got["no_pose"][:20])
            ticks = got["ticks"]
            assert len(ticks) == {"solo": SOLO, "both": BOTH}[phase], (rmw, phase)
            assert ticks == sorted(ticks), (rmw, phase)
        print(
            f"lockstep ~/step round trip from rclpy on {rmw}: "
            f"{r['solo']['step_calls_per_s']:.0f} calls/s alone, "
            f"{r['both']['step_calls_per_s']:.0f} calls/s with the other RMW's client stepping "
            f"({r['both']['rounds_per_s']:.0f} step + get_entity_state rounds/s)"
        )
    # Each step(1) advanced exactly one tick: the replies of both clients are 1..N, none twice.
    ticks = sorted(
        t for rmw in RMWS for k in ("ready", "solo", "both") for t in mixed[rmw][k]["ticks"]
    )
    total = 2 * (1 + SOLO + BOTH)
    assert ticks == list(range(1, total + 1)), (len(ticks), ticks[:5], ticks[-5:])
    # Both really interleaved: each one's replies of the joint phase are not one block.
    fast, cyclone = (set(mixed[rmw]["both"]["ticks"]) for rmw in RMWS)
    lo, hi = min(fast), max(fast)
    assert any(lo < t < hi for t in cyclone), "the two clients did not step at the same time"
    assert mixed["summary"].ticks == total, mixed["summary"].text


def test_rclpy_on_fast_dds_prints_no_warning(mixed):
    # A Cyclone-form reply goes to the requester's participant only: the Fast DDS client's
    # reply reader never sees the other client's replies (36 B, over its bounded 23 B payload:
    # it would log RTPS_READER_HISTORY Error for each).
    assert rmw_warnings(mixed["rmw_fastrtps_cpp"]["printed"]) == []


def test_rclpy_on_cyclone_dds_prints_no_warning(mixed):
    # Every endpoint of the node announces its type hash (ros2-client's own too: its vendored
    # patch 2), so rmw_cyclonedds_cpp has nothing to warn of.
    assert rmw_warnings(mixed["rmw_cyclonedds_cpp"]["printed"]) == []
