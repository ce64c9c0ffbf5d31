"""The Cyclone DDS backend: plain Python, no ROS installation (``pip install
'quadsim-commander[cyclonedds]'``).

One :class:`~cyclonedds.domain.DomainParticipant` with

* a best-effort keep-last-1 writer on ``rt<ns>/cmd``;
* keep-last-1 readers of the state topics and ``/diagnostics``, taken on demand: nothing
  accumulates, and no sample is deserialized unless it is asked for;
* ``~/reset`` and ``~/step`` clients in the rmw_cyclonedds wire form: requests on
  ``rq<ns>/<node>/<srv>Request``, replies on ``rr<ns>/<node>/<srv>Reply``, each prefixed by
  ``{client_guid, seq}``; a reply is ours when it echoes both;
* node discovery from ``ros_discovery_info`` (the ROS graph) and the DDS participants that are
  alive (a node whose participant left is gone even if its last announcement never arrived).

Every writer and reader announces its type's ROS 2 Jazzy type hash in USER_DATA
(:func:`typed_qos`), as Jazzy's rmw does: rclpy on rmw_cyclonedds_cpp warns of any endpoint in
its graph without one.

The message types are the IDL mirrors of :mod:`quadsim_commander.dds_types`. Opening one opens
a DDS participant on its domain: run it only where that traffic may go (the test suite runs
inside ``tests/isolated``).

The pieces are public for raw Cyclone DDS peers of a node (the test suite's is one):
:func:`reliable_qos` and :func:`best_effort_qos` (the QoS the node's endpoints match),
:func:`typed_qos` (a QoS plus the type hash of a type of :mod:`quadsim_commander.dds_types`),
:func:`command_message`, :class:`ServiceClient` (any service of the node in the rmw_cyclonedds
form, e.g. ``get_parameters`` with the rcl_interfaces types) and :class:`Discovery` (the ROS
nodes in the graph).
"""

from __future__ import annotations

import gc
import itertools
import random
import threading
import time
from collections.abc import Callable, Sequence
from typing import Any

from cyclonedds.builtin import BuiltinDataReader, BuiltinTopicDcpsParticipant, DcpsParticipant
from cyclonedds.core import InstanceState, Policy, Qos
from cyclonedds.domain import DomainParticipant
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from cyclonedds.util import duration

from .backend import Backend, StateTopic, node_of, service_base
from .dds_types import (
    MODE_MIXER,
    MODE_MOTORS,
    MODE_RATES,
    STATE_TYPES,
    Command_,
    DiagnosticArray_,
    Header_,
    ParticipantEntitiesInfo_,
    Step_Request_,
    Step_Response_,
    Time_,
    Trigger_Request_,
    Trigger_Response_,
    type_hash_user_data,
)
from .state import CONVERT, Imu, Mode, Odometry, Pose, Twist, diagnostics_from_msg

assert (MODE_RATES, MODE_MIXER, MODE_MOTORS) == (Mode.RATES, Mode.MIXER, Mode.MOTORS)


def reliable_qos(depth: int = 10, transient_local: bool = False) -> Qos:
    """Reliable (1 s max blocking), volatile (or transient-local), keep-last ``depth``. Matches
    the node's reliable writers and readers at any depth: keep-last 1 holds only the newest
    sample."""
    durability = Policy.Durability.TransientLocal if transient_local else Policy.Durability.Volatile
    return Qos(
        Policy.Reliability.Reliable(duration(seconds=1)), durability, Policy.History.KeepLast(depth)
    )


def best_effort_qos(depth: int = 1) -> Qos:
    """Best-effort, volatile, keep-last ``depth``."""
    return Qos(
        Policy.Reliability.BestEffort, Policy.Durability.Volatile, Policy.History.KeepLast(depth)
    )


def typed_qos(qos: Qos, sample_type: type) -> Qos:
    """``qos`` with the USER_DATA ``typehash=RIHS01_...;`` of ``sample_type`` (its
    ``TYPE_HASH``; :class:`TypeError` without one), for a writer or a reader: the endpoint QoS
    that Jazzy's rmw announces. (A DDS topic has no USER_DATA; the endpoints carry it.) USER_DATA
    plays no part in matching."""
    return qos + Qos(Policy.Userdata(type_hash_user_data(sample_type)))


def command_message(mode: int, u: Sequence[float], stamp_ns: int, frame_id: str = "") -> Command_:
    """One ``quadsim_msgs/Command`` as given (no checks), stamped ``stamp_ns``."""
    values: Any = [float(x) for x in u]  # an IDL array[float64, 4]
    return Command_(
        header=Header_(stamp=Time_.from_nanos(stamp_ns), frame_id=frame_id), mode=mode, u=values
    )


def _valid(samples: Sequence[object], sample_type: type) -> list[Any]:
    """The samples of ``sample_type``: InvalidSamples (a writer went away, an instance was
    disposed) are not data."""
    return [s for s in samples if isinstance(s, sample_type)]


class _Latest:
    """A keep-last-1 reader and the newest valid sample taken from it (converted when taken)."""

    def __init__(
        self, reader: DataReader[Any], sample_type: type, convert: Callable[[Any], Any]
    ) -> None:
        self.reader = reader
        self.sample_type = sample_type
        self.convert = convert
        self._lock = threading.Lock()
        self._value: Any = None

    def get(self) -> Any:
        with self._lock:
            # keep-last 1 holds the newest
            valid = _valid(self.reader.take(N=8), self.sample_type)
            if valid:
                self._value = self.convert(valid[-1])
            return self._value


class ServiceClient:
    """A request writer and a reply reader of the service ``name`` (``/quad/quadsim/reset``) in
    the rmw_cyclonedds form: requests on ``rq<name>Request``, replies on ``rr<name>Reply``;
    ``req_type`` and ``rep_type`` start with ``client_guid`` and ``seq`` and carry their
    ``TYPE_HASH`` (the types of :mod:`~quadsim_commander.dds_types`; :func:`typed_qos`).
    Replies are matched by ``guid`` and a sequence number of this client: two clients of one
    service need different guids (None: a random one); clients of different services may share
    one."""

    # Seconds a server must have been matched before the first request: we see the match when
    # *we* have discovered the server, but its reply writer drops (volatile) any reply sent
    # before it has discovered our reply reader, which happens at about the same time.
    SETTLE = 0.1

    def __init__(
        self,
        dp: DomainParticipant,
        name: str,
        req_type: type,
        rep_type: type,
        guid: int | None = None,
    ) -> None:
        self.name = name
        self.rep_type = rep_type
        self._writer: DataWriter[Any] = DataWriter(
            dp, Topic(dp, f"rq{name}Request", req_type), qos=typed_qos(reliable_qos(10), req_type)
        )
        self._reader: DataReader[Any] = DataReader(
            dp, Topic(dp, f"rr{name}Reply", rep_type), qos=typed_qos(reliable_qos(10), rep_type)
        )
        self._guid = random.getrandbits(63) | 1 if guid is None else guid
        self._seq = itertools.count(1)
        self._matched_at: float | None = None
        self._lock = threading.Lock()

    def matched(self) -> bool:
        """Whether a server matched both our request writer and our reply reader."""
        return bool(
            self._writer.get_matched_subscriptions() and self._reader.get_matched_publications()
        )

    def call(self, request: Any, timeout: float) -> Any:
        """Sends ``request`` (its id fields filled in here) and returns the reply that echoes
        them; :class:`TimeoutError` without a server or a reply in ``timeout`` s."""
        deadline = time.monotonic() + timeout
        with self._lock:  # one call at a time: replies are matched by sequence number
            if self._matched_at is None:
                while not self.matched():
                    if time.monotonic() >= deadline:
                        raise TimeoutError(f"no server for {self.name} in {timeout} s")
                    time.sleep(0.005)
                self._matched_at = time.monotonic()
            time.sleep(max(0.0, self._matched_at + self.SETTLE - time.monotonic()))
            request.client_guid = self._guid
            request.seq = next(self._seq)
            self._writer.write(request)
            while time.monotonic() < deadline:
                for rep in _valid(self._reader.take(N=16), self.rep_type):
                    if (rep.client_guid, rep.seq) == (request.client_guid, request.seq):
                        return rep
                time.sleep(0.0005)
        raise TimeoutError(f"no reply from {self.name} in {timeout} s")


class Discovery:
    """The ROS nodes in the graph of participant ``dp``: :meth:`nodes`."""

    def __init__(self, dp: DomainParticipant) -> None:
        topic = Topic(dp, "ros_discovery_info", ParticipantEntitiesInfo_)
        qos = typed_qos(reliable_qos(100, transient_local=True), ParticipantEntitiesInfo_)
        self._info = DataReader(dp, topic, qos=qos)
        self._participants = BuiltinDataReader(dp, BuiltinTopicDcpsParticipant)
        self._nodes: dict[bytes, set[tuple[str, str]]] = {}
        self._alive: dict[bytes, bool] = {}
        self._lock = threading.Lock()

    def nodes(self) -> set[tuple[str, str]]:
        """The (namespace, name) of every ROS node that ``ros_discovery_info`` announces now,
        as last announced per participant, leaving out participants that have left."""
        with self._lock:
            for p in _valid(self._participants.take(N=256), DcpsParticipant):
                alive = p.sample_info.instance_state == InstanceState.Alive
                self._alive[p.key.bytes] = alive
            for s in _valid(self._info.take(N=256), ParticipantEntitiesInfo_):
                self._nodes[bytes(s.gid.data)] = {
                    (n.node_namespace, n.node_name) for n in s.node_entities_info_seq
                }
            live = [nodes for gid, nodes in self._nodes.items() if self._alive.get(gid, True)]
            return set().union(*live)


class _Entities:
    """Every DDS entity of one backend, under one participant."""

    def __init__(
        self, namespace: str, domain: int, target: str, dp: DomainParticipant | None
    ) -> None:
        dp = self.dp = dp if dp is not None else DomainParticipant(domain)
        self.cmd = DataWriter(
            dp,
            Topic(dp, f"rt{namespace}/cmd", Command_),
            qos=typed_qos(best_effort_qos(), Command_),
        )
        self.state = {
            which: _Latest(
                DataReader(
                    dp, Topic(dp, f"rt{namespace}/{which}", t), qos=typed_qos(reliable_qos(1), t)
                ),
                t,
                CONVERT[which],
            )
            for which, t in STATE_TYPES.items()
        }
        # /diagnostics is reliable keep-last 10 at the node; 1 Hz: keep the newest.
        self.diag = _Latest(
            DataReader(
                dp,
                Topic(dp, "rt/diagnostics", DiagnosticArray_),
                qos=typed_qos(reliable_qos(1), DiagnosticArray_),
            ),
            DiagnosticArray_,
            diagnostics_from_msg,
        )
        guid = random.getrandbits(63) | 1
        base = service_base(namespace, target)
        # Created from the start, so that the servers are discovered by the first call.
        self.reset = ServiceClient(dp, f"{base}/reset", Trigger_Request_, Trigger_Response_, guid)
        self.step = ServiceClient(dp, f"{base}/step", Step_Request_, Step_Response_, guid)
        self.discovery = Discovery(dp)


class CycloneBackend(Backend):
    """See :class:`~quadsim_commander.backend.Backend`. ``node_name`` is not used: a bare DDS
    participant has no ROS node name (ros_discovery_info announces none for it)."""

    name = "cyclonedds"

    def __init__(
        self,
        namespace: str,
        domain: int,
        node_name: str,
        target: str,
        participant: DomainParticipant | None = None,
    ) -> None:
        self.namespace = namespace
        self.domain = domain
        self.target = target
        self._e: _Entities | None = _Entities(namespace, domain, target, participant)

    def _live(self) -> _Entities:
        if self._e is None:
            raise RuntimeError("this commander's cyclonedds backend is closed")
        return self._e

    def send(self, mode: int, u: Sequence[float], stamp_ns: int, frame_id: str = "") -> None:
        self._live().cmd.write(command_message(mode, u, stamp_ns, frame_id))

    def latest(self, which: StateTopic) -> Pose | Twist | Odometry | Imu | None:
        value: Pose | Twist | Odometry | Imu | None = self._live().state[which].get()
        return value

    def diagnostics(self) -> dict[str, str] | None:
        value: dict[str, str] | None = self._live().diag.get()
        return value

    def call_reset(self, timeout: float) -> tuple[bool, str]:
        rep = self._live().reset.call(Trigger_Request_(), timeout)
        return bool(rep.success), str(rep.message)

    def call_step(self, ticks: int, timeout: float) -> tuple[bool, int]:
        rep = self._live().step.call(Step_Request_(ticks=ticks), timeout)
        return bool(rep.success), int(rep.tick)

    def node_seen(self) -> bool:
        return node_of(self.namespace, self.target) in self._live().discovery.nodes()

    def ready(self) -> bool:
        e = self._live()
        return bool(e.cmd.get_matched_subscriptions() and e.reset.matched() and e.step.matched())

    def close(self) -> None:
        if self._e is not None:
            # The Python objects delete their entities when collected (the participant last,
            # once nothing refers to it).
            self._e = None
            gc.collect()
