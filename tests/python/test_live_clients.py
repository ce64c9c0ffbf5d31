"""Which clients the live view (`quadsim run --live`) serves, and what it logs about them: a
client of the classic subprotocol ``foxglove.websocket.v1`` (Foxglove Studio, Lichtblick before
Dec 2025) and one of ``foxglove.sdk.v1`` both receive the vehicle's poses, and so does Foxglove's
own client library (``@foxglove/ws-protocol``, tests/ws_protocol); a client offering only an
unknown subprotocol is refused with a WARN line that says why, and no ERROR; clients that reset
their connection, close their socket without a Close frame (or before the handshake) or are
killed leave no ERROR or WARN line; ``/clock`` is advertised in lockstep mode, where the node
publishes it, and not in real time, where it does not."""

from __future__ import annotations

import base64
import itertools
import json
import math
import re
import signal
import socket
import struct
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest
from websockets.exceptions import InvalidStatus

from foxglove_ws import CLASSIC_V1, SDK_V1, Channel, FoxgloveClient, decode_cdr, live_url

WS_PROTOCOL = Path(__file__).resolve().parents[1] / "ws_protocol"
SERVED = "foxglove.sdk.v1.1, foxglove.sdk.v1, foxglove.websocket.v1"
# Gliding along +x at 1.5 m/s (and up), hovering: every pose differs from the one before.
MOVING = {
    "command.initial": "hover",
    "initial_state.position": [0.0, 0.0, 2.0],
    "initial_state.velocity": [1.5, 0.0, 0.4],
}
STATE = ["/quad/pose", "/quad/twist", "/quad/odom", "/quad/imu"]
# The node's default log filter, with the live view's server at debug level.
DEBUG_LOG = (
    "warn,quadsim=info,rustdds::network::udp_sender=error,"
    "rustdds::dds::with_key::datawriter=error,ros2_client::distributions=error,foxglove=debug"
)


def error_lines(text: str) -> list[str]:
    return [line for line in text.splitlines() if re.search(r"\bERROR\b", line)]


def check_poses(poses: list[tuple[int, Any]], who: str) -> None:
    """About 1 kHz of PoseStamped for ~1.5 s, in order, unit quaternions, moving along +x at the
    initial 1.5 m/s."""
    assert len(poses) > 700, (who, len(poses))
    stamps = [t for t, _ in poses]
    assert stamps == sorted(set(stamps)), who
    for _, p in poses:
        q = p.pose.orientation
        assert abs(math.sqrt(q.w**2 + q.x**2 + q.y**2 + q.z**2) - 1.0) < 1e-6, (who, q)
        assert p.header.frame_id, who
    (t0, first), (t1, last) = poses[0], poses[-1]
    dx = last.pose.position.x - first.pose.position.x
    speed = dx / ((t1 - t0) * 1e-9)
    assert 1.0 < speed < 2.0, (who, speed)
    assert 1.5 < last.pose.position.z < 5.0, (who, last.pose.position)
    xs = [p.pose.position.x for _, p in poses]
    assert all(b > a for a, b in itertools.pairwise(xs)), f"{who}: a pose that did not move on"


def test_classic_and_sdk_clients_both_receive_poses(start_node):
    node = start_node(record=False, params=MOVING, extra_args=("--live", "127.0.0.1:0"))
    url = live_url(node)
    clients = {p: FoxgloveClient(url, subprotocols=[p]).connect() for p in (CLASSIC_V1, SDK_V1)}
    # Offering both: the SDK's name is chosen, whatever the order.
    both = FoxgloveClient(url, subprotocols=[CLASSIC_V1, SDK_V1]).connect()
    try:
        for p, c in clients.items():
            assert c.subprotocol == p
            c.wait_for_channels(["/quad/pose"])
            c.subscribe("/quad/pose")
        assert both.subprotocol == SDK_V1
        end = time.monotonic() + 1.5
        while time.monotonic() < end:
            for c in clients.values():
                c.pump(0.02)
    finally:
        for c in (*clients.values(), both):
            c.close()
    node.stop()
    for p, c in clients.items():
        ch = c.channels["/quad/pose"]
        assert ch.schema_name == "geometry_msgs/msg/PoseStamped", (p, ch)
        check_poses(c.decoded("/quad/pose"), p)
    # The two got the same bytes at the same stamps.
    classic, sdk = (dict(clients[p].received["/quad/pose"]) for p in (CLASSIC_V1, SDK_V1))
    common = classic.keys() & sdk.keys()
    assert len(common) > 500 and all(classic[t] == sdk[t] for t in common)
    assert not error_lines(node.stderr()), node.describe()


def ws_protocol_client(url: str, seconds: float, *topics: str) -> list[dict[str, Any]]:
    """Runs tests/ws_protocol/client.mjs (``@foxglove/ws-protocol``) against ``url``: its events."""
    if not (WS_PROTOCOL / "node_modules" / "@foxglove" / "ws-protocol").is_dir():
        pytest.fail("no @foxglove/ws-protocol: run tests/ws_protocol/build (tests/run does)")
    r = subprocess.run(
        ["node", str(WS_PROTOCOL / "client.mjs"), url, str(seconds), *topics],
        capture_output=True,
        text=True,
        timeout=30,
        cwd=WS_PROTOCOL,
    )
    assert r.returncode == 0, r.stderr
    return [json.loads(line) for line in r.stdout.splitlines()]


def test_foxglove_ws_protocol_client_receives_poses(start_node):
    node = start_node(record=False, params=MOVING, extra_args=("--live", "127.0.0.1:0"))
    events = ws_protocol_client(live_url(node), 1.5, "/quad/pose")
    node.stop()
    kinds = [e["event"] for e in events]
    assert [e for e in events if e["event"] == "error"] == [], events[:5]
    assert kinds[0] == "open" and events[0]["protocol"] == CLASSIC_V1, events[:2]
    assert kinds[-1] == "close", kinds[-3:]
    info = next(e["info"] for e in events if e["event"] == "serverInfo")
    assert info["name"] == "quadsim", info
    advertised = {c["topic"]: c for e in events if e["event"] == "advertise" for c in e["channels"]}
    c = advertised["/quad/pose"]
    channel = Channel(
        c["id"], c["topic"], c["encoding"], c["schemaName"], c["schema"], c["schemaEncoding"]
    )
    got = [
        (int(e["timestamp"]), base64.b64decode(e["data"]))
        for e in events
        if e["event"] == "message" and e["topic"] == "/quad/pose"
    ]
    check_poses(decode_cdr(channel, got), "@foxglove/ws-protocol")
    assert not error_lines(node.stderr()), node.describe()


def wait_for_line(node, pattern: str, timeout: float = 5.0) -> str:
    end = time.monotonic() + timeout
    while not (m := re.search(pattern, node.stderr(), re.MULTILINE)):
        assert time.monotonic() < end, f"no line matching {pattern!r}\n{node.describe()}"
        time.sleep(0.05)
    return m.group(0)


def test_an_unknown_subprotocol_is_refused_with_a_warning_that_says_why(start_node):
    node = start_node(record=False, extra_args=("--live", "127.0.0.1:0"))
    url = live_url(node)
    with pytest.raises(InvalidStatus) as refused:
        FoxgloveClient(url, subprotocols=["x.unknown.v1", "foxglove.sdk.v2"]).connect()
    assert refused.value.response.status_code == 400
    assert SERVED in refused.value.response.body.decode()
    line = wait_for_line(node, r"^.*refused: it offered .*$")
    assert re.fullmatch(
        r"\[\S+ WARN +foxglove::websocket::server\] Dropping client 127\.0\.0\.1:\d+: refused: it "
        rf'offered "x\.unknown\.v1", "foxglove\.sdk\.v2" \(this server speaks {re.escape(SERVED)}\)',
        line,
    ), line
    # No subprotocol at all: refused too, and said so.
    with pytest.raises(InvalidStatus):
        FoxgloveClient(url, subprotocols=[]).connect()
    wait_for_line(node, r"WARN .* refused: it offered no subprotocol \(this server speaks")
    # The server goes on serving.
    good = FoxgloveClient(url).connect()
    good.wait_for_channels(["/quad/pose"])
    good.subscribe("/quad/pose")
    good.pump(0.5)
    good.close()
    node.stop()
    assert len(good.received["/quad/pose"]) > 200
    assert not error_lines(node.stderr()), node.describe()


KILLED_CLIENT = """
import sys, time
sys.path.insert(0, sys.argv[2])
from foxglove_ws import FoxgloveClient
c = FoxgloveClient(sys.argv[1]).connect()
c.wait_for_channels(sys.argv[3:])
c.subscribe(*sys.argv[3:])
print("subscribed", flush=True)
time.sleep(60)  # reads nothing more: killed with its receive buffer full
"""


def subscribed_client(url: str) -> FoxgloveClient:
    c = FoxgloveClient(url).connect()
    c.wait_for_channels(STATE)
    c.subscribe(*STATE)
    c.pump(0.2)
    return c


def test_clients_that_go_away_abruptly_leave_no_error(start_node, monkeypatch):
    monkeypatch.setenv("RUST_LOG", DEBUG_LOG)
    node = start_node(record=False, extra_args=("--live", "127.0.0.1:0"))
    url = live_url(node)
    good = subscribed_client(url)
    # 1. A reset connection (RST: SO_LINGER 0), in the middle of 4 kHz of messages.
    reset = subscribed_client(url)
    assert reset.ws is not None
    reset.ws.socket.setsockopt(socket.SOL_SOCKET, socket.SO_LINGER, struct.pack("ii", 1, 0))
    reset.ws.socket.close()
    # 2. A socket closed without a Close frame (FIN).
    closed = subscribed_client(url)
    assert closed.ws is not None
    closed.ws.socket.shutdown(socket.SHUT_RDWR)
    closed.ws.socket.close()
    # 3. A viewer killed (SIGKILL) while subscribed.
    killed = subprocess.Popen(
        [sys.executable, "-c", KILLED_CLIENT, url, str(Path(__file__).parent), *STATE],
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        assert killed.stdout is not None and killed.stdout.readline().strip() == "subscribed"
        time.sleep(0.3)
        killed.send_signal(signal.SIGKILL)
        killed.wait(5)
    finally:
        killed.kill()
    # 4. A TCP connection closed before its handshake (a port probe), and one half-way through.
    host, port = url.removeprefix("ws://").rsplit(":", 1)
    socket.create_connection((host, int(port)), timeout=5).close()
    with socket.create_connection((host, int(port)), timeout=5) as half:
        half.sendall(b"GET / HTTP/1.1\r\nHost: quadsim\r\nUpgrade: websocket\r\n")
    end = time.monotonic() + 1.5
    while time.monotonic() < end:
        good.pump(0.05)
    good.close()
    node.stop()
    err = node.stderr()
    assert len(good.received["/quad/pose"]) > 1000
    # Each went away, seen by the server (at debug level), and not one error or warning of it.
    gone = re.findall(r"DEBUG +foxglove\S*\] Client \S+ went away", err)
    assert len(gone) >= 3, node.describe()
    assert not error_lines(err), node.describe()
    assert not re.findall(r"WARN +foxglove", err), node.describe()


def advertised(node, seconds: float = 0.5) -> dict[str, Channel]:
    c = FoxgloveClient(live_url(node)).connect()
    c.wait_for_channels(["/quad/pose", "/diagnostics"])
    c.pump(seconds)
    c.close()
    return c.channels


def test_clock_is_advertised_only_where_it_is_published(start_node):
    realtime = start_node(record=False, extra_args=("--live", "127.0.0.1:0"), name="realtime")
    channels = advertised(realtime)
    realtime.stop()
    assert "/clock" not in channels and "/tf" in channels, sorted(channels)

    lockstep = start_node(
        record=False, params={"clock": "lockstep"}, extra_args=("--live", "127.0.0.1:0")
    )
    channels = advertised(lockstep)
    lockstep.stop()
    assert channels["/clock"].schema_name == "rosgraph_msgs/msg/Clock", sorted(channels)
