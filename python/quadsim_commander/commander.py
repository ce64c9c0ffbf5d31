"""The :class:`Commander`: fly a running ``quadsim run`` node from Python.

>>> with Commander.connect("/quad", domain=0) as c:      # doctest: +SKIP
...     c.step(10)                                       # lockstep: 10 ticks, state arrived
...     s = c.state()                                    # p, q, v (world), ω (body) of that tick
...     c.rates(9.81, 0.0, 0.0, 0.0)                     # hover thrust, zero body rates
...     c.wait_for(lambda: c.pose().position[2] > 1.0, timeout=5.0)

**Commands** (``quadsim_msgs/msg/Command``, ``msg/Command.msg``) hold until the next one and take
effect at the next tick boundary. :meth:`Commander.send` checks them before sending (a known mode,
four finite numbers, within :class:`CommandLimits`) and raises :class:`ValueError` otherwise; the
backend's ``send`` is raw, for tests of the node's own rejection. Each command is stamped with
the node's clock as the commander knows it: ``tick × period`` after a lockstep :meth:`step`
(so the recording shows whether it was applied on the tick it was meant for: its log time then
equals its stamp), the wall clock otherwise (realtime stamps are epoch times).

**Lockstep** (node started with ``-p clock:=lockstep``): :meth:`step` advances the node by
``ticks`` ticks, returns the tick reached and, by default, waits until the state topics of that
tick have arrived, so ``state()`` right after it is the state at that tick. A command sent after
``step()`` returned applies from that tick on (the node takes every command that arrived before
the step request). Send one command per step: the node's command subscription is keep-last 1,
so a second command sent before the node took the first can replace it. The node's command
timeout (``command.timeout``, 0.5 s of sim time by default) keeps counting in sim time: resend
(a controller does anyway).

**State** getters return the newest sample (or None before the first) as frozen dataclasses
(:mod:`quadsim_commander.state`): SI units, tuples of floats, quaternions (w, x, y, z).

**Reset** (``~/reset``) puts the vehicle back at the node's ``initial_state``; it does not
publish: the next tick does. It does not change the command either: the last command keeps being
applied (send ``idle()`` first to land it at rest).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, TypeVar

from .backend import (
    STATE_TOPICS,
    Backend,
    BackendName,
    normalize_namespace,
    open_backend,
    resolve_domain,
)
from .state import Imu, Mode, Odometry, Pose, SentCommand, State, Twist

if TYPE_CHECKING:  # typing.Self is Python 3.11+; annotations are not evaluated at runtime
    from typing_extensions import Self

T = TypeVar("T")


@dataclass(frozen=True)
class CommandLimits:
    """The node's ``command.limits`` (config/default.yaml); commands beyond them are refused
    before sending. Pass ``limits=None`` to :meth:`Commander.connect` to leave range checks to
    the node (for a node configured with other limits)."""

    collective: float = 100.0  # |u_c| [m/s²], rates and mixer modes
    rate: float = 50.0  # |body rate| [rad/s], rates mode
    mixer: float = 10000.0  # |u_p|, |u_q| [N·m], |u_r| [N·m·k²], mixer mode
    motor: float = 100.0  # |F_i| [N], motors mode

    def limit(self, mode: Mode, index: int) -> float:
        if mode in (Mode.RATES, Mode.MIXER) and index == 0:
            return self.collective
        return {Mode.RATES: self.rate, Mode.MIXER: self.mixer, Mode.MOTORS: self.motor}[mode]


def validate_command(
    mode: int, u: Sequence[float], limits: CommandLimits | None = CommandLimits()
) -> tuple[Mode, tuple[float, float, float, float]]:
    """``(Mode, u as 4 floats)``, or :class:`ValueError` saying what is wrong."""
    try:
        m = Mode(mode)
    except ValueError:
        raise ValueError(
            f"unknown command mode {mode!r}: MODE_RATES=0, MODE_MIXER=1, MODE_MOTORS=2"
        ) from None
    vals = tuple(u)
    if len(vals) != 4:
        raise ValueError(f"a command has 4 numbers, got {len(vals)}: {vals!r}")
    out = []
    for i, x in enumerate(vals):
        try:
            f = float(x)
        except (TypeError, ValueError):
            raise ValueError(f"u[{i}] = {x!r} is not a number") from None
        if not math.isfinite(f):
            raise ValueError(f"u[{i}] = {f} is not finite ({m.name.lower()} mode)")
        if limits is not None and abs(f) > limits.limit(m, i):
            raise ValueError(
                f"u[{i}] = {f} is beyond the limit {limits.limit(m, i)} of "
                f"{m.name.lower()} mode (command.limits)"
            )
        out.append(f)
    return m, (out[0], out[1], out[2], out[3])


class Commander:
    """A connection to one quadsim node. Make one with :meth:`connect`; close it (or use it as
    a context manager) to delete its DDS entities."""

    def __init__(
        self,
        backend: Backend,
        rate_hz: float = 1000.0,
        limits: CommandLimits | None = CommandLimits(),
    ):
        self.backend = backend
        #: The node's tick period [ns] (``rate_hz`` of its config): lockstep stamps are
        #: ``tick × period``.
        self.period_ns = round(1e9 / rate_hz)
        self.limits = limits
        self._tick: int | None = None
        self.sent = 0

    # ---- connection ---------------------------------------------------------------------------

    @classmethod
    def connect(
        cls,
        namespace: str = "/quad",
        domain: int | None = None,
        backend: BackendName = "auto",
        node_name: str = "quadsim_commander",
        target: str = "quadsim",
        rate_hz: float = 1000.0,
        limits: CommandLimits | None = CommandLimits(),
        wait: bool = True,
        timeout: float = 10.0,
        participant: Any = None,
    ) -> Commander:
        """Connects to the node ``target`` in ``namespace`` on ``domain`` (default
        ``ROS_DOMAIN_ID``, else 0).

        ``backend``: ``"cyclonedds"`` (plain Python), ``"rclpy"`` (Jazzy + colcon-built
        quadsim_msgs) or ``"auto"`` (rclpy where importable, else cyclonedds). ``node_name`` is
        our rclpy node's name (the cyclonedds backend has none). ``rate_hz`` must be the node's.
        With ``wait`` (default), returns once the node is up and our command writer and service
        clients have matched it (:meth:`wait_for_node`), else raises :class:`TimeoutError`.
        ``target`` may be absolute (``/quadsim``: a fleet vehicle's node, whose services are not
        under the vehicle's namespace). ``participant``: a Cyclone DDS participant to share
        (cyclonedds backend; see :class:`~quadsim_commander.fleet.Fleet`)."""
        ns = normalize_namespace(namespace)
        b = open_backend(backend, ns, resolve_domain(domain), node_name, target, participant)
        c = cls(b, rate_hz=rate_hz, limits=limits)
        if wait:
            try:
                c.wait_for_node(timeout)
            except BaseException:
                c.close()
                raise
        return c

    @property
    def namespace(self) -> str:
        return self.backend.namespace

    @property
    def domain(self) -> int:
        return self.backend.domain

    def wait_for_node(self, timeout: float = 10.0, settle: float = 0.2) -> None:
        """Waits until the node is announced in the ROS graph and has matched our command
        writer and service clients, then ``settle`` s more: we see a match when *we* have
        discovered the node, and it discovers us at about the same time; a command sent before
        it has is lost. Raises :class:`TimeoutError` naming what was missing."""
        b = self.backend
        deadline = time.monotonic() + timeout
        while not (b.node_seen() and b.ready()):
            if time.monotonic() >= deadline:
                raise TimeoutError(
                    f"node {b.namespace or ''}/{b.target} on domain {b.domain} not ready in "
                    f"{timeout} s (announced: {b.node_seen()}; command writer and services "
                    f"matched: {b.ready()}); is it running, on this domain and namespace?"
                )
            time.sleep(0.01)
        time.sleep(settle)

    def close(self) -> None:
        """Deletes the backend's entities (idempotent)."""
        self.backend.close()

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ---- commands -----------------------------------------------------------------------------

    def stamp_ns(self) -> int:
        """The stamp for a command sent now: ``tick × period`` once a lockstep step is known,
        else the wall clock."""
        return self._tick * self.period_ns if self._tick is not None else time.time_ns()

    def send(self, mode: int, u: Sequence[float], frame_id: str = "") -> SentCommand:
        """Checks (:func:`validate_command`, :class:`ValueError`) and sends one command."""
        m, vals = validate_command(mode, u, self.limits)
        stamp = self.stamp_ns()
        self.backend.send(int(m), vals, stamp, frame_id)
        self.sent += 1
        return SentCommand(stamp, int(m), vals, frame_id)

    def rates(self, thrust: float, wx: float, wy: float, wz: float) -> SentCommand:
        """MODE_RATES: collective thrust [m/s², mass-normalized] and body rates [rad/s, FLU],
        through the node's rate controller."""
        return self.send(Mode.RATES, (thrust, wx, wy, wz))

    def mixer(self, uc: float, up: float, uq: float, ur: float) -> SentCommand:
        """MODE_MIXER: the seed's mixer inputs, u_c [m/s²], u_p / u_q [N·m], u_r [N·m·k²]."""
        return self.send(Mode.MIXER, (uc, up, uq, ur))

    def motors(self, f1: float, f2: float, f3: float, f4: float) -> SentCommand:
        """MODE_MOTORS: motor thrusts [N] (1 front, 2 left, 3 back, 4 right)."""
        return self.send(Mode.MOTORS, (f1, f2, f3, f4))

    def idle(self) -> SentCommand:
        """All motors off (MODE_MOTORS, zeros)."""
        return self.motors(0.0, 0.0, 0.0, 0.0)

    # ---- state --------------------------------------------------------------------------------

    def pose(self) -> Pose | None:
        """Newest ``<ns>/pose`` (world)."""
        return self.backend.latest("pose")  # type: ignore[return-value]

    def twist(self) -> Twist | None:
        """Newest ``<ns>/twist`` (v and ω in world)."""
        return self.backend.latest("twist")  # type: ignore[return-value]

    def odom(self) -> Odometry | None:
        """Newest ``<ns>/odom`` (pose in world, twist in body)."""
        return self.backend.latest("odom")  # type: ignore[return-value]

    def imu(self) -> Imu | None:
        """Newest ``<ns>/imu`` (body; with the configured noise)."""
        return self.backend.latest("imu")  # type: ignore[return-value]

    def state(self) -> State | None:
        """The controller state (p, q, v world, ω body) of the newest odometry message."""
        o = self.odom()
        return None if o is None else o.state()

    def diagnostics(self) -> dict[str, str] | None:
        """The newest ``/diagnostics`` of the node (1 Hz of the node's clock) as key → value,
        e.g. ``"commands rejected"``, ``"failsafe"``; None before the first."""
        return self.backend.diagnostics()

    # ---- waiting, reset, stepping ---------------------------------------------------------------

    @staticmethod
    def wait_for(
        predicate: Callable[[], T], timeout: float, interval: float = 0.001, what: str = ""
    ) -> T:
        """Polls ``predicate`` every ``interval`` s until it returns something truthy, and returns
        that; raises :class:`TimeoutError` after ``timeout`` s (wall clock). A predicate that
        raises (e.g. on ``None`` state before the first sample) counts as false until the
        deadline, where its exception is chained to the TimeoutError."""
        deadline = time.monotonic() + timeout
        last_exc: Exception | None = None
        while True:
            try:
                v = predicate()
                if v:
                    return v
                last_exc = None
            except (TypeError, AttributeError, IndexError, KeyError) as e:
                last_exc = e
            if time.monotonic() >= deadline:
                name = what or getattr(predicate, "__name__", repr(predicate))
                raise TimeoutError(f"timed out after {timeout} s waiting for {name}") from last_exc
            time.sleep(interval)

    def reset(self, timeout: float = 5.0) -> str:
        """``~/reset``: the vehicle back at the node's ``initial_state`` (the command is kept).
        Returns the node's message; :class:`RuntimeError` if it refused, :class:`TimeoutError`
        without a reply."""
        ok, message = self.backend.call_reset(timeout)
        if not ok:
            raise RuntimeError(f"~/reset failed: {message}")
        return message

    @property
    def tick(self) -> int | None:
        """The node's tick after the last :meth:`step` (None before)."""
        return self._tick

    def at_tick(self, tick: int) -> None:
        """Tells the commander its node is at ``tick`` (a :class:`~quadsim_commander.fleet.Fleet`
        stepped it): commands sent next are stamped ``tick × period``."""
        self._tick = int(tick)

    @property
    def sim_time(self) -> float | None:
        """``tick × period`` in seconds (None before the first :meth:`step`)."""
        return None if self._tick is None else self._tick * self.period_ns * 1e-9

    def step(self, ticks: int = 1, timeout: float | None = None, wait_state: bool = True) -> int:
        """Lockstep: advances the node ``ticks`` ticks (0 asks for the current tick) and returns
        the tick reached. With ``wait_state``, also waits until pose, twist, odom and imu of that
        tick have arrived. :class:`RuntimeError` when the node is not in lockstep (it answers
        ``success = false``); :class:`TimeoutError` without a reply or state."""
        if not 0 <= int(ticks) < 2**32:
            raise ValueError(f"ticks must be in 0..2**32-1 (got {ticks})")
        if timeout is None:
            # A round trip is ~1 ms here, but a lost reply waits for the node's next heartbeat
            # (up to 1 s) and a loaded 2-core machine stalls for longer now and then.
            timeout = 10.0 + ticks * 5e-4
        deadline = time.monotonic() + timeout
        ok, tick = self.backend.call_step(int(ticks), timeout)
        if not ok:
            raise RuntimeError(
                "~/step answered success=false: the node is not in lockstep mode (start it "
                "with `--ros-args -p clock:=lockstep`), or it stopped"
            )
        self._tick = tick
        if wait_state and ticks > 0:
            want = tick * self.period_ns

            def arrived() -> bool:
                for which in STATE_TOPICS:
                    m = self.backend.latest(which)
                    if m is None or m.stamp_ns < want:
                        return False
                return True

            self.wait_for(
                arrived,
                max(0.5, deadline - time.monotonic()),
                interval=0.0002,
                what=f"the state of tick {tick} (stamp {want} ns; is rate_hz "
                f"{1e9 / self.period_ns:g} the node's?)",
            )
        return tick

    def __repr__(self) -> str:
        b = self.backend
        return (
            f"Commander({b.namespace or '/'}/{b.target}, domain {b.domain}, backend {b.name}, "
            f"tick {self._tick})"
        )


def connect(**kwargs: Any) -> Commander:
    """Shorthand for :meth:`Commander.connect`."""
    return Commander.connect(**kwargs)
