"""End to end with a second DDS stack: a Fast DDS 2.9 C++ peer (Jazzy's default RMW is Fast DDS).

``tests/fastdds/quadsim_fastdds_peer`` (built by ``tests/fastdds/build`` from fastddsgen types of
rosidl-style IDL) subscribes to ``rt/quad/pose`` (a reliable and a best-effort reader) and
``rt/quad/imu`` (reliable), rclcpp's default QoS, and publishes ``rt/quad/cmd`` (reliable, like
rclcpp). One run checks both directions against the node's own recording:

* node -> peer: of the poses and IMU samples that the node recorded for the ticks it published
  during the peer's 5 s window, >= 99 % arrived, each equal (bit for bit) to the recorded
  message, stamps strictly increasing on the 1 ms grid, frames right, hover at z = 2 m before
  the first command.
* peer -> node: the commands the peer sent are in the recording, all accepted, and the vehicle
  does what they say (yaw rate 1 rad/s, then a 12 m/s² climb), seen both in the recording and in
  the poses that came back to the peer.

A second test runs the peer's fleet mode (``--fleet 3``) against a node flying three vehicles: it
sees every vehicle's pose, twist, odom and imu, and what it counted agrees with the node's own
recording and publication count. The rates are printed, never asserted (they depend on the load).

The peer binary: ``$QUADSIM_FASTDDS_PEER``, else whatever ``tests/fastdds/build`` builds (fast
when up to date; it cannot install packages inside ``tests/isolated``, so ``tests/run`` builds it
first). A peer that cannot be built fails the test, never skips it.
"""

from __future__ import annotations

import csv
import json
import os
import subprocess
import time
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from fleet_reader import built_binary, run_fleet_reader
from node_util import (
    NOISE_OFF,
    NS_PER_MS,
    read_recording,
    skipped_publications,
    stamp_ns,
    yaw_rate_fit,
)

REPO = Path(__file__).resolve().parents[2]
BUILD_SCRIPT = REPO / "tests" / "fastdds" / "build"
PEER_ENV = "QUADSIM_FASTDDS_PEER"

WINDOW_S = 5.0
# The peer's command schedule, seconds after its window starts: hover (no command) first.
YAW_RATE = 1.0
CLIMB = 12.0
SCHEDULE = [
    (2.0, 3.5, 0, [9.81, 0.0, 0.0, YAW_RATE]),  # MODE_RATES: yaw at 1 rad/s
    (3.5, 5.0, 0, [CLIMB, 0.0, 0.0, 0.0]),  # MODE_RATES: climb at 12 m/s² collective
]
FRAME = "fastdds"
TYPES = {
    "pose": "geometry_msgs::msg::dds_::PoseStamped_",
    "imu": "sensor_msgs::msg::dds_::Imu_",
    "cmd": "quadsim_msgs::msg::dds_::Command_",
}


@pytest.fixture(scope="session")
def fastdds_peer() -> Path:
    """The Fast DDS peer binary; fails (never skips) when it is missing or does not build."""
    return built_binary(
        BUILD_SCRIPT, PEER_ENV, "the Fast DDS peer", "libfastrtps-dev and fastddsgen"
    )


def _read_dump(path: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(header stamps ns, arrival ns, values (N, 10)) of one reader's CSV, in arrival order."""
    stamps, recv, values = [], [], []
    with open(path, newline="") as f:
        for row in csv.DictReader(f):
            stamps.append(int(row["stamp_ns"]))
            recv.append(int(row["recv_ns"]))
            values.append([float(row[k]) for k in list(row)[3:]])
    return (
        np.array(stamps, dtype=np.int64),
        np.array(recv, dtype=np.int64),
        np.array(values, dtype=np.float64).reshape(-1, 10),
    )


def _pose_values(m) -> list[float]:
    p, q = m.pose.position, m.pose.orientation
    return [p.x, p.y, p.z, q.w, q.x, q.y, q.z]


def _imu_values(m) -> list[float]:
    q, w, a = m.orientation, m.angular_velocity, m.linear_acceleration
    return [q.w, q.x, q.y, q.z, w.x, w.y, w.z, a.x, a.y, a.z]


def _as_pose(stamp: int, v) -> SimpleNamespace:
    """A dump row as just enough of a PoseStamped for :func:`yaw_rate_fit`."""
    sec, nanosec = divmod(int(stamp), 1_000_000_000)
    q = SimpleNamespace(w=v[3], x=v[4], y=v[5], z=v[6])
    return SimpleNamespace(
        header=SimpleNamespace(stamp=SimpleNamespace(sec=sec, nanosec=nanosec)),
        pose=SimpleNamespace(orientation=q),
    )


def test_fastdds_peer_receives_state_at_1khz_and_commands_the_vehicle(
    fastdds_peer, start_node, tmp_path
):
    node = start_node(
        params={**NOISE_OFF, "initial_state.position": [0.0, 0.0, 2.0], "command.initial": "hover"}
    )
    dump = tmp_path / "fastdds"
    dump.mkdir()
    args = [str(fastdds_peer), "--duration", str(WINDOW_S), "--wait", "15", "--dump", str(dump)]
    args += ["--cmd-frame", FRAME, "--cmd-rate", "100"]
    for t0, t1, mode, u in SCHEDULE:
        args += ["--cmd", f"{t0}:{t1}:{mode}:{','.join(repr(x) for x in u)}"]
    env = dict(os.environ, ROS_DOMAIN_ID=str(node.domain_id))
    t_start = time.monotonic()
    res = subprocess.run(args, capture_output=True, text=True, timeout=60, env=env, cwd=tmp_path)
    peer_s = time.monotonic() - t_start
    summary = node.stop()
    skipped = skipped_publications(summary.text)
    assert skipped <= 0.1 * WINDOW_S * 1000, f"the loop stalled: {skipped} skipped\n{summary.text}"
    what = f"$ {' '.join(args)}\n--- stdout\n{res.stdout}\n--- stderr\n{res.stderr[-4000:]}"
    assert res.returncode == 0, f"Fast DDS peer exited {res.returncode}\n{what}\n{node.describe()}"
    out = json.loads(res.stdout.strip().splitlines()[-1])
    assert out["types"] == TYPES, out["types"]
    w0, w1 = out["window_start_ns"], out["window_end_ns"]  # the peer's wall clock
    rec = read_recording(node.record)
    cmd = out["cmd"]
    ours = [(t, m) for t, m in rec.topic("/quad/cmd") if m.header.frame_id == FRAME]
    assert ours, f"no command of the Fast DDS peer in the recording: {cmd}\n{summary.text}"

    # Two clocks: the window and the commands' stamps are the peer's wall clock; the node's
    # stamps (and log times) are its tick clock, which in real time runs a constant lag behind
    # the wall clock (the stamp offset is taken before the loop starts: 10-70 ms here). The
    # lag, from the writer's source timestamps (wall clock at publish), checked against the
    # commands (peer's stamp at send vs the tick that took them: the same within ~1 ms).
    with open(dump / "pose.csv", newline="") as f:
        src_stamp = [int(r["source_ns"]) - int(r["stamp_ns"]) for r in csv.DictReader(f)]
    lag = int(np.median(src_stamp))
    cmd_lag = int(np.median([stamp_ns(m) - t for t, m in ours]))
    print(
        f"fastdds peer: discovery {out['discovery_s']:.3f} s, ran {peer_s:.2f} s; window "
        f"{(w1 - w0) / 1e9:.3f} s; node stamps lag the wall clock by {lag / 1e6:.2f} ms "
        f"(commands: {cmd_lag / 1e6:.2f} ms)"
    )
    assert abs(lag - cmd_lag) < 5 * NS_PER_MS, (lag, cmd_lag)
    # The ticks the node published during the window, in its own stamps.
    s0, s1 = w0 - lag, w1 - lag

    recorded = {
        "pose": {stamp_ns(m): m for _, m in rec.topic("/quad/pose")},
        "imu": {stamp_ns(m): m for _, m in rec.topic("/quad/imu")},
    }
    extract = {"pose": _pose_values, "imu": _imu_values}
    frames = {"pose": "world", "imu": "base_link"}

    # ---- node -> Fast DDS peer: delivery, order, payload, frames ------------------------------
    report = {}
    data = {}
    for reader, topic, reliable in (
        ("pose", "pose", True),
        ("pose_best_effort", "pose", False),
        ("imu", "imu", True),
    ):
        stats = out[reader]
        stamps, recv, values = _read_dump(dump / f"{reader}.csv")
        data[reader] = (stamps, recv, values)
        assert len(stamps) == stats["count"], (reader, len(stamps), stats)
        assert stats["matched_writers"] == 1, (reader, stats)
        assert stats["frame_ids"] == [frames[topic]], (reader, stats["frame_ids"])
        # The denominator: every tick the node recorded in the window (it records every tick,
        # published or not, so a tick it failed to publish counts as lost here).
        window = sorted(t for t in recorded[topic] if s0 <= t < s1)
        assert len(window) >= (WINDOW_S - 0.1) * 1000, (
            f"the node recorded only {len(window)} {topic} ticks in the {WINDOW_S} s window"
        )
        got = set(stamps.tolist())
        delivered = len(got.intersection(window))
        # Ticks the node skipped publishing while the machine stalled it are not lost by DDS.
        ratio = delivered / max(1, len(window) - skipped)
        lat, tr = stats["latency_us"], stats["transport_latency_us"]
        report[reader] = (
            f"{delivered}/{len(window)} ({ratio:.2%}), {stats['gaps']} gaps, DDS hop p50 "
            f"{tr['p50']:.0f} us p99 {tr['p99']:.0f} us max {tr['max']:.0f} us, stamp->arrival "
            f"p50 {lat['p50']:.0f} us"
        )
        assert ratio >= 0.99, f"{reader}: {delivered} of {len(window)} {topic} ticks ({ratio:.2%})"
        # Order and grid: strictly increasing, 1 ms apart (a gap only where one was lost).
        steps = np.diff(stamps)
        assert np.all(steps > 0), f"{reader}: stamps not strictly increasing ({stats})"
        assert np.all(steps % NS_PER_MS == 0), f"{reader}: stamps off the 1 ms grid"
        in_win = (stamps >= s0) & (stamps < s1)
        steps_1ms = np.count_nonzero(np.diff(stamps[in_win]) == NS_PER_MS)
        assert steps_1ms >= 0.99 * (len(window) - 1 - 2 * skipped), (reader, steps_1ms, skipped)
        if reliable:
            assert stats["gaps"] <= 0.01 * len(window), (reader, stats)
        # Payload: each sample equals the recorded message at its stamp, bit for bit.
        not_recorded = [t for t in stamps.tolist() if t not in recorded[topic]]
        assert not not_recorded, f"{reader}: {len(not_recorded)} stamps not in the recording"
        n = len(extract[topic](next(iter(recorded[topic].values()))))
        for t, v in zip(stamps.tolist(), values):
            want = extract[topic](recorded[topic][t])
            assert list(v[:n]) == want, f"{reader} at {t}: got {list(v[:n])}, recorded {want}"
    print("delivery to Fast DDS:", json.dumps(report, indent=1))

    # ---- Fast DDS peer -> node: commands recorded, accepted, as sent --------------------------
    assert cmd["write_errors"] == 0 and cmd["matched_readers"] == 1, cmd
    assert cmd["matched_at_first_send"] == 1, f"node's cmd reader not matched at first send: {cmd}"
    print(f"commands: {cmd['sent']} sent by the Fast DDS peer, {len(ours)} recorded")
    print(summary.text)
    assert len(ours) >= 0.95 * cmd["sent"], f"{len(ours)} of {cmd['sent']} commands recorded"
    assert len(ours) <= cmd["sent"]
    assert summary.accepted == len(ours) and summary.rejected == 0, summary.text
    for _, m in ours:
        t = (stamp_ns(m) - w0) / 1e9
        want = [u for t0, t1, _, u in SCHEDULE if t0 <= t < t1]
        assert len(want) == 1, f"recorded command stamped {t:.4f} s into the window"
        assert (m.mode, list(m.u)) == (0, want[0]), (t, m)
        assert cmd["first_sent_ns"] <= stamp_ns(m) <= cmd["last_sent_ns"]
    # Where each phase began and ended on the node's clock: the ticks that took the commands.
    yaw_from = min(t for t, m in ours if list(m.u) == SCHEDULE[0][3])
    climb_from = min(t for t, m in ours if list(m.u) == SCHEDULE[1][3])
    climb_to = max(t for t, _ in ours)

    # Known state before the first command: hovering at (0, 0, 2), level, and the IMU's
    # specific force is +g along body z (REP-145).
    stamps, _, v = data["pose"]
    hover = (stamps >= s0) & (stamps < yaw_from)
    assert np.count_nonzero(hover) > 1900, np.count_nonzero(hover)
    assert np.all(np.abs(v[hover, 2] - 2.0) < 0.03), (v[hover, 2].min(), v[hover, 2].max())
    assert np.all(v[hover, 0:2] == 0.0) and np.all(v[hover, 3] == 1.0), "hover not level at x=y=0"
    istamps, _, iv = data["imu"]
    ihover = (istamps >= s0) & (istamps < yaw_from)
    assert np.all(np.abs(iv[ihover, 9] - 9.81) < 0.05), (iv[ihover, 9].min(), iv[ihover, 9].max())

    # The vehicle obeys: yaw rate 1 rad/s from 0.5 s after the yaw command (rate loop time
    # constant 0.1 s) to its end, in the recording and in what came back to the peer.
    y0, y1 = yaw_from + 500 * NS_PER_MS, climb_from
    rec_poses = [m for _, m in rec.topic("/quad/pose")]
    yaw_rec = yaw_rate_fit([m for m in rec_poses if y0 <= stamp_ns(m) < y1])
    sel = (stamps >= y0) & (stamps < y1)
    yaw_peer = yaw_rate_fit([_as_pose(t, row) for t, row in zip(stamps[sel], v[sel])])
    # The climb: 12 m/s² collective against g (and a little drag) lifts the vehicle > 1.5 m in
    # the last 1.3 s of the window; vertical speed about 3 m/s at its end.
    c0, c1 = climb_from + 200 * NS_PER_MS, climb_to
    z_rec = {stamp_ns(m): m.pose.position.z for m in rec_poses}
    vz = [m.twist.linear.z for _, m in rec.topic("/quad/twist") if c0 <= stamp_ns(m) < c1]
    climb = (stamps >= c0) & (stamps < c1)
    dz_peer = v[climb, 2][-1] - v[climb, 2][0]
    dz_rec = z_rec[max(t for t in z_rec if t < c1)] - z_rec[min(t for t in z_rec if t >= c0)]
    print(
        f"response: yaw rate {yaw_rec:.4f} rad/s (recorded), {yaw_peer:.4f} (Fast DDS poses); "
        f"climb dz {dz_rec:.3f} m (recorded), {dz_peer:.3f} m (Fast DDS poses), end vz "
        f"{vz[-1]:.3f} m/s"
    )
    assert abs(yaw_rec - YAW_RATE) < 0.05 * YAW_RATE, yaw_rec
    assert abs(yaw_peer - YAW_RATE) < 0.05 * YAW_RATE, yaw_peer
    assert dz_rec > 1.5 and dz_peer > 1.5, (dz_rec, dz_peer)
    assert 2.5 < vz[-1] < 3.5, vz[-1]
    assert np.all(np.diff(vz) > 0), "vertical speed did not rise throughout the climb"


FLEET_N = 3
FLEET_WINDOW_S = 3.0


def test_fastdds_peer_fleet_mode_sees_every_vehicles_state(fastdds_peer, start_node):
    out = run_fleet_reader(fastdds_peer, start_node, FLEET_N, FLEET_WINDOW_S, "Fast DDS")
    assert out["peer"] == "fastdds", out
