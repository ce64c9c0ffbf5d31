"""The :class:`Fleet`: every vehicle of a fleet, found in the ROS graph, flown together, however
many ``quadsim run`` nodes (and hosts) it is spread over.

>>> with Fleet.connect(expect=10, domain=0) as fleet:       # doctest: +SKIP
...     fleet.step(1)                                     # every node one tick, in lockstep
...     for name in fleet.vehicles:
...         fleet[name].rates(9.81, 0.0, 0.0, 0.0)        # each vehicle is a Commander

**Discovery** reads the DDS graph (Cyclone DDS's built-in topics, whatever the backend): a
*vehicle* is a namespace ``X`` whose ``X/pose`` (``geometry_msgs/PoseStamped``) is written and
whose ``X/cmd`` (``quadsim_msgs/Command``) is read by one participant; its *node* is the
``.../step`` (``quadsim_msgs/Step``) server of that same participant. One node without a fleet
is one vehicle (``/quad`` of ``/quad/quadsim``); a node with a fleet has one per name
(``/quad3`` of ``/quadsim``).

**Distributed lockstep**: :meth:`Fleet.step` advances every node one tick at a time: each node
is asked for one tick, and the next tick starts only when every node has answered and every
vehicle's state of this tick has arrived. From the commander's view, every node's tick ``k`` is
published before any node starts tick ``k + 1``, so a closed loop over the whole fleet is as
deterministic as over one vehicle. Every vehicle's commander lives in one Cyclone DDS
participant (the ``cyclonedds`` backend) whose user data goes unicast only (Cyclone's
``AllowMulticast`` = ``spdp``: discovery alone multicasts): a command sent before a step
request then reaches its node, on the same socket, before that request does, so it is applied
at that tick, every run alike. With one participant per vehicle, or a best-effort command sent
multicast while the request goes unicast, a command can lose the race and land a tick late
(seen: 1 vehicle in 10 off by 2e-8 m after 3000 ticks).
"""

from __future__ import annotations

import functools
import os
import time
from collections.abc import Iterator
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from .backend import STATE_TOPICS, resolve_domain
from .commander import Commander, CommandLimits

if TYPE_CHECKING:
    from typing_extensions import Self

POSE_TYPE = "geometry_msgs::msg::dds_::PoseStamped_"
COMMAND_TYPE = "quadsim_msgs::msg::dds_::Command_"
STEP_TYPE = "quadsim_msgs::srv::dds_::Step_Request_"

#: Cyclone DDS configuration of a fleet's participant: user data unicast only (see above).
UNICAST_DATA = (
    "<CycloneDDS><Domain id='any'><General><AllowMulticast>spdp</AllowMulticast></General>"
    "</Domain></CycloneDDS>"
)


@dataclass(frozen=True, order=True)
class VehicleInfo:
    """One vehicle found in the graph: its namespace (``/quad3``) and its node's fully qualified
    name (``/quadsim``)."""

    name: str
    node: str


class _Graph:
    """The DDS graph a participant has discovered: its built-in publication and subscription
    readers, made once and read on each look."""

    def __init__(self, dp: Any) -> None:
        from cyclonedds.builtin import (
            BuiltinDataReader,
            BuiltinTopicDcpsPublication,
            BuiltinTopicDcpsSubscription,
        )

        self.writers = BuiltinDataReader(dp, BuiltinTopicDcpsPublication)
        self.readers = BuiltinDataReader(dp, BuiltinTopicDcpsSubscription)

    @staticmethod
    def _alive(reader: Any) -> list[tuple[Any, str, str]]:
        """(participant, topic, type) of every endpoint alive now (one that was deleted, or
        whose participant left, is not)."""
        from cyclonedds.builtin import DcpsEndpoint
        from cyclonedds.core import InstanceState

        return [
            (e.participant_key, e.topic_name, e.type_name)
            for e in reader.read(N=100_000)
            if isinstance(e, DcpsEndpoint)
            # Cyclone sets sample_info on every sample it returns; the stubs do not declare it.
            and e.sample_info.instance_state == InstanceState.Alive  # type: ignore[attr-defined]
        ]

    def vehicles(self) -> list[VehicleInfo]:
        """The vehicles in the graph now (see the module docs)."""
        writers, readers = self._alive(self.writers), self._alive(self.readers)
        cmd = {(p, t[len("rt") : -len("/cmd")]) for p, t, ty in readers if ty == COMMAND_TYPE}
        step = {
            p: t[len("rq") : -len("/stepRequest")]
            for p, t, ty in readers
            if ty == STEP_TYPE and t.startswith("rq") and t.endswith("/stepRequest")
        }
        found = set()
        for p, t, ty in writers:
            if ty != POSE_TYPE or not (t.startswith("rt/") and t.endswith("/pose")):
                continue
            ns = t[len("rt") : -len("/pose")]
            if (p, ns) in cmd and p in step:
                found.add(VehicleInfo(ns, step[p]))
        return sorted(found)


def find_vehicles(dp: Any) -> list[VehicleInfo]:
    """The vehicles the participant ``dp`` has discovered (see the module docs)."""
    return _Graph(dp).vehicles()


def discover(
    domain: int | None = None,
    expect: int | None = None,
    timeout: float = 10.0,
    settle: float = 0.5,
    participant: Any = None,
) -> list[VehicleInfo]:
    """The vehicles on ``domain`` (as ``participant`` sees them, or a new participant): once
    ``expect`` are found (else :class:`TimeoutError`), or, without ``expect``, once the set has
    not changed for ``settle`` seconds."""
    from cyclonedds.domain import DomainParticipant

    dp = participant if participant is not None else DomainParticipant(resolve_domain(domain))
    graph = _Graph(dp)
    deadline = time.monotonic() + timeout
    last: list[VehicleInfo] = []
    stable_since = time.monotonic()
    while True:
        now = graph.vehicles()
        if now != last:
            last, stable_since = now, time.monotonic()
        if expect is not None and len(now) >= expect:
            return now
        if expect is None and now and time.monotonic() - stable_since >= settle:
            return now
        if time.monotonic() > deadline:
            raise TimeoutError(
                f"found {len(now)} vehicles in {timeout} s"
                + (f", expected {expect}" if expect is not None else "")
                + f": {[v.name for v in now]}"
            )
        time.sleep(0.05)


class Fleet:
    """A :class:`Commander` per vehicle, and lockstep over every node they belong to. Make one
    with :meth:`connect`; close it (or use it as a context manager)."""

    def __init__(self, commanders: dict[str, Commander], nodes: dict[str, str]):
        #: vehicle name → its commander.
        self.commanders = commanders
        #: vehicle name → its node.
        self.node_of = nodes
        # One vehicle per node asks its node for each tick.
        self._steppers: dict[str, Commander] = {}
        for name in sorted(commanders):
            self._steppers.setdefault(nodes[name], commanders[name])
        self._tick: int | None = None
        self._pool = ThreadPoolExecutor(max_workers=max(1, len(self._steppers)))
        self._domain: Any = None  # the Cyclone domain configured by connect()

    @classmethod
    def connect(
        cls,
        domain: int | None = None,
        expect: int | None = None,
        rate_hz: float = 1000.0,
        limits: CommandLimits | None = CommandLimits(),
        timeout: float = 20.0,
    ) -> Fleet:
        """Discovers the fleet (:func:`discover`) and connects a commander to each vehicle, all
        in one Cyclone DDS participant (see the module docs)."""
        from cyclonedds.domain import Domain, DomainParticipant

        domain_id = resolve_domain(domain)
        config = ",".join(filter(None, [os.environ.get("CYCLONEDDS_URI", ""), UNICAST_DATA]))
        try:
            # Before any participant of this process exists on the domain.
            keep = Domain(domain_id, config)
        except Exception as e:
            raise RuntimeError(
                f"Fleet.connect needs to configure Cyclone DDS domain {domain_id} itself "
                f"(user data unicast); create no participant on it before ({e})"
            ) from e
        dp = DomainParticipant(domain_id)
        found = discover(domain_id, expect, timeout=timeout, participant=dp)
        commanders: dict[str, Commander] = {}
        try:
            for v in found:
                commanders[v.name] = Commander.connect(
                    v.name,
                    domain=domain,
                    backend="cyclonedds",
                    target=v.node,
                    rate_hz=rate_hz,
                    limits=limits,
                    timeout=timeout,
                    participant=dp,
                )
        except BaseException:
            for c in commanders.values():
                c.close()
            raise
        fleet = cls(commanders, {v.name: v.node for v in found})
        fleet._domain = keep
        return fleet

    @property
    def vehicles(self) -> list[str]:
        """The vehicles' names (namespaces), sorted."""
        return sorted(self.commanders)

    @property
    def nodes(self) -> list[str]:
        """The nodes the vehicles belong to, sorted."""
        return sorted(self._steppers)

    def __getitem__(self, name: str) -> Commander:
        return self.commanders[name]

    def __iter__(self) -> Iterator[tuple[str, Commander]]:
        return iter(sorted(self.commanders.items()))

    def __len__(self) -> int:
        return len(self.commanders)

    @property
    def tick(self) -> int | None:
        """The tick every node is at after the last :meth:`step` (None before)."""
        return self._tick

    def step(self, ticks: int = 1, timeout: float = 10.0) -> int:
        """Distributed lockstep: ``ticks`` rounds, each advancing every node by one tick (the
        nodes' step calls at once) and waiting until every vehicle's state of that tick has
        arrived. Returns the tick reached; :class:`RuntimeError` when the nodes disagree on
        it."""
        for _ in range(int(ticks)):
            calls = {
                n: self._pool.submit(c.step, 1, timeout, False) for n, c in self._steppers.items()
            }
            reached = {n: f.result() for n, f in calls.items()}
            if len(set(reached.values())) != 1:
                raise RuntimeError(f"the nodes are at different ticks: {reached}")
            self._tick = next(iter(reached.values()))
            want = self._tick * next(iter(self.commanders.values())).period_ns
            next(iter(self.commanders.values())).wait_for(
                functools.partial(self._arrived, want),
                timeout,
                interval=0.0002,
                what=f"every vehicle's state of tick {self._tick}",
            )
            for c in self.commanders.values():
                c.at_tick(self._tick)
        return self._tick if self._tick is not None else 0

    def _arrived(self, stamp_ns: int) -> bool:
        """Whether every vehicle's newest state, on every state topic, is stamped ``stamp_ns``
        or later."""
        for c in self.commanders.values():
            for which in STATE_TOPICS:
                m = c.backend.latest(which)
                if m is None or m.stamp_ns < stamp_ns:
                    return False
        return True

    def close(self) -> None:
        self._pool.shutdown()
        for c in self.commanders.values():
            c.close()

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __repr__(self) -> str:
        return f"Fleet({len(self)} vehicles on {self.nodes})"
