"""The rclpy backend: a plain rclpy node on ROS 2 Jazzy, with ``quadsim_msgs`` built from ``msg/``.

Needs Jazzy's rclpy and message packages (``pip install 'quadsim-commander[rclpy]'``: the
ros-jazzy wheels from PyPI; or a sourced ``/opt/ros/jazzy/setup.bash``) and ``quadsim_msgs``,
which no index has: build the repo's ``msg/`` (``tests/jazzy/build-msgs VENV`` into a venv with
those wheels, or ``colcon build --base-paths msg && source install/setup.bash``).

Importing this module imports rclpy; :mod:`quadsim_commander` only does so when this backend is
asked for (or ``auto`` finds rclpy).

* Its own :class:`rclpy.context.Context` (initialized with the commander's domain id, no signal
  handlers) and node, spun by a :class:`~rclpy.executors.SingleThreadedExecutor` on a background
  thread, so that a program can use several commanders and keep its own rclpy setup. One thread:
  rclpy's MultiThreadedExecutor hands every callback to a thread pool, and at the node's 4 kHz of
  state messages that overhead kept it far behind (measured: ~200-600 callbacks a second per
  topic instead of 1000, and service replies waiting up to 1.5 s behind them).
* State subscriptions reliable, volatile, keep-last 1 (the node's reliable state writers match
  them: docs/node.md, Topics); each callback only stores the message, converted
  when asked for.
* Command publisher best effort, volatile, keep-last 1 (the node's subscription is best effort).
* ``<ns>/<node>/reset`` (std_srvs/Trigger) and ``<ns>/<node>/step`` (quadsim_msgs/Step): the
  caller's thread sends with ``call_async`` and waits on an event that the future's done
  callback sets (in the executor thread); it never blocks inside a callback, so nothing waits
  for it there. A request times out and is dropped after ``timeout``; it is never resent, since
  a resent ``step`` could be executed twice.

**RMW.** Any: the node answers both the rmw_fastrtps_cpp (Jazzy's default) and the
rmw_cyclonedds_cpp request/reply forms, detected per request.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Sequence
from typing import Any

import rclpy  # noqa: F401  (fails early and clearly when ROS 2 is not sourced)
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped, TwistStamped
from nav_msgs.msg import Odometry
from quadsim_msgs.msg import Command
from quadsim_msgs.srv import Step
from rclpy.client import Client
from rclpy.context import Context
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.utilities import get_rmw_implementation_identifier
from sensor_msgs.msg import Imu
from std_srvs.srv import Trigger

from .backend import Backend, StateTopic, node_of, service_base
from .state import CONVERT, Mode, diagnostics_from_msg

assert (Command.MODE_RATES, Command.MODE_MIXER, Command.MODE_MOTORS) == (
    Mode.RATES,
    Mode.MIXER,
    Mode.MOTORS,
), "quadsim_msgs/Command modes differ from quadsim_commander.Mode: rebuild msg/"

STATE_MSGS: dict[str, type] = {
    "pose": PoseStamped,
    "twist": TwistStamped,
    "odom": Odometry,
    "imu": Imu,
}

STATE_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)
CMD_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1,
    reliability=ReliabilityPolicy.BEST_EFFORT,
    durability=DurabilityPolicy.VOLATILE,
)


class RclpyBackend(Backend):
    """See :class:`~quadsim_commander.backend.Backend`; ``node_name`` names our rclpy node
    (in the root namespace)."""

    name = "rclpy"

    def __init__(self, namespace: str, domain: int, node_name: str, target: str):
        self.namespace = namespace
        self.domain = domain
        self.target = target
        self._closed = False
        self._latest: dict[str, Any] = {}
        self._context = Context()
        # No ROS arguments of ours: the program's argv is its own business.
        self._context.init(args=[], domain_id=domain)
        try:
            self.rmw = get_rmw_implementation_identifier()
            self._node = Node(node_name, context=self._context, start_parameter_services=False)
            self._subs = [
                self._node.create_subscription(
                    msg_type, f"{namespace}/{which}", self._store(which), STATE_QOS
                )
                for which, msg_type in STATE_MSGS.items()
            ]
            self._subs.append(
                self._node.create_subscription(
                    DiagnosticArray, "/diagnostics", self._store("diagnostics"), STATE_QOS
                )
            )
            self._pub = self._node.create_publisher(Command, f"{namespace}/cmd", CMD_QOS)
            base = service_base(namespace, target)
            self._reset = self._node.create_client(Trigger, f"{base}/reset")
            self._step = self._node.create_client(Step, f"{base}/step")
            self._executor = SingleThreadedExecutor(context=self._context)
            self._executor.add_node(self._node)
            self._stop = threading.Event()
            self._spin_error: BaseException | None = None
            self._thread = threading.Thread(
                target=self._spin, name="quadsim-commander-rclpy", daemon=True
            )
            self._thread.start()
        except BaseException:
            self._context.try_shutdown()
            raise

    def _spin(self) -> None:
        """The executor thread: every callback (state, diagnostics, service replies) runs here."""
        try:
            while not self._stop.is_set() and self._context.ok():
                self._executor.spin_once(timeout_sec=0.1)
        except ExternalShutdownException:
            pass
        # Not swallowed: a callback raised, and calls fail with it instead of hanging.
        except BaseException as e:  # noqa: BLE001
            self._spin_error = e

    def _store(self, which: str) -> Callable[[Any], None]:
        def callback(msg: Any) -> None:
            self._latest[which] = msg  # one reference assignment: atomic under the GIL

        return callback

    # ---- Backend ------------------------------------------------------------------------------

    def send(self, mode: int, u: Sequence[float], stamp_ns: int, frame_id: str = "") -> None:
        m = Command()
        m.header.stamp = Time(sec=stamp_ns // 1_000_000_000, nanosec=stamp_ns % 1_000_000_000)
        m.header.frame_id = frame_id
        m.mode = int(mode)
        m.u = [float(x) for x in u]
        self._pub.publish(m)

    def latest(self, which: StateTopic) -> Any:
        m = self._latest.get(which)
        return None if m is None else CONVERT[which](m)

    def diagnostics(self) -> dict[str, str] | None:
        m = self._latest.get("diagnostics")
        return None if m is None else diagnostics_from_msg(m)

    def _call(self, client: Client, request: Any, timeout: float) -> Any:
        """Sends ``request`` once the server is discovered and waits (in the caller's thread)
        for its reply; :class:`TimeoutError` without either in ``timeout`` s."""
        deadline = time.monotonic() + timeout
        while not client.service_is_ready():
            self._check_spinning()
            if time.monotonic() >= deadline:
                raise TimeoutError(f"no server for {client.srv_name} in {timeout} s ({self.rmw})")
            time.sleep(0.005)
        done = threading.Event()
        future = client.call_async(request)
        future.add_done_callback(lambda _f: done.set())
        while not done.wait(min(0.1, max(0.0, deadline - time.monotonic()))):
            self._check_spinning()
            if time.monotonic() >= deadline:
                client.remove_pending_request(future)
                raise TimeoutError(f"no reply from {client.srv_name} in {timeout} s ({self.rmw})")
        exc = future.exception()
        if exc is not None:
            raise exc
        return future.result()

    def _check_spinning(self) -> None:
        if self._spin_error is not None:
            raise RuntimeError(f"the rclpy executor thread failed: {self._spin_error!r}")
        if not self._thread.is_alive():
            raise RuntimeError("the rclpy executor thread is not running (backend closed?)")

    def call_reset(self, timeout: float) -> tuple[bool, str]:
        rep = self._call(self._reset, Trigger.Request(), timeout)
        return bool(rep.success), str(rep.message)

    def call_step(self, ticks: int, timeout: float) -> tuple[bool, int]:
        rep = self._call(self._step, Step.Request(ticks=int(ticks)), timeout)
        return bool(rep.success), int(rep.tick)

    def node_seen(self) -> bool:
        ns, name = node_of(self.namespace, self.target)
        return (name, ns) in self._node.get_node_names_and_namespaces()

    def ready(self) -> bool:
        return bool(
            self._pub.get_subscription_count() > 0
            and self._reset.service_is_ready()
            and self._step.service_is_ready()
        )

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        try:
            self._stop.set()
            self._executor.wake()
            self._thread.join(timeout=2.0)
            self._executor.shutdown(timeout_sec=2.0)
            self._node.destroy_node()
        finally:
            self._context.try_shutdown()
