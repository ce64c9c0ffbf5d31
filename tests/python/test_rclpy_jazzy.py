"""End to end with a real ROS 2 Jazzy rclpy (PyPI wheels, rmw_fastrtps_cpp: Jazzy's default RMW)
against the node: it finds the node and its topics with their types, receives the state topics
at 1 kHz with default QoS, and its service calls (Fast DDS's "enhanced" request/reply form) are
answered in the same node run as the Cyclone peer's (the 16-byte-header form), each once.

tests/run installs rclpy into the test venv and builds msg/ with Jazzy's rosidl; without them
these tests skip, loudly, with the reason."""

from __future__ import annotations

import threading
import time

import pytest

from commander_testing import rclpy_missing

WHY = rclpy_missing()
pytestmark = pytest.mark.skipif(WHY is not None, reason=f"real Jazzy rclpy not here: {WHY}")

STATE = {
    "pose": "geometry_msgs/msg/PoseStamped",
    "twist": "geometry_msgs/msg/TwistStamped",
    "odom": "nav_msgs/msg/Odometry",
    "imu": "sensor_msgs/msg/Imu",
}


class Rclpy:
    """One rclpy node on its own context; :meth:`spin` starts its executor thread once its
    entities exist (an executor already waiting does not see entities created later)."""

    def __init__(self, domain: int):
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.node import Node

        self.rmw = rclpy.get_rmw_implementation_identifier()
        self.ctx = Context()
        self.ctx.init(args=[], domain_id=domain)
        self.node = Node("jazzy_probe", context=self.ctx, start_parameter_services=False)
        self.ex = SingleThreadedExecutor(context=self.ctx)
        self.ex.add_node(self.node)
        self.thread = threading.Thread(target=self.ex.spin, daemon=True)

    def spin(self) -> None:
        self.thread.start()

    def wait(self, cond, timeout: float) -> bool:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if cond():
                return True
            time.sleep(0.05)
        return cond()

    def close(self) -> None:
        self.ex.shutdown(timeout_sec=2.0)
        if self.thread.is_alive():
            self.thread.join(timeout=2.0)
        self.node.destroy_node()
        self.ctx.try_shutdown()


@pytest.fixture
def jazzy(dds_domain):
    r = Rclpy(dds_domain)
    yield r
    r.close()


def test_rclpy_on_fast_dds_sees_the_node_and_gets_the_state_at_1khz(start_node, jazzy):
    from geometry_msgs.msg import PoseStamped, TwistStamped
    from nav_msgs.msg import Odometry
    from sensor_msgs.msg import Imu

    assert jazzy.rmw == "rmw_fastrtps_cpp", jazzy.rmw
    start_node(record=False)
    n = jazzy.node
    stamps: dict[str, list[int]] = {k: [] for k in STATE}
    last: dict[str, object] = {}

    def keep(which):
        def cb(m):
            stamps[which].append(m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec)
            last[which] = m

        return cb

    types_by = {"pose": PoseStamped, "twist": TwistStamped, "odom": Odometry, "imu": Imu}
    # Default QoS: reliable, volatile, keep last 10.
    subs = [n.create_subscription(types_by[k], f"/quad/{k}", keep(k), 10) for k in STATE]
    jazzy.spin()
    assert jazzy.wait(lambda: ("quadsim", "/quad") in n.get_node_names_and_namespaces(), 15), (
        n.get_node_names_and_namespaces()
    )

    def types():
        return dict(n.get_topic_names_and_types())

    want = {f"/quad/{k}": [v] for k, v in STATE.items()}
    want["/quad/cmd"] = ["quadsim_msgs/msg/Command"]
    assert jazzy.wait(lambda: all(types().get(t) == ty for t, ty in want.items()), 10), types()
    assert jazzy.wait(lambda: all(stamps.values()), 10), {k: len(v) for k, v in stamps.items()}
    time.sleep(0.5)
    first = {k: len(v) for k, v in stamps.items()}
    time.sleep(5.0)
    got = {}
    for k, v in stamps.items():
        window = v[first[k]:]
        # Samples whose stamps fall in the window, out of the ticks the node ran in it (one
        # sample per 1 ms tick): what arrived, not how fast Python counted it.
        span_ticks = round((window[-1] - window[0]) / 1e6) + 1
        got[k] = (len(set(window)), span_ticks)
    print("rclpy (Fast DDS) received / ticks in 5 s:", got)
    for k, (n_got, ticks) in got.items():
        assert ticks >= 4900, (k, got)  # the node kept its rate
        assert n_got >= 0.99 * ticks, (k, got)
    imu = last["imu"]
    assert imu.header.frame_id == "base_link"
    assert abs(imu.linear_acceleration.z - 9.81) < 0.05, imu.linear_acceleration
    for s in subs:
        n.destroy_subscription(s)


def test_services_answer_rclpy_on_fast_dds_and_the_cyclone_peer_in_one_run(
    start_node, make_peer, jazzy
):
    from quadsim_msgs.srv import Step
    from std_srvs.srv import Trigger

    node = start_node(params={"clock": "lockstep"})
    peer = make_peer()
    n = jazzy.node
    step = n.create_client(Step, "/quad/quadsim/step")
    reset = n.create_client(Trigger, "/quad/quadsim/reset")
    jazzy.spin()
    assert step.wait_for_service(timeout_sec=15) and reset.wait_for_service(timeout_sec=15)

    def rclpy_step(ticks: int, timeout: float = 5.0) -> int:
        rep = step.call(Step.Request(ticks=ticks), timeout_sec=timeout)
        assert rep is not None and rep.success, rep
        return rep.tick

    # The first call after discovery may wait for Fast DDS to repair the request (its
    # heartbeat period is 3 s) if it went out before the node's reader knew the client.
    assert rclpy_step(10, timeout=10.0) == 10
    rep = peer.step(10)
    assert rep.success and rep.tick == 20, rep  # one step each: neither was served twice
    assert rclpy_step(5) == 25
    rep = peer.step(5)
    assert rep.success and rep.tick == 30, rep
    r = reset.call(Trigger.Request(), timeout_sec=5.0)
    assert r is not None and r.success and "reset" in r.message, r
    assert peer.call_reset(timeout=5).success
    # After the resets, stepping starts again from where the clock stands, once per request.
    t = rclpy_step(1)
    rep = peer.step(1)
    assert rep.success and rep.tick == t + 1, (t, rep)
    node.stop()  # asserts a clean exit
