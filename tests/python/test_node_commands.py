"""End to end, real time: commands from a Cyclone DDS peer fly the vehicle (through reliable and
best-effort writers alike), and bad commands are rejected, counted and never applied."""

from __future__ import annotations

import math
import time
from collections import Counter

import numpy as np
from quadsim_commander.dds_types import MODE_MIXER, MODE_MOTORS, MODE_RATES, DiagnosticArray_

from node_util import NOISE_OFF, diag_values, read_recording, stamp_ns, yaw_rate_fit

HOVER = [9.81, 0.0, 0.0, 0.0]
CMD_PERIOD = 0.01  # ~100 Hz


def _send_for(peer, seconds: float, u, reliable: bool, frame_id: str) -> int:
    """Sends rates-mode ``u`` every CMD_PERIOD for ``seconds``; returns how many were sent."""
    n, t0 = 0, time.monotonic()
    while time.monotonic() - t0 < seconds:
        peer.send_rates(u, reliable=reliable, frame_id=frame_id)
        n += 1
        time.sleep(max(0.0, t0 + n * CMD_PERIOD - time.monotonic()))
    return n


def _between(poses, t0_ns: int, t1_ns: int):
    return [p for p in poses if t0_ns <= stamp_ns(p) < t1_ns]


def test_node_commands_hover_and_yaw_rate_via_reliable_and_best_effort_writers(
    start_node, make_peer
):
    node = start_node(
        params={
            **NOISE_OFF,
            "initial_state.position": [0.0, 0.0, 2.0],
            "command.initial": "hover",
        }
    )
    peer = make_peer()
    poses = peer.state("pose")
    twists = peer.state("twist")
    assert peer.wait_for(lambda: len(poses) > 0, 10), "no pose within 10 s"
    assert peer.wait_command_matched(reliable=True), "reliable command writer never matched"
    assert peer.wait_command_matched(reliable=False), "best-effort command writer never matched"
    # ~/step is for lockstep only: in real time it answers success = false.
    assert peer.step(5, timeout=5).success is False

    phases = []  # (name, start wall ns, end wall ns, sent)
    for name, secs, u, rel in (
        ("hover reliable", 1.5, HOVER, True),
        ("hover best_effort", 1.5, HOVER, False),
        ("yaw+ reliable", 1.2, [9.81, 0.0, 0.0, 1.0], True),
        ("yaw- best_effort", 1.2, [9.81, 0.0, 0.0, -1.0], False),
    ):
        t0 = time.time_ns()
        sent = _send_for(peer, secs, u, rel, frame_id=name)
        phases.append((name, t0, time.time_ns(), sent))
    time.sleep(0.05)
    summary = node.stop()  # well within the 0.5 s command timeout: no failsafe
    all_poses = poses.values()

    # Yaw rate from the poses, after the 0.1 s time constant: +1.0 then -1.0 rad/s (± 5 %).
    rates = {}
    for name, t0, t1, _ in phases[2:]:
        window = _between(all_poses, t0 + 500_000_000, t1)
        assert len(window) > 500, f"{name}: only {len(window)} poses"
        rates[name] = yaw_rate_fit(window)
        tw = [t.twist.angular.z for t in _between(twists.values(), t0 + 500_000_000, t1)]
        rates[name + " (twist)"] = float(np.mean(tw))
    print("yaw rates:", rates)
    assert abs(rates["yaw+ reliable"] - 1.0) < 0.05, rates
    assert abs(rates["yaw- best_effort"] + 1.0) < 0.05, rates
    assert abs(rates["yaw+ reliable (twist)"] - 1.0) < 0.05, rates

    # Every command is in the recording, tagged by the writer that sent it.
    rec = read_recording(node.record)
    by_writer = Counter(m.header.frame_id for _, m in rec.topic("/quad/cmd"))
    sent = {name: n for name, _, _, n in phases}
    print("commands sent:", sent, "recorded:", dict(by_writer))
    for name, n in sent.items():
        assert by_writer[name] >= 0.95 * n, f"{name}: {by_writer[name]} of {n} commands arrived"
    assert summary.accepted == sum(by_writer.values()), summary.text
    assert summary.rejected == 0 and summary.failsafe_engaged == 0, summary.text

    # Altitude holds within a few cm over the 3 s of hover commands (the vehicle starts in the
    # air with `command.initial: hover`, so it is hovering from tick 0).
    hover = _between(all_poses, phases[0][1], phases[1][2])
    assert len(hover) > 2900, f"only {len(hover)} poses during the 3 s hover"
    z = np.array([p.pose.position.z for p in hover])
    vz = [t.twist.linear.z for t in twists.values()[:50:10]]
    print(f"hover altitude {z.min():.4f}..{z.max():.4f} m; first vz {vz}")
    assert np.all(np.abs(z - 2.0) < 0.03), (
        f"altitude left 2.00 ± 0.03 m while hovering: {z.min():.4f}..{z.max():.4f} "
        f"(vertical speed over the first 50 ticks: {vz})"
    )


BAD = [
    ("NaN", MODE_RATES, [math.nan, 0.0, 0.0, 0.0]),
    ("Inf", MODE_MIXER, [9.81, math.inf, 0.0, 0.0]),
    ("mode 7", 7, [9.81, 0.0, 0.0, 0.0]),
    ("1e30", MODE_MOTORS, [1e30, 1e30, 1e30, 1e30]),
]


def test_node_commands_bad_ones_are_rejected_counted_and_never_applied(start_node, make_peer):
    node = start_node(params=NOISE_OFF)  # on the ground
    peer = make_peer()
    poses = peer.state("pose")
    diags = peer.subscribe("/diagnostics", DiagnosticArray_)
    assert peer.wait_for(lambda: len(poses) > 0, 10), "no pose within 10 s"
    assert peer.wait_command_matched(reliable=True)
    # Valid hover commands first (thrust = weight: the vehicle stays on the ground; a bad
    # command that got through would launch it or make the state non-finite). The node may
    # discover our writer a little after we discovered it: count what it recorded.
    good_sent = _send_for(peer, 0.3, HOVER, True, "good")

    # The burst: each bad kind 50 times, a valid hover between, ~400 Hz (the node's command
    # subscription is keep-last 1, polled every tick: slower than that loses nothing).
    t0, wall0 = time.monotonic(), time.time_ns()
    bad = 0
    for i in range(50):
        for _, mode, u in BAD:
            peer.send(mode, u, reliable=True, frame_id="bad")
            bad += 1
            time.sleep(0.0025)
        peer.send_rates(HOVER, reliable=True, frame_id="good")
        good_sent += 1
        time.sleep(0.0025)
    t1, wall1 = time.monotonic(), time.time_ns()
    good_sent += _send_for(peer, 0.2, HOVER, True, "good")
    sent_end = time.time_ns()

    # /diagnostics (1 Hz) catches up with the counts: wait for the first report stamped well
    # after the last command was sent (a report between the burst and the trailing valid
    # commands shows every rejection but not yet every acceptance).
    def settled_report_seen() -> bool:
        d = diags.latest()
        return d is not None and stamp_ns(d) > sent_end + 100_000_000

    assert peer.wait_for(settled_report_seen, 2.5), (
        f"no diagnostics report after the commands within 2.5 s: "
        f"{diag_values(diags.latest()) if diags.latest() else None}"
    )
    assert diag_values(diags.latest())["commands rejected"] == str(bad), diags.latest()
    last_diag = diag_values(diags.latest())
    summary = node.stop()
    rec = read_recording(node.record)
    kinds = Counter(m.header.frame_id for _, m in rec.topic("/quad/cmd"))
    good = kinds["good"]
    assert summary.rejected == bad, summary.text
    assert summary.accepted == good, summary.text
    assert good_sent - 3 <= good <= good_sent, f"{good_sent} valid commands sent: {kinds}"
    assert last_diag["commands accepted"] == str(good), last_diag
    assert last_diag["non-finite states"] == "0", last_diag

    # The loop kept 1 kHz through the burst: poses arrived at ~1000/s, no tick missing.
    timed = poses.timed()
    during = [p for a, p in timed if t0 <= a <= t1]
    arrival_rate = len(during) / (t1 - t0)
    stamps = sorted(stamp_ns(p) for p in poses.values() if wall0 <= stamp_ns(p) <= wall1)
    span_ticks = (stamps[-1] - stamps[0]) // 1_000_000 + 1
    print(
        f"burst {t1 - t0:.3f} s: {bad} bad + {good} good commands, pose arrival "
        f"{arrival_rate:.0f}/s, {len(stamps)}/{span_ticks} ticks"
    )
    assert 900 <= arrival_rate <= 1100, f"pose arrival {arrival_rate:.0f}/s during the burst"
    assert len(stamps) == span_ticks, f"ticks missing during the burst: {len(stamps)}/{span_ticks}"

    # The state stayed finite and on the ground: nothing bad was applied.
    for p in poses.values():
        q = p.pose.orientation
        v = [p.pose.position.x, p.pose.position.y, p.pose.position.z, q.w, q.x, q.y, q.z]
        assert all(math.isfinite(x) for x in v), p
        assert max(abs(x) for x in v[:3]) < 0.01 and abs(q.w - 1.0) < 1e-9, p

    # The recording holds every command received, rejected ones included.
    assert kinds["bad"] == bad, kinds
    assert rec.stats["commands_rejected"] == str(bad), rec.stats
