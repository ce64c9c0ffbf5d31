"""The live view (`quadsim run --live`, `quadsim replay --live`) from the outside, with an
independent Foxglove WebSocket protocol client (foxglove_ws.py, on the `websockets` package):
the channels and their ROS 2 schemas, ≥ 99 % of /quad/pose for 5 s with the recording's bytes at
the same stamps, the scene, the latched URDF for a late subscriber; garbage and unknown ops;
ten clients at once and a client that stops reading (its drops counted, the loop on time); bad
addresses failing before any DDS traffic; a recording served by replay at its own time."""

from __future__ import annotations

import json
import re
import socket
import subprocess
import time

import pytest

from conftest import SCENARIO_DIR, find_quadsim_bin, run_sim
from foxglove_ws import FoxgloveClient, live_url
from node_util import recorded_bytes, skipped_publications

SUMMARY = re.compile(
    r"live view: (\d+) messages served, (\d+) dropped at the handoff, (\d+) dropped for slow clients"
)
STATE_TYPES = {
    "/quad/pose": "geometry_msgs/msg/PoseStamped",
    "/quad/twist": "geometry_msgs/msg/TwistStamped",
    "/quad/odom": "nav_msgs/msg/Odometry",
    "/quad/imu": "sensor_msgs/msg/Imu",
    "/quad/cmd": "quadsim_msgs/msg/Command",
    "/quad/markers": "visualization_msgs/msg/MarkerArray",
    "/quad/robot_description": "std_msgs/msg/String",
    "/tf": "tf2_msgs/msg/TFMessage",
    "/diagnostics": "diagnostic_msgs/msg/DiagnosticArray",
}


def live_summary(text: str) -> tuple[int, int, int]:
    m = SUMMARY.search(text)
    assert m, text
    return int(m.group(1)), int(m.group(2)), int(m.group(3))


def test_a_client_lists_the_channels_and_gets_the_recorded_poses(start_node, tmp_path):
    node = start_node(extra_args=("--live", "127.0.0.1:0"))
    c = FoxgloveClient(live_url(node)).connect()
    try:
        c.wait_for_channels([*STATE_TYPES, "/quad/scene"])
        for topic, ty in STATE_TYPES.items():
            ch = c.channels[topic]
            assert (ch.schema_name, ch.encoding, ch.schema_encoding) == (ty, "cdr", "ros2msg")
        scene = c.channels["/quad/scene"]
        assert (scene.schema_name, scene.encoding) == ("foxglove.SceneUpdate", "protobuf")
        c.subscribe("/quad/pose", "/quad/scene", "/quad/markers")
        c.pump(5.0)
        # A late subscriber still gets the URDF (re-sent on subscribe, as a latched topic).
        c.subscribe("/quad/robot_description")
        c.pump(0.5)
    finally:
        c.close()
    summary = node.stop()
    msgs, schemas = recorded_bytes(node.record)
    for topic in STATE_TYPES:
        if topic in schemas:
            assert c.channels[topic].schema == schemas[topic], topic

    got = c.received["/quad/pose"]
    stamps = [t for t, _ in got]
    assert stamps == sorted(stamps)
    span = [t for t in msgs["/quad/pose"] if stamps[0] <= t <= stamps[-1]]
    assert len(got) >= 0.99 * len(span), (len(got), len(span))
    assert len(got) >= 0.99 * 5000 * 0.9, len(got)  # about 5 s at 1 kHz
    # The same bytes as the recording at the same stamps: the same values.
    assert all(msgs["/quad/pose"][t] == data for t, data in got)

    markers = c.received["/quad/markers"]
    assert 40 <= len(markers) <= 60, len(markers)  # 10 Hz
    assert all(msgs["/quad/markers"][t] == data for t, data in markers)
    # A scene per markers message: the two go out one after the other, so when the client
    # closes, the last of either may still be on its way.
    scenes = c.received["/quad/scene"]
    assert abs(len(scenes) - len(markers)) <= 1, (len(scenes), len(markers))
    assert len({t for t, _ in scenes} ^ {t for t, _ in markers}) <= 1
    assert {t for t, _ in scenes} <= set(msgs["/quad/markers"])
    (_, urdf), *_ = c.received["/quad/robot_description"]
    assert urdf == next(iter(msgs["/quad/robot_description"].values()))
    assert b"<robot" in urdf
    served, handoff, _ = live_summary(summary.text)
    assert served > 4 * len(got) and handoff == 0, summary.text


def test_garbage_and_unknown_ops_neither_crash_the_server_nor_stop_other_clients(start_node):
    node = start_node(extra_args=("--live", "127.0.0.1:0"))
    url = live_url(node)
    good = FoxgloveClient(url).connect()
    good.wait_for_channels(["/quad/pose"])
    good.subscribe("/quad/pose")
    bad_frames: list[str | bytes] = [
        "not json at all",
        json.dumps({"op": "no_such_op"}),
        json.dumps({"op": "subscribe", "subscriptions": [{"id": 7, "channelId": 999999}]}),
        json.dumps({"op": "unsubscribe", "subscriptionIds": [12345]}),
        json.dumps({"op": "subscribe"}),
        b"\x02" + b"\xff" * 64,
        b"",
    ]
    answered = 0
    for frame in bad_frames:
        bad = FoxgloveClient(url).connect()
        bad.wait_for_channels(["/quad/pose"])
        try:
            bad.send_raw(frame)
            bad.pump(0.3)
            answered += bool(bad.statuses)
        except Exception:  # noqa: BLE001, S110 (dropped by the server: allowed)
            pass
        finally:
            bad.close()
    good.pump(1.0)
    good.close()
    assert answered >= 3, "the server answers bad requests with status messages"
    assert len(good.received["/quad/pose"]) > 1000
    summary = node.stop()
    assert summary.ticks > 0
    assert node.proc.returncode == 0, node.describe()


def test_ten_clients_and_a_stalled_one_leave_the_loop_on_time(start_node):
    node = start_node(extra_args=("--live", "127.0.0.1:0"))
    url = live_url(node)
    clients = [FoxgloveClient(url).connect() for _ in range(10)]
    for c in clients:
        c.wait_for_channels(list(STATE_TYPES))
        c.subscribe(*STATE_TYPES)
    # One more subscribes to everything, then never reads again: its outbox fills and drops.
    stalled = FoxgloveClient(url).connect()
    stalled.wait_for_channels(list(STATE_TYPES))
    stalled.subscribe(*STATE_TYPES)
    end = time.monotonic() + 5.0
    while time.monotonic() < end:
        for c in clients:
            c.pump(0.02)
    for c in clients:
        c.close()
    summary = node.stop()
    stalled.close()
    served, handoff, client_dropped = live_summary(summary.text)
    assert client_dropped > 1000, summary.text  # the stalled client's losses are counted
    # Every client still got most poses (the machine is shared: drops are counted, not a stall).
    for c in clients:
        assert len(c.received.get("/quad/pose", [])) > 2500, summary.text
    # The loop kept its rate: what it could not publish on time is counted (bounded on a
    # shared machine), and every tick ran.
    assert skipped_publications(summary.text) <= 0.1 * summary.ticks, summary.text
    assert summary.ticks >= 5000
    print(f"live: served {served}, handoff drops {handoff}, slow-client drops {client_dropped}")


def test_bad_live_addresses_fail_before_dds(quadsim_bin, dds_domain):
    def run(*args: str) -> subprocess.CompletedProcess:
        return subprocess.run(
            [str(quadsim_bin), "run", "--no-record", "--duration", "0.5", *args],
            capture_output=True,
            text=True,
            timeout=30,
            env={"ROS_DOMAIN_ID": str(dds_domain), "PATH": "/usr/bin:/bin"},
        )

    r = run("--live", "127.0.0.1:notaport")
    assert r.returncode != 0 and "live.address" in r.stderr and "port" in r.stderr, r.stderr
    assert "up on domain" not in r.stderr
    taken = socket.socket()
    taken.bind(("127.0.0.1", 0))
    taken.listen()
    port = taken.getsockname()[1]
    try:
        r = run("--live", f"127.0.0.1:{port}")
    finally:
        taken.close()
    assert r.returncode != 0 and "cannot listen on" in r.stderr, r.stderr
    assert "up on domain" not in r.stderr
    r = run("--ros-args", "-p", "live.enabled:=true", "-p", "live.address:=nohost")
    assert r.returncode != 0 and "live.address" in r.stderr, r.stderr


def test_listening_beyond_loopback_warns(start_node):
    node = start_node(extra_args=("--live", "0.0.0.0:0"))
    assert "anyone who can reach this address can watch" in node.stderr(), node.describe()
    node.stop()


def test_replay_serves_a_recording_at_its_own_time(tmp_path, dds_domain):
    mcap_path, _ = run_sim(tmp_path, SCENARIO_DIR / "seed_yaw.yaml")
    msgs, _ = recorded_bytes(mcap_path)
    quadsim = find_quadsim_bin()
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    p = subprocess.Popen(
        [
            str(quadsim),
            "replay",
            str(mcap_path),
            "--rate",
            "4",
            "--topics",
            "/quad/pose",
            "--live",
            f"127.0.0.1:{port}",
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env={"ROS_DOMAIN_ID": str(dds_domain), "PATH": "/usr/bin:/bin"},
    )
    try:
        c = FoxgloveClient(f"ws://127.0.0.1:{port}").connect()
        c.wait_for_channels(["/quad/pose"])
        c.subscribe("/quad/pose")
        c.pump(1.5)
        c.close()
        out, err = p.communicate(timeout=30)
    finally:
        p.kill()
    assert p.returncode == 0, err
    got = c.received["/quad/pose"]
    assert len(got) > 1000
    # Log times are the recording's (sim time from 0), the bytes its own.
    assert all(msgs["/quad/pose"][t] == data for t, data in got)
    assert got[-1][0] < 10_000_000_000
    assert live_summary(out)[0] >= len(got)


if __name__ == "__main__":
    pytest.main([__file__, "-v"])


def test_a_fleet_is_served_vehicle_by_vehicle_with_one_scene(start_node):
    node = start_node(params={"fleet.count": 3}, extra_args=("--live", "127.0.0.1:0"))
    c = FoxgloveClient(live_url(node)).connect()
    try:
        vehicles = [f"/quad{i}/{t}" for i in range(3) for t in ("pose", "twist", "odom", "imu")]
        c.wait_for_channels([*vehicles, "/markers", "/scene", "/robot_description", "/tf"])
        c.subscribe("/quad2/pose", "/robot_description", "/scene")
        c.pump(1.5)
    finally:
        c.close()
    node.stop()
    assert len(c.received["/quad2/pose"]) > 1000
    urdf = c.received["/robot_description"][0][1]
    assert urdf.count(b'type="floating"') == 3 and b"quad2/base_link" in urdf
    assert c.received["/scene"], "no scene"
