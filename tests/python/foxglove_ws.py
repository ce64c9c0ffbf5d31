"""A small client of the Foxglove WebSocket protocol, written from the protocol's spec
(github.com/foxglove/ws-protocol, docs/spec.md) on the `websockets` package, independent of
quadsim's server and of the Foxglove SDK: the server's ``serverInfo`` and ``advertise``
messages (JSON text), ``subscribe``/``unsubscribe`` (JSON text), and binary ``Message Data``
frames (opcode 0x01: uint32 subscription id, uint64 log time [ns], payload; little endian)."""

from __future__ import annotations

import json
import re
import struct
import time
from dataclasses import dataclass, field
from typing import Any

from websockets.sync.client import ClientConnection, connect

SUBPROTOCOLS = ["foxglove.sdk.v1"]
LIVE = re.compile(r"live view on ws://(\S+)")
MESSAGE_DATA = 0x01


@dataclass
class Channel:
    id: int
    topic: str
    encoding: str
    schema_name: str
    schema: str
    schema_encoding: str


@dataclass
class FoxgloveClient:
    """Connected to ``url``: ``channels`` by topic once advertised, received messages per
    topic as (log_time_ns, payload bytes)."""

    url: str
    ws: ClientConnection | None = None
    server_info: dict[str, Any] = field(default_factory=dict)
    channels: dict[str, Channel] = field(default_factory=dict)
    subscriptions: dict[int, str] = field(default_factory=dict)
    received: dict[str, list[tuple[int, bytes]]] = field(default_factory=dict)
    statuses: list[dict[str, Any]] = field(default_factory=list)
    _next_sub: int = 1

    def connect(self, timeout: float = 10.0) -> FoxgloveClient:
        deadline = time.monotonic() + timeout
        while True:
            try:
                conn = connect(self.url, subprotocols=SUBPROTOCOLS, open_timeout=2, max_size=None)
                self.ws = conn.__enter__()
                break
            except OSError:
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.1)
        return self

    def close(self) -> None:
        if self.ws is not None:
            self.ws.close()
            self.ws = None

    def _handle(self, frame: str | bytes) -> None:
        if isinstance(frame, str):
            msg = json.loads(frame)
            op = msg.get("op")
            if op == "serverInfo":
                self.server_info = msg
            elif op == "advertise":
                for c in msg["channels"]:
                    self.channels[c["topic"]] = Channel(
                        c["id"],
                        c["topic"],
                        c["encoding"],
                        c["schemaName"],
                        c.get("schema", ""),
                        c.get("schemaEncoding", ""),
                    )
            elif op == "status":
                self.statuses.append(msg)
            return
        if frame and frame[0] == MESSAGE_DATA:
            sub, t = struct.unpack_from("<IQ", frame, 1)
            topic = self.subscriptions.get(sub)
            if topic is not None:
                self.received.setdefault(topic, []).append((t, bytes(frame[13:])))

    def pump(self, seconds: float) -> None:
        """Reads and handles frames for ``seconds``."""
        assert self.ws is not None
        end = time.monotonic() + seconds
        while (left := end - time.monotonic()) > 0:
            try:
                self._handle(self.ws.recv(timeout=left))
            except TimeoutError:
                return

    def wait_for_channels(self, topics: list[str], timeout: float = 10.0) -> None:
        end = time.monotonic() + timeout
        while not all(t in self.channels for t in topics):
            assert time.monotonic() < end, f"not advertised: {topics} (have {list(self.channels)})"
            self.pump(0.1)

    def subscribe(self, *topics: str) -> None:
        assert self.ws is not None
        subs = []
        for t in topics:
            sid = self._next_sub
            self._next_sub += 1
            self.subscriptions[sid] = t
            subs.append({"id": sid, "channelId": self.channels[t].id})
        self.ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))

    def send_raw(self, frame: str | bytes) -> None:
        assert self.ws is not None
        self.ws.send(frame)


def live_url(node) -> str:
    """The live view's URL, from a running node's log (`live view on ws://HOST:PORT`)."""
    m = LIVE.search(node.stderr())
    assert m, node.describe()
    return f"ws://{m.group(1)}"
