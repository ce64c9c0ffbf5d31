"""The test suite's Cyclone DDS peer of a quadsim node: readers that keep every sample, command
writers of either reliability on any topic, and any service call.

>>> with Peer(domain_id=7) as peer:                       # doctest: +SKIP
...     poses = peer.subscribe("pose", PoseStamped_)       # reliable reader on rt/quad/pose
...     peer.wait_for(lambda: len(poses) > 100, timeout=5)
...     peer.send_rates([9.81, 0, 0, 0])                   # hover, through the rate controller
...     peer.call_reset(timeout=2)

What the commander package does, the peer takes from it: the QoS, the command message, the
rmw_cyclonedds service clients and node discovery of :mod:`quadsim_commander.backend_cyclonedds`,
the types of :mod:`quadsim_commander.dds_types`. What is here is what tests need and a commander
does not offer. One background thread takes every reader's samples every ``poll_interval`` seconds
and stores them, with their arrival time, in a :class:`Collector` (a commander keeps the newest
only). Names follow ROS 2: a relative name (``"pose"``) is under the node's namespace, an absolute
one (``"/tf"``) is global; the DDS topic is ``rt`` + the absolute name.

Every reader and writer of the peer announces its type's ROS 2 Jazzy type hash in USER_DATA, as
Jazzy's rmw does (:func:`~quadsim_commander.backend_cyclonedds.typed_qos`): a type it is given
needs its ``TYPE_HASH`` (rclpy on rmw_cyclonedds_cpp in the same graph warns of any endpoint
without one).

Opening a peer opens a DDS participant on ``domain_id``: run it only where that traffic may go
(the test suite runs everything inside ``tests/isolated``).
"""

import collections
import gc
import random
import threading
import time
from collections.abc import Callable, Sequence
from typing import Any, Generic, Self, TypeVar

from cyclonedds.core import Qos
from cyclonedds.domain import DomainParticipant
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from quadsim_commander.backend import normalize_namespace, service_base
from quadsim_commander.backend_cyclonedds import (
    Discovery,
    ServiceClient,
    best_effort_qos,
    command_message,
    reliable_qos,
    typed_qos,
)
from quadsim_commander.dds_types import (
    MODE_MIXER,
    MODE_MOTORS,
    MODE_RATES,
    STATE_TYPES,
    Command_,
    Step_Request_,
    Step_Response_,
    Trigger_Request_,
    Trigger_Response_,
)

T = TypeVar("T")


class Collector(Generic[T]):
    """The samples one reader received, in arrival order, with their arrival time
    (``time.monotonic()`` of the poll that took them). Thread-safe."""

    def __init__(self, reader: DataReader, sample_type: type):
        self.reader = reader
        self.sample_type = sample_type
        self._lock = threading.Lock()
        self._samples: list[tuple[float, T]] = []

    def poll(self) -> int:
        """Takes what the reader holds; returns how many valid samples that was."""
        n = 0
        while True:
            got = self.reader.take(N=1024)
            if not got:
                return n
            now = time.monotonic()
            # InvalidSamples (a writer went away, an instance was disposed) are not data.
            valid = [(now, s) for s in got if isinstance(s, self.sample_type)]
            with self._lock:
                self._samples.extend(valid)
            n += len(valid)

    def __len__(self) -> int:
        with self._lock:
            return len(self._samples)

    def values(self) -> list[T]:
        """A copy of every sample so far."""
        with self._lock:
            return [s for _, s in self._samples]

    def timed(self) -> list[tuple[float, T]]:
        """A copy of every (arrival time, sample) so far."""
        with self._lock:
            return list(self._samples)

    def latest(self) -> T | None:
        with self._lock:
            return self._samples[-1][1] if self._samples else None

    def clear(self) -> None:
        with self._lock:
            self._samples.clear()


class Peer:
    """A DDS peer of the node ``namespace``/``node`` on ``domain_id``."""

    def __init__(
        self,
        domain_id: int,
        namespace: str = "/quad",
        node: str = "quadsim",
        poll_interval: float = 0.002,
    ):
        self.domain_id = domain_id
        self.namespace = normalize_namespace(namespace)
        self.node = node
        self.poll_interval = poll_interval
        self.dp = DomainParticipant(domain_id)
        self._topics: dict[str, Topic] = {}
        self._collectors: list[Collector] = []
        self._state: dict[str, Collector] = {}
        self._cmd_writers: dict[tuple[bool, str], DataWriter] = {}
        # One guid for every service client of the peer (replies are matched per service).
        self._guid = random.getrandbits(63) | 1
        self._services: dict[str, ServiceClient] = {}
        self._lock = threading.Lock()
        self._stop = threading.Event()
        # When each poll of the readers began (time.monotonic(), the last ~10 minutes): a
        # gap between two is the poll thread's own delay, which every arrival time carries.
        self.poll_starts: collections.deque[float] = collections.deque(maxlen=600_000)
        self._discovery = Discovery(self.dp)
        self._thread = threading.Thread(target=self._run, name="quadsim-peer", daemon=True)
        self._thread.start()
        # The node's services, discovered from the start so that the first call is quick.
        self._service("reset", Trigger_Request_, Trigger_Response_)
        self._service("step", Step_Request_, Step_Response_)

    # ---- names and entities -------------------------------------------------------------------

    def resolve(self, name: str) -> str:
        """The absolute ROS name: ``pose`` -> ``/quad/pose``, ``/tf`` -> ``/tf``."""
        return name if name.startswith("/") else f"{self.namespace}/{name}"

    def _topic(self, dds_name: str, sample_type: type) -> Topic:
        with self._lock:
            t = self._topics.get(dds_name)
            if t is None:
                t = self._topics[dds_name] = Topic(self.dp, dds_name, sample_type)
            return t

    def subscribe(
        self,
        name: str,
        sample_type: type,
        reliable: bool = True,
        depth: int = 5000,
        qos: Qos | None = None,
    ) -> Collector:
        """A new reader on topic ``name`` (ROS name), reliable or best-effort with keep-last
        ``depth`` unless ``qos`` is given; its samples are collected from now on. Like every
        endpoint of the peer it announces ``sample_type``'s type hash (``TYPE_HASH``:
        :func:`~quadsim_commander.backend_cyclonedds.typed_qos`)."""
        if qos is None:
            qos = reliable_qos(depth) if reliable else best_effort_qos(depth)
        reader = DataReader(
            self.dp,
            self._topic("rt" + self.resolve(name), sample_type),
            qos=typed_qos(qos, sample_type),
        )
        c = Collector(reader, sample_type)
        with self._lock:
            self._collectors.append(c)
        return c

    def reader(self, name: str, sample_type: type, qos: Qos) -> DataReader:
        """A bare reader on topic ``name`` (ROS name) with ``qos``, not collected: the caller
        takes its samples (the benches read this way). ``qos`` plus the type hash."""
        return DataReader(
            self.dp,
            self._topic("rt" + self.resolve(name), sample_type),
            qos=typed_qos(qos, sample_type),
        )

    def _run(self) -> None:
        while not self._stop.is_set():
            self.poll_starts.append(time.monotonic())
            with self._lock:
                collectors = list(self._collectors)
            for c in collectors:
                c.poll()
            self._stop.wait(self.poll_interval)

    # ---- state --------------------------------------------------------------------------------

    def state(self, which: str) -> Collector:
        """The peer's own reliable reader of ``pose``, ``twist``, ``odom`` or ``imu`` (created on
        first use)."""
        if which not in self._state:
            self._state[which] = self.subscribe(which, STATE_TYPES[which])
        return self._state[which]

    # ---- commands -----------------------------------------------------------------------------

    def command_writer(self, reliable: bool = True, topic: str = "cmd") -> DataWriter:
        """The peer's writer on ``topic`` (``cmd``, or a fleet vehicle's ``/quad3/cmd``):
        reliable keep-last 10 or best-effort keep-last 1."""
        key = (reliable, self.resolve(topic))
        if key not in self._cmd_writers:
            qos = reliable_qos(10) if reliable else best_effort_qos(1)
            t = self._topic("rt" + key[1], Command_)
            self._cmd_writers[key] = DataWriter(self.dp, t, qos=typed_qos(qos, Command_))
        return self._cmd_writers[key]

    def wait_command_matched(
        self, reliable: bool = True, timeout: float = 5.0, topic: str = "cmd"
    ) -> bool:
        """Waits until the node's command subscription on ``topic`` matched our writer."""
        w = self.command_writer(reliable, topic)
        return self.wait_for(lambda: len(w.get_matched_subscriptions()) > 0, timeout)

    def send(
        self,
        mode: int,
        u: Sequence[float],
        reliable: bool = True,
        frame_id: str = "",
        stamp_ns: int | None = None,
        topic: str = "cmd",
    ) -> Command_:
        """Sends one command on ``topic`` as given (no checks: tests of the node's rejection
        send bad ones), stamped ``stamp_ns`` (default the wall clock); returns it."""
        stamp = time.time_ns() if stamp_ns is None else stamp_ns
        cmd = command_message(mode, u, stamp, frame_id)
        self.command_writer(reliable, topic).write(cmd)
        return cmd

    def send_rates(
        self, u: Sequence[float], reliable: bool = True, frame_id: str = "", topic: str = "cmd"
    ) -> Command_:
        """[collective m/s², roll, pitch, yaw rate rad/s (body)]."""
        return self.send(MODE_RATES, u, reliable, frame_id, topic=topic)

    def send_mixer(self, u: Sequence[float], reliable: bool = True, frame_id: str = "") -> Command_:
        """The seed's mixer inputs [u_c, u_p, u_q, u_r] (benches/node_vs_bare.py)."""
        return self.send(MODE_MIXER, u, reliable, frame_id)

    def send_motors(
        self, u: Sequence[float], reliable: bool = True, frame_id: str = ""
    ) -> Command_:
        """Motor thrusts [F1..F4] in N."""
        return self.send(MODE_MOTORS, u, reliable, frame_id)

    # ---- services -----------------------------------------------------------------------------

    def service_name(self, srv: str) -> str:
        """The node's service ``srv`` (``reset`` -> ``/quad/quadsim/reset``), or ``srv`` itself
        when absolute (a fleet vehicle's ``/quad3/reset``)."""
        return srv if srv.startswith("/") else f"{service_base(self.namespace, self.node)}/{srv}"

    def _service(self, srv: str, req_type: type, rep_type: type) -> ServiceClient:
        if srv not in self._services:
            name = self.service_name(srv)
            self._services[srv] = ServiceClient(self.dp, name, req_type, rep_type, self._guid)
        return self._services[srv]

    def call(self, srv: str, request: Any, reply_type: type, timeout: float) -> Any:
        """Calls service ``srv`` of the node (:meth:`service_name`); ``request`` is a
        ``*_Request_`` whose id fields are filled in by the
        :class:`~quadsim_commander.backend_cyclonedds.ServiceClient`. Returns the reply that
        echoes them; raises :class:`TimeoutError` without a server or a reply in time."""
        return self._service(srv, type(request), reply_type).call(request, timeout)

    def call_reset(self, timeout: float = 5.0, srv: str = "reset") -> Trigger_Response_:
        """``~/reset`` (std_srvs/Trigger): the vehicle (every vehicle) back to its initial
        state; ``srv="/quad3/reset"`` resets one vehicle of a fleet."""
        return self.call(srv, Trigger_Request_(), Trigger_Response_, timeout)

    def step(self, ticks: int, timeout: float = 10.0) -> Step_Response_:
        """``~/step`` (quadsim_msgs/Step): in lockstep, advances ``ticks`` ticks and replies when
        done with ``success`` and the node's tick."""
        return self.call("step", Step_Request_(ticks=ticks), Step_Response_, timeout)

    # ---- discovery ----------------------------------------------------------------------------

    def node_names(
        self, timeout: float = 5.0, expect: tuple[str, str] | None = None
    ) -> set[tuple[str, str]]:
        """The (namespace, name) pairs that ros_discovery_info announces
        (:meth:`~quadsim_commander.backend_cyclonedds.Discovery.nodes`). Waits until some node
        (``expect``, if given) is announced or ``timeout`` passed, then returns what is known."""
        nodes = self._discovery.nodes
        self.wait_for(lambda: (expect in nodes()) if expect else bool(nodes()), timeout)
        return nodes()

    # ---- helpers ------------------------------------------------------------------------------

    @staticmethod
    def wait_for(predicate: Callable[[], Any], timeout: float, interval: float = 0.005) -> bool:
        """Polls ``predicate`` until it is truthy (returns True) or ``timeout`` s pass (False)."""
        deadline = time.monotonic() + timeout
        while True:
            if predicate():
                return True
            if time.monotonic() >= deadline:
                return False
            time.sleep(interval)

    def close(self) -> None:
        """Stops the poll thread and deletes every entity (the participant last)."""
        self._stop.set()
        self._thread.join(timeout=2.0)
        self._collectors.clear()
        self._state.clear()
        self._cmd_writers.clear()
        self._services.clear()
        self._discovery = None  # type: ignore[assignment]
        self._topics.clear()
        self.dp = None  # type: ignore[assignment]
        gc.collect()

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
