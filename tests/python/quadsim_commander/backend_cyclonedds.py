"""The Cyclone DDS backend: plain Python, no ROS installation (``pip install cyclonedds``).

Built on :mod:`quadsim_dds` (the test suite's peer): its :class:`~quadsim_dds.peer.Peer` owns the
participant, the command writers, the ``~/reset`` and ``~/step`` clients (rmw_cyclonedds wire
form) and node discovery (``ros_discovery_info``); the message types are
:mod:`quadsim_dds.types`. What this module adds is keep-last-1 state readers that are taken on
demand: nothing accumulates, and no sample is deserialized unless it is asked for.

Opening one opens a DDS participant on its domain: run it only where that traffic may go (the
test suite runs inside ``tests/isolated``).
"""

from __future__ import annotations

import threading
from collections.abc import Sequence
from typing import Any

from cyclonedds.core import Policy, Qos
from cyclonedds.sub import DataReader
from cyclonedds.util import duration

from quadsim_dds.peer import Peer, ServiceError
from quadsim_dds.types import (
    MODE_MIXER,
    MODE_MOTORS,
    MODE_RATES,
    STATE_TYPES,
    DiagnosticArray_,
    Step_Request_,
    Step_Response_,
    Trigger_Request_,
    Trigger_Response_,
)

from .backend import Backend, StateTopic
from .state import CONVERT, Mode, diagnostics_from_msg

assert (MODE_RATES, MODE_MIXER, MODE_MOTORS) == (Mode.RATES, Mode.MIXER, Mode.MOTORS)


def _latest_qos() -> Qos:
    """Reliable, volatile, keep-last 1: matches the node's reliable state writers, holds only
    the newest sample."""
    return Qos(
        Policy.Reliability.Reliable(duration(seconds=1)),
        Policy.Durability.Volatile,
        Policy.History.KeepLast(1),
    )


class _Latest:
    """A keep-last-1 reader and the newest valid sample taken from it (converted lazily)."""

    def __init__(self, reader: DataReader, sample_type: type, convert: Any):
        self.reader = reader
        self.sample_type = sample_type
        self.convert = convert
        self._lock = threading.Lock()
        self._value: Any = None

    def get(self) -> Any:
        with self._lock:
            got = self.reader.take(N=8)
            # InvalidSamples (a writer went away) are not data; keep-last 1 holds the newest.
            valid = [s for s in got if isinstance(s, self.sample_type)]
            if valid:
                self._value = self.convert(valid[-1])
            return self._value


class CycloneBackend(Backend):
    """See :class:`~quadsim_commander.backend.Backend`. ``node_name`` is not used: a bare DDS
    participant has no ROS node name (ros_discovery_info announces none for it)."""

    name = "cyclonedds"

    def __init__(self, namespace: str, domain: int, node_name: str, target: str):
        self.namespace = namespace
        self.domain = domain
        self.target = target
        self.peer = Peer(domain, namespace=namespace or "/", node=target, poll_interval=0.01)
        self._cmd = self.peer.command_writer(reliable=False)  # best effort, keep-last 1
        self._state = {
            which: _Latest(self.peer.reader(which, t, _latest_qos()), t, CONVERT[which])
            for which, t in STATE_TYPES.items()
        }
        # /diagnostics is reliable keep-last 10 at the node; 1 Hz: keep the newest.
        self._diag = _Latest(
            self.peer.reader("/diagnostics", DiagnosticArray_, _latest_qos()),
            DiagnosticArray_,
            diagnostics_from_msg,
        )
        self._closed = False

    def send(self, mode: int, u: Sequence[float], stamp_ns: int, frame_id: str = "") -> None:
        self.peer.send(mode, u, reliable=False, frame_id=frame_id, stamp_ns=stamp_ns)

    def latest(self, which: StateTopic) -> Any:
        return self._state[which].get()

    def diagnostics(self) -> dict[str, str] | None:
        return self._diag.get()

    def call_reset(self, timeout: float) -> tuple[bool, str]:
        try:
            rep = self.peer.call("reset", Trigger_Request_(), Trigger_Response_, timeout)
        except ServiceError as e:
            raise TimeoutError(str(e)) from e
        return bool(rep.success), str(rep.message)

    def call_step(self, ticks: int, timeout: float) -> tuple[bool, int]:
        try:
            rep = self.peer.call("step", Step_Request_(ticks=ticks), Step_Response_, timeout)
        except ServiceError as e:
            raise TimeoutError(str(e)) from e
        return bool(rep.success), int(rep.tick)

    def node_seen(self) -> bool:
        return (self.namespace or "/", self.target) in self.peer.node_names(timeout=0)

    def ready(self) -> bool:
        return bool(
            self._cmd.get_matched_subscriptions()
            and self.peer.service_matched("reset")
            and self.peer.service_matched("step")
        )

    def close(self) -> None:
        if not self._closed:
            self._closed = True
            self._state.clear()
            self._diag = None  # type: ignore[assignment]
            self._cmd = None  # type: ignore[assignment]
            self.peer.close()
