"""Helpers shared by the end-to-end node tests (test_node_*.py): reading a session recording
whole, comparing DDS samples with recorded messages, yaw from quaternions."""

from __future__ import annotations

import dataclasses
import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from mcap.exceptions import McapError
from mcap.reader import NonSeekingReader, make_reader
from mcap_ros2.decoder import DecoderFactory

NS_PER_MS = 1_000_000

# IMU noise off: what the node publishes is then the exact state.
NOISE_OFF: dict[str, float] = {
    "imu.gyro_noise_density": 0.0,
    "imu.gyro_bias_random_walk": 0.0,
    "imu.accel_noise_density": 0.0,
    "imu.accel_bias_random_walk": 0.0,
}


@dataclass
class Recording:
    """A whole recording: per topic the (log_time, decoded message) pairs in log-time order,
    the metadata records, the summary (None for an unfinished file)."""

    def count(self) -> int:
        return sum(len(v) for v in self.messages.values())

    path: Path
    messages: dict[str, list[tuple[int, Any]]]
    metadata: dict[str, dict[str, str]]
    summary: Any
    channels: dict[str, str] = field(default_factory=dict)  # topic -> schema name
    truncated: str | None = None  # why reading a killed file stopped

    def topic(self, name: str) -> list[tuple[int, Any]]:
        return self.messages.get(name, [])

    @property
    def stamp_offset_ns(self) -> int:
        return int(self.metadata["quadsim"]["stamp_offset_ns"])

    @property
    def stats(self) -> dict[str, str]:
        return self.metadata["quadsim.stats"]

    def tick_of(self, log_time: int) -> int:
        """The node tick of a log time (1 kHz)."""
        t = log_time - self.stamp_offset_ns
        assert t % NS_PER_MS == 0, f"log time {log_time} is not on a tick"
        return t // NS_PER_MS


def read_recording(path: Path, finalized: bool = True) -> Recording:
    """Reads every message of ``path`` with ``mcap`` + ``mcap_ros2``. ``finalized=False`` reads a
    file without a summary (killed) with the streaming reader."""
    messages: dict[str, list[tuple[int, Any]]] = {}
    channels: dict[str, str] = {}
    with open(path, "rb") as f:
        if finalized:
            reader = make_reader(f, decoder_factories=[DecoderFactory()])
            it = reader.iter_decoded_messages(log_time_order=True)
        else:
            reader = NonSeekingReader(f, decoder_factories=[DecoderFactory()])
            it = reader.iter_decoded_messages(log_time_order=False)  # streams up to the cut
        try:
            for schema, channel, message, decoded in it:
                channels[channel.topic] = schema.name
                messages.setdefault(channel.topic, []).append((message.log_time, decoded))
        except Exception as e:  # a killed file ends mid-record (in any decoder)
            if finalized:
                raise
            truncated = f"{type(e).__name__}: {e}"
        else:
            truncated = None
    metadata: dict[str, dict[str, str]] = {}
    summary = None
    if finalized:
        with open(path, "rb") as f:
            reader = make_reader(f)
            metadata = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
            summary = reader.get_summary()
    else:
        with open(path, "rb") as f:
            try:
                for rec in NonSeekingReader(f).iter_metadata():
                    metadata[rec.name] = dict(rec.metadata)
            except McapError:  # metadata after the cut is lost with it
                pass
    for v in messages.values():
        v.sort(key=lambda x: x[0])
    return Recording(path, messages, metadata, summary, channels, truncated)


def recorded_bytes(path: Path) -> tuple[dict[str, dict[int, bytes]], dict[str, str]]:
    """Per topic: log time -> the recorded message bytes; and each topic's schema text."""
    msgs: dict[str, dict[int, bytes]] = {}
    schemas: dict[str, str] = {}
    with open(path, "rb") as f:
        for schema, channel, message in make_reader(f).iter_messages():
            msgs.setdefault(channel.topic, {})[message.log_time] = message.data
            schemas[channel.topic] = schema.data.decode()
    return msgs, schemas


def stamp_ns(msg: Any) -> int:
    """header.stamp in ns (DDS sample or decoded MCAP message)."""
    s = msg.header.stamp
    return s.sec * 1_000_000_000 + s.nanosec


def plain(sample: Any) -> Any:
    """A Cyclone sample as nested tuples of its fields (in IDL order)."""
    if dataclasses.is_dataclass(sample):
        return tuple(plain(getattr(sample, f.name)) for f in dataclasses.fields(sample))
    if isinstance(sample, (list, tuple)):
        return tuple(plain(x) for x in sample)
    return sample


def plain_like(decoded: Any, like: Any) -> Any:
    """A decoded MCAP message as nested tuples, reading the fields that the Cyclone sample
    ``like`` has (same names, same order), so that ``plain_like(m, s) == plain(s)`` when they
    hold the same message."""
    if dataclasses.is_dataclass(like):
        return tuple(
            plain_like(getattr(decoded, f.name), getattr(like, f.name))
            for f in dataclasses.fields(like)
        )
    if isinstance(like, (list, tuple)):
        items = list(decoded)
        if len(items) != len(like):
            return ("length", len(items))
        return tuple(plain_like(d, x) for d, x in zip(items, like))
    if isinstance(like, bool):
        return bool(decoded)
    if isinstance(like, float):
        return float(decoded)
    if isinstance(like, int):
        return int(decoded)
    return decoded


def yaw(q: Any) -> float:
    """Yaw (rad, about world z) of a geometry_msgs Quaternion."""
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


def yaw_rate_fit(poses: list[Any]) -> float:
    """Least-squares slope of the unwrapped yaw over header.stamp (rad/s)."""
    t = np.array([stamp_ns(p) for p in poses], dtype=np.float64) * 1e-9
    y = np.unwrap([yaw(p.pose.orientation) for p in poses])
    return float(np.polyfit(t - t[0], y, 1)[0])


def diag_values(diag: Any) -> dict[str, str]:
    """The KeyValues of the node's (single) DiagnosticStatus."""
    assert len(diag.status) == 1, f"expected one DiagnosticStatus, got {len(diag.status)}"
    return {kv.key: kv.value for kv in diag.status[0].values}


def skipped_publications(summary_text: str) -> int:
    """The ticks the node stepped and recorded but did not publish, catching up after waking
    too late (the machine stalled it past ``realtime.max_catch_up`` periods): from its exit
    summary. A reader cannot receive those; delivery tests do not count them as lost."""
    m = re.search(r"(\d+) publications skipped", summary_text)
    assert m, f"no 'publications skipped' in the exit summary:\n{summary_text}"
    return int(m.group(1))


def delivery(stamps: list[int]) -> tuple[int, int, float]:
    """(unique stamps, ticks spanned, ratio) of 1 kHz stamps."""
    u = sorted(set(stamps))
    span = (u[-1] - u[0]) // NS_PER_MS + 1
    return len(u), span, len(u) / span
