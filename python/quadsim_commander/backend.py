"""The interface every commander backend implements (:class:`Backend`), and how one is chosen.

A backend owns the transport: one DDS participant (Cyclone DDS Python) or one rclpy node, with

* a command writer on ``<ns>/cmd`` (best effort, keep-last 1, as docs/node.md's topic table says),
* keep-last-1 readers of ``<ns>/pose``, ``twist``, ``odom``, ``imu`` and ``/diagnostics``
  (reliable: they match the node's reliable writers and never hold more than the newest sample),
* clients of ``<ns>/<node>/reset`` (std_srvs/Trigger) and ``<ns>/<node>/step``
  (quadsim_msgs/Step), in the rmw_cyclonedds request/reply wire form the node serves.

Backends do no validation and keep no commander state: :class:`~quadsim_commander.Commander`
does. ``send`` is deliberately raw (any mode, any numbers), so that tests can check the node's own
rejection of bad commands.
"""

from __future__ import annotations

import abc
import importlib.util
import os
from collections.abc import Sequence
from typing import Any, Literal

from .state import Imu, Odometry, Pose, Twist

StateTopic = Literal["pose", "twist", "odom", "imu"]
#: The per-tick state topics, in the order the node publishes them.
STATE_TOPICS: tuple[StateTopic, ...] = ("pose", "twist", "odom", "imu")
BackendName = Literal["auto", "cyclonedds", "rclpy"]


class BackendUnavailable(RuntimeError):
    """The backend asked for cannot be used here (its Python packages are missing)."""


class Backend(abc.ABC):
    """One connection to a quadsim node (``namespace``, node name ``target``) on ``domain``."""

    #: ``"cyclonedds"`` or ``"rclpy"``.
    name: str
    namespace: str
    domain: int
    target: str

    @abc.abstractmethod
    def send(self, mode: int, u: Sequence[float], stamp_ns: int, frame_id: str = "") -> None:
        """Writes one ``quadsim_msgs/Command`` as given (no checks)."""

    @abc.abstractmethod
    def latest(self, which: StateTopic) -> Pose | Twist | Odometry | Imu | None:
        """The newest sample received on state topic ``which``, converted; None before the
        first."""

    @abc.abstractmethod
    def diagnostics(self) -> dict[str, str] | None:
        """The newest ``/diagnostics`` status of the node as key → value (see
        :func:`~quadsim_commander.state.diagnostics_from_msg`); None before the first."""

    @abc.abstractmethod
    def call_reset(self, timeout: float) -> tuple[bool, str]:
        """``~/reset``: (success, message). Raises :class:`TimeoutError` with no reply."""

    @abc.abstractmethod
    def call_step(self, ticks: int, timeout: float) -> tuple[bool, int]:
        """``~/step``: (success, tick reached). Raises :class:`TimeoutError` with no reply."""

    @abc.abstractmethod
    def node_seen(self) -> bool:
        """Whether the ROS graph announces the node ``<namespace>/<target>``."""

    @abc.abstractmethod
    def ready(self) -> bool:
        """Whether our command writer matched the node's subscription and both service servers
        matched our clients."""

    @abc.abstractmethod
    def close(self) -> None:
        """Deletes every entity; idempotent."""


def resolve_domain(domain: int | None) -> int:
    """``domain`` if given, else ``ROS_DOMAIN_ID`` (0 when unset or empty), as rcl reads it."""
    if domain is None:
        text = os.environ.get("ROS_DOMAIN_ID", "").strip()
        domain = int(text) if text else 0
    if not 0 <= int(domain) <= 232:
        raise ValueError(f"ROS domain id must be 0..232 (got {domain})")
    return int(domain)


def normalize_namespace(ns: str) -> str:
    """``quad``, ``/quad`` and ``/quad/`` → ``/quad``; ``""`` and ``/`` → ``""`` (the root, so
    that ``f"{ns}/pose"`` is ``/pose``)."""
    t = ns.strip("/")
    return f"/{t}" if t else ""


def service_base(namespace: str, target: str) -> str:
    """Where the node's services are: ``<namespace>/<target>``, or ``target`` itself when it is
    absolute (a fleet vehicle ``/quad3`` of the node ``/quadsim``)."""
    return target if target.startswith("/") else f"{namespace}/{target}"


def node_of(namespace: str, target: str) -> tuple[str, str]:
    """The node's (namespace, name) in the graph (see :func:`service_base`)."""
    ns, _, name = service_base(namespace, target).rpartition("/")
    return ns or "/", name


def rclpy_available() -> bool:
    """Whether ``rclpy`` and ``quadsim_msgs`` (built from the repo's ``msg/``) can be imported
    (without importing them)."""
    return all(importlib.util.find_spec(m) is not None for m in ("rclpy", "quadsim_msgs"))


def open_backend(
    backend: BackendName,
    namespace: str,
    domain: int,
    node_name: str,
    target: str,
    participant: Any = None,
) -> Backend:
    """Opens the named backend; ``auto`` takes rclpy where it (and quadsim_msgs) is importable,
    else Cyclone DDS. ``participant``: a Cyclone ``DomainParticipant`` to create the entities
    in (several backends sharing one: a :class:`~quadsim_commander.fleet.Fleet`), cyclonedds
    only."""
    if backend == "auto":
        backend = "rclpy" if rclpy_available() else "cyclonedds"
    if backend == "cyclonedds":
        try:
            from .backend_cyclonedds import CycloneBackend
        except ImportError as e:
            raise BackendUnavailable(
                f"cyclonedds backend: {e} (pip install 'quadsim-commander[cyclonedds]')"
            ) from e
        return CycloneBackend(namespace, domain, node_name, target, participant)
    if participant is not None:
        raise ValueError("a shared participant needs the cyclonedds backend")
    if backend == "rclpy":
        try:
            from .backend_rclpy import RclpyBackend
        except ImportError as e:
            raise BackendUnavailable(
                f"rclpy backend: {e}; install ROS 2 Jazzy's rclpy (pip install "
                "'quadsim-commander[rclpy]', or source /opt/ros/jazzy/setup.bash) and build the "
                "repo's msg/ into quadsim_msgs (tests/jazzy/build-msgs VENV, or colcon and "
                "source install/setup.bash)"
            ) from e
        return RclpyBackend(namespace, domain, node_name, target)
    raise ValueError(f"unknown backend {backend!r} (auto, cyclonedds or rclpy)")
