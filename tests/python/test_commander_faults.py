"""The commander and the node when things go wrong, lockstep: the failsafe after the command
timeout (sim time) in its `hover` and `cut` forms, bad commands (refused by the commander before
sending; sent raw through the backend, rejected and counted by the node), ``~/reset``, and the
session's recording read back with both independent readers (mcap + mcap-ros2-support, and
rosbags with the Jazzy typestore and quadsim_msgs/Command registered from msg/msg/Command.msg)."""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pytest
from quadsim_commander import (
    Backend,
    Commander,
    CommandLimits,
    Mode,
    Segment,
    Trajectory,
    fly,
    is_landed,
)

from commander_testing import (
    recording_metadata,
    require_backend,
    with_backends,
)
from conftest import REPO, read_mcap

TIMEOUT_TICKS = 500  # command.timeout 0.5 s at 1 kHz
NS = 1_000_000


def _diag_at(c: Commander, tick: int) -> dict[str, str]:
    """The /diagnostics of the node at ``tick`` (published every 1000 ticks in lockstep)."""
    return c.wait_for(
        lambda: (d := c.diagnostics()) is not None and d["ticks"] == str(tick) and d,
        timeout=3.0,
        what=f"/diagnostics of tick {tick}",
    )


def _step_to(c: Commander, tick: int, chunk: int = 10) -> list:
    """Steps (``chunk`` ticks at a time, no commands) up to ``tick``; the states on the way."""
    out = []
    while c.tick < tick:
        c.step(min(chunk, tick - c.tick))
        out.append(c.state())
    return out


# ---- failsafe ----------------------------------------------------------------------------------


@with_backends
def test_commander_failsafe_hover_engages_after_the_timeout(start_node, dds_domain, backend):
    require_backend(backend)
    wall0 = time.monotonic()
    start = (0.0, 0.0, 1.5)
    node = start_node(
        params={
            "clock": "lockstep",
            "initial_state.position": list(start),
            "command.initial": "hover",
        }
    )
    with Commander.connect("/quad", domain=dds_domain, backend=backend) as c:
        fly(c, Trajectory((Segment(start, start, 1.0),)))  # 1 s holding position at 100 Hz
        c.rates(9.81, 0.0, 0.0, 1.0)  # the last command: hover thrust, yawing at 1 rad/s
        last = c.tick
        states = _step_to(c, 2000)
        d = _diag_at(c, 2000)
        assert (d["failsafe"], d["failsafe engagements"]) == ("engaged", "1"), d
        by_tick = {s.stamp_ns // NS: s for s in states}
        before, after = by_tick[last + TIMEOUT_TICKS - 10], by_tick[2000]
        print(
            f"[{backend}] last command at tick {last}; yaw rate {before.body_rates[2]:.4f} rad/s "
            f"just before the failsafe, {after.body_rates[2]:.2e} at tick 2000; "
            f"z {before.position[2]:.4f} -> {after.position[2]:.4f} m"
        )
        # Held until the timeout (yawing at ~1 rad/s after 5 rate time constants), then the
        # failsafe's hover: zero body rates at u_c = g (altitude kept).
        assert before.body_rates[2] > 0.95
        assert abs(after.body_rates[2]) < 0.01 and max(map(abs, after.body_rates)) < 0.01
        assert all(abs(s.position[2] - start[2]) < 0.02 for s in states)
        # The next command clears it (and commands keep coming).
        while c.tick < 3000:
            c.rates(9.81, 0.0, 0.0, 0.0)
            c.step(10)
        d = _diag_at(c, 3000)
        assert (d["failsafe"], d["failsafe engagements"]) == ("ok", "1"), d
    summary = node.stop()
    assert summary.failsafe_engaged == 1, summary.text
    stats = recording_metadata(node.record)["quadsim.stats"]
    assert stats["failsafe_changes"] == f"{last + TIMEOUT_TICKS}:Engaged,2000:Cleared", stats
    print(f"[{backend}] test wall time {time.monotonic() - wall0:.2f} s")


@with_backends
def test_commander_failsafe_cut_drops_the_vehicle(start_node, dds_domain, backend):
    require_backend(backend)
    wall0 = time.monotonic()
    node = start_node(
        params={
            "clock": "lockstep",
            "initial_state.position": [0.0, 0.0, 1.0],
            "command.initial": "hover",
            "command.failsafe": "cut",
        }
    )
    with Commander.connect("/quad", domain=dds_domain, backend=backend) as c:
        c.step(1)
        for _ in range(30):  # 0.3 s of hover commands, one per 10-tick step
            c.rates(9.81, 0.0, 0.0, 0.0)
            c.step(10)
        last = c.tick - 10
        states = _step_to(c, last + TIMEOUT_TICKS + 1000)
    summary = node.stop()
    z = {s.stamp_ns // NS: s.position[2] for s in states}
    held = [v for k, v in z.items() if k <= last + TIMEOUT_TICKS]
    landed_at = min(s.stamp_ns // NS for s in states if is_landed(s))
    print(
        f"[{backend}] cut: last command tick {last}; z {min(held):.4f}..{max(held):.4f} m until "
        f"tick {last + TIMEOUT_TICKS}, then fell: landed at tick {landed_at} "
        f"({(landed_at - last - TIMEOUT_TICKS) / 1000:.3f} s after the failsafe)"
    )
    assert all(abs(v - 1.0) < 0.01 for v in held)
    # Free fall from 1 m takes 0.45 s; the motors' 10 ms lag and the drag add a little.
    assert 0.43 <= (landed_at - last - TIMEOUT_TICKS) / 1000 <= 0.55
    assert is_landed(states[-1])
    stats = recording_metadata(node.record)["quadsim.stats"]
    assert stats["failsafe_changes"] == f"{last + TIMEOUT_TICKS}:Engaged", stats
    assert summary.failsafe_engaged == 1, summary.text
    print(f"[{backend}] test wall time {time.monotonic() - wall0:.2f} s")


# ---- bad input ---------------------------------------------------------------------------------


class _RecordingBackend(Backend):
    """A backend that only records what it is asked to send (no DDS)."""

    name = "fake"
    namespace = "/quad"
    domain = 0
    target = "quadsim"

    def __init__(self) -> None:
        self.sent: list[tuple[int, tuple[float, ...], int, str]] = []

    def send(self, mode: int, u: Sequence[float], stamp_ns: int, frame_id: str = "") -> None:
        self.sent.append((mode, tuple(u), stamp_ns, frame_id))

    def latest(self, which):  # type: ignore[override]
        return None

    def diagnostics(self):  # type: ignore[override]
        return None

    def call_reset(self, timeout: float) -> tuple[bool, str]:
        return True, "ok"

    def call_step(self, ticks: int, timeout: float) -> tuple[bool, int]:
        return True, ticks

    def node_seen(self) -> bool:
        return True

    def ready(self) -> bool:
        return True

    def close(self) -> None:
        pass


@pytest.mark.parametrize(
    "mode, u, why",
    [
        (Mode.RATES, (math.nan, 0, 0, 0), "not finite"),
        (Mode.MIXER, (9.81, math.inf, 0, 0), "not finite"),
        (Mode.MOTORS, (0, 0, -math.inf, 0), "not finite"),
        (7, (9.81, 0, 0, 0), "unknown command mode"),
        (-1, (9.81, 0, 0, 0), "unknown command mode"),
        (Mode.RATES, (9.81, 0, 0), "4 numbers"),
        (Mode.RATES, (9.81, 0, 0, 0, 0), "4 numbers"),
        (Mode.RATES, (9.81, "fast", 0, 0), "not a number"),
        (Mode.RATES, (9.81, 0, 0, 51.0), "beyond the limit 50"),
        (Mode.RATES, (101.0, 0, 0, 0), "beyond the limit 100"),
        (Mode.MIXER, (9.81, 0, 0, 1e5), "beyond the limit 10000"),
        (Mode.MOTORS, (1e30, 0, 0, 0), "beyond the limit 100"),
    ],
)
def test_commander_refuses_bad_commands_before_sending(mode, u, why):
    c = Commander(_RecordingBackend())
    with pytest.raises(ValueError, match=why):
        c.send(mode, u)
    assert c.backend.sent == [] and c.sent == 0  # type: ignore[attr-defined]
    # Valid ones go out as 4 floats, stamped (wall clock before any lockstep step).
    c.rates(9.81, 0, 0, 1)
    c.step(5, wait_state=False)
    c.mixer(9.86, 0.001, 0, 10)
    c.motors(1, 2, 3, 4)
    sent = c.backend.sent  # type: ignore[attr-defined]
    assert [(m, u) for m, u, _, _ in sent] == [
        (0, (9.81, 0.0, 0.0, 1.0)),
        (1, (9.86, 0.001, 0.0, 10.0)),
        (2, (1.0, 2.0, 3.0, 4.0)),
    ]
    assert sent[0][2] > 1_600_000_000 * 10**9 and sent[1][2] == sent[2][2] == 5 * NS
    # limits=None leaves the range to the node, but still refuses what no node accepts.
    c = Commander(_RecordingBackend(), limits=None)
    c.motors(1e30, 0, 0, 0)
    with pytest.raises(ValueError):
        c.rates(math.nan, 0, 0, 0)
    assert CommandLimits().limit(Mode.MIXER, 0) == 100.0


BAD = [
    ("NaN", Mode.RATES, (math.nan, 0.0, 0.0, 0.0)),
    ("Inf", Mode.MIXER, (9.81, math.inf, 0.0, 0.0)),
    ("mode 7", 7, (9.81, 0.0, 0.0, 0.0)),
    ("1e30", Mode.MOTORS, (1e30, 1e30, 1e30, 1e30)),
]


@with_backends
def test_commander_node_rejects_and_counts_raw_bad_commands(start_node, dds_domain, backend):
    """Sent raw through the backend (the commander would refuse them), one per 10-tick step,
    between valid ones: one command per step, since the node's command subscription is
    keep-last 1 (a second one sent before the node took the first can replace it)."""
    require_backend(backend)
    wall0 = time.monotonic()
    node = start_node(params={"clock": "lockstep"})  # on the ground, motors idle
    with Commander.connect("/quad", domain=dds_domain, backend=backend) as c:
        c.step(0)
        bad = 0
        for i in range(100):
            if i % 2:
                _, mode, u = BAD[(i // 2) % len(BAD)]
                c.backend.send(int(mode), u, c.stamp_ns(), "bad")
                bad += 1
            else:
                c.rates(5.0, 0.0, 0.0, 0.0)  # thrust below weight: stays on the ground
            c.step(10)
            s = c.state()
            assert is_landed(s), f"a bad command moved the vehicle: {s}"
        d = _diag_at(c, 1000)
        good = c.sent
    summary = node.stop()
    print(
        f"[{backend}] /diagnostics at tick 1000: accepted {d['commands accepted']}, rejected "
        f"{d['commands rejected']}; summary: {summary.accepted} accepted, "
        f"{summary.rejected} rejected"
    )
    assert (d["commands accepted"], d["commands rejected"]) == (str(good), str(bad)), d
    assert (summary.accepted, summary.rejected) == (good, bad), summary.text
    assert summary.failsafe_engaged == 0
    # The recording keeps every command received, rejected ones included, at its tick.
    rec = read_mcap(node.record, topics=("/quad/pose", "/quad/cmd"))
    cmd = rec["/quad/cmd"]
    assert len(cmd) == good + bad
    assert np.array_equal(cmd.log_time, cmd.stamp)
    assert np.isnan(cmd["u"][:, 0]).sum() == len(range(1, 100, 8)), "NaN commands recorded"
    z = rec["/quad/pose"]["p"][:, 2]
    assert np.all(z == 0.0), "left the ground"
    print(f"[{backend}] test wall time {time.monotonic() - wall0:.2f} s")


# ---- reset ---------------------------------------------------------------------------------------


@with_backends
def test_commander_reset_returns_to_the_initial_state(start_node, dds_domain, backend):
    require_backend(backend)
    wall0 = time.monotonic()
    start = (0.5, -0.5, 0.0)
    node = start_node(params={"clock": "lockstep", "initial_state.position": list(start)})
    with Commander.connect("/quad", domain=dds_domain, backend=backend) as c:
        up = (start[0] + 1.0, start[1], 1.0)
        fly(c, Trajectory((Segment(start, up, 2.0), Segment(up, up, 0.5))))
        flown = c.state()
        assert flown.position[2] > 0.9, flown
        c.idle()  # reset keeps the last command: motors off first
        msg = c.reset()
        tick = c.tick
        assert c.step(1) == tick + 1
        s = c.state()
        print(f"[{backend}] reset at tick {tick} ({msg!r}): flown {flown.position} -> {s.position}")
        assert s.position == start and s.orientation == (1.0, 0.0, 0.0, 0.0), s
        assert s.velocity == (0.0, 0.0, 0.0) and s.body_rates == (0.0, 0.0, 0.0), s
        assert is_landed(s)
        # And it flies again from there.
        fly(c, Trajectory((Segment(start, (start[0], start[1], 0.5), 1.5),)))
        assert abs(c.state().position[2] - 0.5) < 0.05
    summary = node.stop()
    assert summary.resets == 1, summary.text
    stats = recording_metadata(node.record)["quadsim.stats"]
    assert stats["reset_ticks"] == str(tick), stats
    print(f"[{backend}] test wall time {time.monotonic() - wall0:.2f} s")


# ---- the recording, two readers ------------------------------------------------------------------


@with_backends
def test_commander_session_recording_reads_with_mcap_and_rosbags(start_node, dds_domain, backend):
    require_backend(backend)
    wall0 = time.monotonic()
    node = start_node(params={"clock": "lockstep"})
    with Commander.connect("/quad", domain=dds_domain, backend=backend) as c:
        fly(c, Trajectory((Segment((0, 0, 0), (0, 0, 1.0), 1.5),)))
        c.backend.send(int(Mode.RATES), (math.nan, 0.0, 0.0, 0.0), c.stamp_ns(), "raw nan")
        c.step(10)
        c.mixer(9.81, 0.0, 0.0, 0.0)
        c.step(10)
        c.idle()
        c.reset()
        c.step(10)
        sent = c.sent + 1
        final = c.pose()
    summary = node.stop()

    # Reader 1: mcap + mcap-ros2-support (conftest's decoding).
    by_mcap = read_mcap(node.record)
    cmd = by_mcap["/quad/cmd"]
    assert len(cmd) == sent == summary.accepted + summary.rejected
    assert summary.rejected == 1, summary.text
    assert np.isnan(cmd["u"][:, 0]).sum() == 1
    assert by_mcap["/quad/pose"].log_time[-1] == final.stamp_ns
    assert tuple(by_mcap["/quad/pose"]["p"][-1]) == final.position
    # Reader 2: rosbags, Jazzy typestore + quadsim_msgs/msg/Command from the package's .msg.
    pytest.importorskip(
        "rosbags", reason="rosbags not importable: pip install it (tests/python/requirements.txt)"
    )
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    typestore = get_typestore(Stores.ROS2_JAZZY)
    msg_file = Path(REPO) / "msg" / "msg" / "Command.msg"
    typestore.register(get_types_from_msg(msg_file.read_text(), "quadsim_msgs/msg/Command"))
    counts: dict[str, int] = {}
    commands, last_pose = [], None
    with AnyReader([node.record], default_typestore=typestore) as reader:
        conns = {c.topic: c for c in reader.connections}
        assert conns["/quad/cmd"].msgtype == "quadsim_msgs/msg/Command"
        for conn, log_time, raw in reader.messages():
            counts[conn.topic] = counts.get(conn.topic, 0) + 1
            if conn.topic == "/quad/cmd":
                ours = typestore.deserialize_cdr(raw, "quadsim_msgs/msg/Command")
                theirs = reader.deserialize(raw, conn.msgtype)  # from the file's schema
                assert ours.mode == theirs.mode and np.array_equal(ours.u, theirs.u, equal_nan=True)
                commands.append((log_time, ours))
            elif conn.topic == "/quad/pose":
                last_pose = (log_time, reader.deserialize(raw, conn.msgtype))
        msgcounts = {c.topic: c.msgcount for c in reader.connections}
    assert counts == {t: n for t, n in msgcounts.items() if n}
    assert ours.MODE_RATES == 0 and ours.MODE_MIXER == 1 and ours.MODE_MOTORS == 2
    # The two readers agree.
    assert len(commands) == len(cmd)
    np.testing.assert_array_equal([t for t, _ in commands], cmd.log_time)
    np.testing.assert_array_equal([m.mode for _, m in commands], cmd["mode"][:, 0])
    np.testing.assert_array_equal(np.array([m.u for _, m in commands]), cmd["u"])  # NaN == NaN
    for topic in ("/quad/pose", "/quad/twist", "/quad/odom", "/quad/imu"):
        assert counts[topic] == len(by_mcap[topic]) == summary.ticks + 1, topic
    t_last, p_last = last_pose
    assert t_last == by_mcap["/quad/pose"].log_time[-1] == final.stamp_ns
    got = (p_last.pose.position.x, p_last.pose.position.y, p_last.pose.position.z)
    assert got == tuple(by_mcap["/quad/pose"]["p"][-1]) == final.position
    print(
        f"[{backend}] recording: {sum(counts.values())} messages on {len(counts)} topics; both "
        f"readers agree on {len(commands)} commands; wall time {time.monotonic() - wall0:.2f} s"
    )


# ---- clear errors --------------------------------------------------------------------------------


@with_backends
def test_commander_errors_are_clear(start_node, dds_domain, backend):
    """No node: connect times out naming what is missing. A realtime node: ``step()`` refuses
    (the node answers success = false), ``wait_for`` times out, stamps are wall-clock times."""
    require_backend(backend)
    wall0 = time.monotonic()
    with pytest.raises(TimeoutError, match=r"node /nobody/quadsim on domain \d+ not ready"):
        Commander.connect("/nobody", domain=dds_domain, backend=backend, timeout=1.0)
    node = start_node(params={"initial_state.position": [0.0, 0.0, 0.0]}, record=False)
    with Commander.connect("quad/", domain=dds_domain, backend=backend) as c:
        assert c.namespace == "/quad"
        with pytest.raises(RuntimeError, match="not in lockstep"):
            c.step(5)
        assert c.tick is None
        pose = c.wait_for(c.pose, timeout=5.0, what="a pose")
        assert abs(pose.stamp_ns - time.time_ns()) < 5 * 10**9  # realtime: epoch stamps
        with pytest.raises(TimeoutError, match="waiting for the moon"):
            c.wait_for(lambda: c.pose().position[2] > 100.0, timeout=0.2, what="the moon")
        with pytest.raises(ValueError):
            c.step(-1)
    node.stop()
    print(f"[{backend}] test wall time {time.monotonic() - wall0:.2f} s")
