"""A small client of the Foxglove WebSocket protocol, written from the protocol's spec
(github.com/foxglove/ws-protocol, docs/spec.md) on the `websockets` package, independent of
quadsim's server and of the Foxglove SDK: the server's ``serverInfo`` and ``advertise``
messages (JSON text), ``subscribe``/``unsubscribe`` (JSON text), and binary ``Message Data``
frames (opcode 0x01: uint32 subscription id, uint64 log time [ns], payload; little endian).
It offers ``foxglove.sdk.v1`` unless told otherwise (the protocol's classic name is
``foxglove.websocket.v1``), and decodes CDR payloads with the schema the server advertised."""

from __future__ import annotations

import json
import re
import struct
import time
from dataclasses import dataclass, field
from typing import Any

from mcap.records import Schema
from mcap_ros2.decoder import DecoderFactory
from websockets.sync.client import ClientConnection, connect

SDK_V1 = "foxglove.sdk.v1"
CLASSIC_V1 = "foxglove.websocket.v1"
SUBPROTOCOLS = [SDK_V1]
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
    """Connected to ``url`` offering ``subprotocols``: ``channels`` by topic once advertised,
    received messages per topic as (log_time_ns, payload bytes)."""

    url: str
    subprotocols: list[str] = field(default_factory=lambda: list(SUBPROTOCOLS))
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
                conn = connect(
                    self.url, subprotocols=self.subprotocols, open_timeout=2, max_size=None
                )
                self.ws = conn.__enter__()
                break
            except OSError:
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.1)
        return self

    @property
    def subprotocol(self) -> str | None:
        """The subprotocol the server chose."""
        assert self.ws is not None
        return self.ws.subprotocol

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

    def decoded(self, topic: str) -> list[tuple[int, Any]]:
        """The messages received on ``topic`` as (log_time_ns, message), decoded (CDR) with the
        ``ros2msg`` schema the server advertised for it."""
        return decode_cdr(self.channels[topic], self.received.get(topic, []))


def decode_cdr(channel: Channel, messages: list[tuple[int, bytes]]) -> list[tuple[int, Any]]:
    """``messages`` of ``channel`` (CDR, ``ros2msg`` schema) decoded with ``mcap_ros2``."""
    assert (channel.encoding, channel.schema_encoding) == ("cdr", "ros2msg"), channel
    schema = Schema(
        id=1, data=channel.schema.encode(), encoding="ros2msg", name=channel.schema_name
    )
    decode = DecoderFactory().decoder_for("cdr", schema)
    assert decode is not None, channel
    return [(t, decode(data)) for t, data in messages]


def live_url(node) -> str:
    """The live view's URL, from a running node's log (`live view on ws://HOST:PORT`)."""
    m = LIVE.search(node.stderr())
    assert m, node.describe()
    return f"ws://{m.group(1)}"
