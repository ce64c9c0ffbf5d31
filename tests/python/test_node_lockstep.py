"""End to end, lockstep: ``~/step`` advances exactly the ticks asked for (one pose each, 1 ms
apart, /clock and the reply agreeing), ``~/reset`` puts the vehicle back, and the recording keeps
every tick."""

from __future__ import annotations

import math
import time

from quadsim_commander.dds_types import PoseStamped_, TwistStamped_

from node_util import NOISE_OFF, NS_PER_MS, read_recording, stamp_ns, yaw
from quadsim_dds.types import Clock_

LOCKSTEP = {**NOISE_OFF, "clock": "lockstep"}


def test_node_lockstep_step_advances_exactly_the_ticks_asked(start_node, make_peer):
    node = start_node(params=LOCKSTEP)
    peer = make_peer()
    poses = peer.subscribe("pose", PoseStamped_)
    twists = peer.subscribe("twist", TwistStamped_)
    clock = peer.subscribe("/clock", Clock_, reliable=False)  # the node's /clock is best-effort
    first = peer.step(1)
    assert first.success and first.tick == 1, first
    assert peer.wait_for(lambda: len(poses) >= 1 and len(twists) >= 1, 2), "no pose after step(1)"
    time.sleep(0.1)
    assert len(poses) == 1 and stamp_ns(poses.latest()) == 1 * NS_PER_MS, poses.values()
    for c in (poses, twists, clock):
        c.clear()

    t0 = time.monotonic()
    rep = peer.step(1000, timeout=10)
    took = time.monotonic() - t0
    assert rep.success and rep.tick == 1001, rep
    # The reply comes after the step's last pose was handed to DDS; wait for delivery, then
    # check that nothing more comes: time stands still between steps.
    assert peer.wait_for(lambda: len(poses) >= 1000 and len(twists) >= 1000, 3), (
        len(poses),
        len(twists),
    )
    time.sleep(0.3)
    stamps = [stamp_ns(p) for p in poses.values()]
    assert stamps == [(2 + i) * NS_PER_MS for i in range(1000)], (
        f"{len(stamps)} poses, first {stamps[:3]}, last {stamps[-3:]}"
    )
    assert [stamp_ns(t) for t in twists.values()] == stamps
    # /clock follows the ticks (best-effort, so some may drop; the newest is the reply's tick).
    assert peer.wait_for(
        lambda: clock.latest() is not None and clock.latest().clock.nanos() == rep.tick * NS_PER_MS,
        1,
    ), clock.latest()
    cl = [c.clock.nanos() for c in clock.values()]
    assert cl == sorted(set(cl)) and all(2 * NS_PER_MS <= t <= rep.tick * NS_PER_MS for t in cl)
    print(f"step(1000) took {took * 1e3:.1f} ms; /clock samples received {len(cl)}/1000")

    # And one more tick: one more pose.
    poses.clear()
    rep2 = peer.step(1)
    assert rep2.success and rep2.tick == 1002
    assert peer.wait_for(lambda: len(poses) >= 1, 2)
    time.sleep(0.1)
    assert [stamp_ns(p) for p in poses.values()] == [1002 * NS_PER_MS]
    summary = node.stop()
    assert summary.ticks == 1002, summary.text


def test_node_lockstep_recording_keeps_every_tick(start_node, make_peer):
    """Lockstep is for deterministic runs: its recording must not drop ticks, however fast the
    steps come (the loop may wait; time does not run while it does)."""
    node = start_node(params=LOCKSTEP)
    peer = make_peer()
    for _ in range(3):
        assert peer.step(1000, timeout=10).success
    summary = node.stop()
    rec = read_recording(node.record)
    pose_ticks = [rec.tick_of(t) for t, _ in rec.topic("/quad/pose")]
    assert rec.stats["recorder_dropped"] == "0", (
        f"recorder dropped {rec.stats['recorder_dropped']} messages in lockstep; "
        f"/quad/pose has {len(pose_ticks)} of {summary.ticks + 1} ticks\n{summary.text}"
    )
    assert pose_ticks == list(range(summary.ticks + 1)), summary.text


def test_node_reset_returns_the_vehicle_to_its_initial_state(start_node, make_peer):
    start = [0.5, -0.5, 0.0]  # on the ground
    node = start_node(params={**LOCKSTEP, "initial_state.position": start})
    peer = make_peer()
    poses = peer.state("pose")
    twists = peer.state("twist")
    assert peer.wait_command_matched()
    # Fly: climb at 15 m/s² collective while yawing at 0.5 rad/s (resent before each step so
    # that none is lost to discovery).
    for _ in range(5):
        peer.send_rates([15.0, 0.0, 0.0, 0.5])
        time.sleep(0.01)
        assert peer.step(100).success
    assert peer.wait_for(lambda: len(poses) and stamp_ns(poses.latest()) == 500 * NS_PER_MS, 2)
    flown = poses.latest().pose
    assert flown.position.z > 0.5 and yaw(flown.orientation) > 0.1, flown

    # Motors off, reset, one tick: back at the initial state (on the ground, at rest).
    peer.send_motors([0.0, 0.0, 0.0, 0.0])
    time.sleep(0.01)
    rep = peer.call_reset(timeout=5)
    assert rep.success, rep
    assert peer.step(1).tick == 501
    assert peer.wait_for(lambda: stamp_ns(poses.latest()) == 501 * NS_PER_MS, 2)
    p, tw = poses.latest().pose, twists.latest().twist
    got = [p.position.x, p.position.y, p.position.z]
    assert all(math.isclose(a, b, abs_tol=1e-9) for a, b in zip(got, start)), (got, flown)
    q = p.orientation
    assert math.isclose(q.w, 1.0, abs_tol=1e-12) and max(abs(q.x), abs(q.y), abs(q.z)) < 1e-12, q
    v = [tw.linear.x, tw.linear.y, tw.linear.z, tw.angular.x, tw.angular.y, tw.angular.z]
    assert max(abs(x) for x in v) < 1e-9, tw
    summary = node.stop()
    assert summary.resets == 1, summary.text
