"""End to end with a real ROS 2 Jazzy rclpy (PyPI wheels, rmw_fastrtps_cpp: Jazzy's default RMW)
against the node: it finds the node and its topics with their types, receives the state topics
at 1 kHz with default QoS, and its service calls (Fast DDS's "enhanced" request/reply form) are
answered in the same node run as the Cyclone peer's (the 16-byte-header form), each once.

tests/run installs rclpy into the test venv and builds msg/ with Jazzy's rosidl; without them
these tests skip, loudly, with the reason. test_rclpy_cyclonedds.py runs this module again with
rclpy on rmw_cyclonedds_cpp (a child pytest)."""

from __future__ import annotations

import collections
import os
import struct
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

    # Fast DDS unless test_rclpy_cyclonedds.py runs this module on Cyclone (tests/python/rmw.py).
    assert jazzy.rmw == os.environ.get("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp"), jazzy.rmw
    start_node(record=False)
    n = jazzy.node
    stamps: dict[str, list[int]] = {k: [] for k in STATE}
    last: dict[str, collections.deque] = {}
    lock = threading.Lock()

    def keep(which):
        # Serialized messages (raw=True): the header stamp is read from the CDR (after the
        # 4-byte encapsulation: int32 sec, uint32 nanosec) and each callback stays cheap, so
        # what is counted is what rclpy received, not how fast Python deserializes 4 kHz.
        def cb(m: bytes):
            sec, nsec = struct.unpack_from("<iI", m, 4)
            stamps[which].append(sec * 1_000_000_000 + nsec)
            with lock:
                last.setdefault(which, collections.deque(maxlen=100)).append(m)

        return cb

    types_by = {"pose": PoseStamped, "twist": TwistStamped, "odom": Odometry, "imu": Imu}
    # Default QoS: reliable, volatile, keep last 10.
    subs = [n.create_subscription(types_by[k], f"/quad/{k}", keep(k), 10, raw=True) for k in STATE]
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
    idle0 = _cpu_idle()
    time.sleep(5.0)
    idle = _cpu_idle(idle0)
    got = {}
    for k, v in stamps.items():
        window = v[first[k] :]
        # Samples whose stamps fall in the window, out of the ticks the node ran in it (one
        # sample per 1 ms tick): what arrived, not how fast Python counted it.
        span_ticks = round((window[-1] - window[0]) / 1e6) + 1
        got[k] = (len(set(window)), span_ticks)
    print(f"rclpy ({jazzy.rmw}) received / ticks in 5 s: {got}; machine idle {idle:.0%}")
    # A Python subscriber takes 4 kHz only with a CPU to spare: keep-last 10 is 10 ms of slack.
    # On a saturated machine (other processes took the CPUs) the 99 % bar measures the
    # machine, so it then asks only for a third (a stalled node gives far less) and says so.
    saturated = idle < 0.15
    if saturated and any(n < 0.99 * ticks for n, ticks in got.values()):
        print(f"WARNING: machine saturated (idle {idle:.0%}): the 99 % bar was not applied")
    bar = 0.33 if saturated else 0.99
    for k, (n_got, ticks) in got.items():
        assert ticks >= 4900, (k, got)  # the node kept its rate
        assert n_got >= bar * ticks, (k, got, f"idle {idle:.0%}")
    from rclpy.serialization import deserialize_message

    with lock:
        last = {k: list(v) for k, v in last.items()}
    pose = deserialize_message(last["pose"][-1], PoseStamped)
    assert pose.header.frame_id == "world" and abs(pose.pose.orientation.w - 1.0) < 1e-9, pose
    imus = [deserialize_message(m, Imu) for m in last["imu"]]
    assert all(m.header.frame_id == "base_link" for m in imus)
    # The default IMU noise is 0.032 m/s² per sample (1σ): the mean of the last 100 is ±0.003.
    z = sum(m.linear_acceleration.z for m in imus) / len(imus)
    assert abs(z - 9.81) < 0.02, z
    for s in subs:
        n.destroy_subscription(s)


def _cpu_idle(since: tuple[int, int] | None = None):
    """/proc/stat's (idle, total) jiffies now; with ``since``, the idle fraction since then."""
    with open("/proc/stat") as f:
        xs = [int(x) for x in f.readline().split()[1:]]
    now = (xs[3] + xs[4], sum(xs))  # idle + iowait
    if since is None:
        return now
    return (now[0] - since[0]) / max(1, now[1] - since[1])


def _jazzy_hash(ty: str) -> str:
    """The RIHS01 hash of ``pkg/msg/Type`` or ``pkg/srv/Type`` as Jazzy's rosidl wrote it into
    ``share/<pkg>/<msg|srv>/<Type>.json`` (the wheels', or msg/'s build): not quadsim's."""
    import json
    import sys
    from pathlib import Path

    pkg, kind, name = ty.split("/")
    part = ""  # a service's ``_Request`` or ``_Response``: their hashes are in its file
    for suffix in ("_Request", "_Response"):
        if kind == "srv" and name.endswith(suffix):
            name, part = name.removesuffix(suffix), suffix
    # The wheels and tests/jazzy/build-msgs install into the venv's prefix.
    path = Path(sys.prefix) / "share" / pkg / kind / f"{name}.json"
    want = f"{pkg}/{kind}/{name}{part}"
    found = json.loads(path.read_text())["type_hashes"]
    return next(t["hash_string"] for t in found if t["type_name"] == want)


def test_every_endpoint_carries_its_jazzy_type_hash(start_node, jazzy):
    # (/tf is left out: PyPI has no tf2_msgs wheel to take its hash from; /clock is published
    # in lockstep only.)
    start_node(record=False)
    n = jazzy.node
    jazzy.spin()
    writers = {
        "/quad/pose": "geometry_msgs/msg/PoseStamped",
        "/quad/twist": "geometry_msgs/msg/TwistStamped",
        "/quad/odom": "nav_msgs/msg/Odometry",
        "/quad/imu": "sensor_msgs/msg/Imu",
        "/diagnostics": "diagnostic_msgs/msg/DiagnosticArray",
        "/parameter_events": "rcl_interfaces/msg/ParameterEvent",
    }

    def ours(infos):
        return [i for i in infos if i.node_name == "quadsim" and i.node_namespace == "/quad"]

    def hashes(get, topic, **kw):
        return {str(i.topic_type_hash) for i in ours(get(topic, **kw))}

    assert jazzy.wait(lambda: all(ours(n.get_publishers_info_by_topic(t)) for t in writers), 15)
    assert jazzy.wait(lambda: ours(n.get_subscriptions_info_by_topic("/quad/cmd")), 15)
    got = {t: hashes(n.get_publishers_info_by_topic, t) for t in writers}
    got["/quad/cmd"] = hashes(n.get_subscriptions_info_by_topic, "/quad/cmd")
    want = {t: {_jazzy_hash(ty)} for t, ty in writers.items()}
    want["/quad/cmd"] = {_jazzy_hash("quadsim_msgs/msg/Command")}
    # ros2-client also creates a /parameter_events writer of its own for the node (never used:
    # the node's parameters are quadsim's): it carries the hash too (vendor/ros2-client patch 2).
    assert got == want
    # Services: the request reader announces the hash of the service's `_Request` message and
    # the reply writer that of its `_Response`, as Jazzy's rmw does (a Jazzy client's endpoints
    # announce the same).
    from test_node_graph import SIM_SERVICES as sim

    services = [
        ("reset", "std_srvs/srv/Trigger"),
        ("step", "quadsim_msgs/srv/Step"),
        ("get_parameters", "rcl_interfaces/srv/GetParameters"),
    ]
    # The Simulation Interfaces, against the standard's own build (tests/jazzy/build-msgs).
    services += [
        (
            "".join("_" + c.lower() if c.isupper() else c for c in t).lstrip("_"),
            f"simulation_interfaces/srv/{t}",
        )
        for t in sim
    ]
    for srv, ty in services:
        rq = n.get_subscriptions_info_by_topic(f"rq/quad/quadsim/{srv}Request", no_mangle=True)
        rr = n.get_publishers_info_by_topic(f"rr/quad/quadsim/{srv}Reply", no_mangle=True)
        assert {str(i.topic_type_hash) for i in rq} == {_jazzy_hash(ty + "_Request")}, (srv, rq)
        assert {str(i.topic_type_hash) for i in rr} == {_jazzy_hash(ty + "_Response")}, (srv, rr)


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


# ---- parameters -------------------------------------------------------------------------------


def _done(jazzy, future, timeout: float = 10.0):
    assert jazzy.wait(future.done, timeout), "no reply"
    return future.result()


def test_parameters_from_rclpy_list_get_set_take_effect_at_a_tick_and_resimulate(
    start_node, make_peer, jazzy, quadsim_bin
):
    import subprocess

    from rcl_interfaces.msg import ParameterType
    from rclpy.parameter import Parameter
    from rclpy.parameter_client import AsyncParameterClient

    from node_util import NOISE_OFF, read_recording
    from rcl_types import GetParameters_Request_, GetParameters_Response_

    node = start_node(
        params={
            **NOISE_OFF,
            "clock": "lockstep",
            "initial_state.position": [0.0, 0.0, 2.0],
            "command.initial": "hover",
            "command.failsafe": "cut",  # the failsafe drops the vehicle: visible in the state
            "use_sim_time": True,  # as a launch file passes it: reported as given
        }
    )
    peer = make_peer()
    client = AsyncParameterClient(jazzy.node, "/quad/quadsim")
    jazzy.spin()
    assert client.wait_for_services(timeout_sec=15), "no parameter services"

    names = _done(jazzy, client.list_parameters()).result.names
    for k in (
        "use_sim_time",
        "rate_hz",
        "airframe.mass",
        "command.timeout",
        "imu.gyro_noise_density",
    ):
        assert k in names, (k, names)
    values = _done(jazzy, client.get_parameters(["rate_hz", "command.timeout", "command.failsafe"]))
    got = [(v.type, v.double_value, v.string_value) for v in values.values]
    assert got == [
        (ParameterType.PARAMETER_DOUBLE, 1000.0, ""),
        (ParameterType.PARAMETER_DOUBLE, 0.5, ""),
        (ParameterType.PARAMETER_STRING, 0.0, "cut"),
    ], got
    desc = _done(jazzy, client.describe_parameters(["command.timeout", "airframe.mass"]))
    assert [d.read_only for d in desc.descriptors] == [False, True], desc

    # Hover commands, all taken at tick 0 (the node may match our writer a little after we
    # matched its reader: send a few); then 100 ticks on them.
    assert peer.wait_command_matched(reliable=True)
    for _ in range(25):
        peer.send_rates([9.81, 0.0, 0.0, 0.0], reliable=True)
        time.sleep(0.02)
    assert peer.step(100).tick == 100

    def set_(*params: Parameter) -> list:
        return list(_done(jazzy, client.set_parameters(list(params))).results)

    # A shorter timeout, at tick 100: the command of tick 0 is stale at tick 200 (not 500).
    ok = set_(Parameter("command.timeout", Parameter.Type.DOUBLE, 0.2))
    assert ok[0].successful, ok
    bad = set_(Parameter("command.timeout", Parameter.Type.DOUBLE, -1.0))
    assert not bad[0].successful and "command.timeout: must be > 0" in bad[0].reason, bad
    ro = set_(Parameter("airframe.mass", Parameter.Type.DOUBLE, 2.0))
    assert not ro[0].successful and "read-only" in ro[0].reason, ro
    given = _done(jazzy, client.get_parameters(["use_sim_time"])).values
    assert [(v.type, v.bool_value) for v in given] == [(1, True)], given
    assert set_(Parameter("use_sim_time", Parameter.Type.BOOL, False))[0].successful
    after = _done(jazzy, client.get_parameters(["command.timeout"])).values
    assert after[0].double_value == 0.2, after  # the refused change left the accepted one

    # The Cyclone peer (the other request/reply form) reads the same parameters.
    rep = peer.call(
        "get_parameters",
        GetParameters_Request_(names=["command.timeout"]),
        GetParameters_Response_,
        timeout=10,
    )
    assert [(v.type, v.double_value) for v in rep.values] == [(3, 0.2)], rep

    assert peer.step(300).tick == 400
    summary = node.stop()
    assert summary.accepted > 0 and summary.failsafe_engaged == 1, summary.text

    rec = read_recording(node.record)
    events = rec.topic("/parameter_events")
    assert len(events) == 1, events  # use_sim_time is not a config change
    log_time, ev = events[0]
    assert log_time == 100 * 1_000_000, log_time  # in effect from tick 100 (lockstep: t = 0 at 0)
    assert ev.node == "/quad/quadsim"
    assert [(p.name, p.value.double_value) for p in ev.changed_parameters] == [
        ("command.timeout", 0.2)
    ]
    # The failsafe cut the motors at tick 200 (0.2 s after the command): the vehicle falls.
    z = {stamp: m.pose.position.z for stamp, m in rec.topic("/quad/pose")}
    assert abs(z[150 * 1_000_000] - 2.0) < 0.01, z[150 * 1_000_000]
    assert z[400 * 1_000_000] < 1.9, z[400 * 1_000_000]

    # resim applies the recorded change at its tick: bit for bit (with the 0.5 s of the
    # recorded config it would diverge at tick 201).
    r = subprocess.run(
        [str(quadsim_bin), "resim", str(node.record)], capture_output=True, text=True
    )
    assert r.returncode == 0, r.stdout + r.stderr


def test_lockstep_from_rclpy_with_use_sim_time(start_node, dds_domain):
    """1000 ticks stepped from rclpy (10 at a time): 1000 poses, and the node's clock
    (use_sim_time, /clock from quadsim) reads 1.000 s."""
    from geometry_msgs.msg import PoseStamped
    from quadsim_msgs.srv import Step
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.parameter import Parameter

    start_node(params={"clock": "lockstep"}, record=False)
    ctx = Context()
    ctx.init(args=[], domain_id=dds_domain)
    node = Node(
        "jazzy_lockstep",
        context=ctx,
        parameter_overrides=[Parameter("use_sim_time", Parameter.Type.BOOL, True)],
    )
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    stamps: list[int] = []
    node.create_subscription(
        PoseStamped,
        "/quad/pose",
        lambda m: stamps.append(m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec),
        10,
    )
    step = node.create_client(Step, "/quad/quadsim/step")
    thread = threading.Thread(target=ex.spin, daemon=True)
    thread.start()
    try:
        assert step.wait_for_service(timeout_sec=15)
        assert node.get_clock().ros_time_is_active  # use_sim_time: the clock follows /clock
        # Wait until our pose reader is matched: a volatile reader gets only what comes after.
        deadline = time.monotonic() + 15
        while node.count_publishers("/quad/pose") == 0 and time.monotonic() < deadline:
            time.sleep(0.05)
        time.sleep(0.5)
        tick = None
        for _ in range(100):
            rep = step.call(Step.Request(ticks=10), timeout_sec=10.0)
            assert rep is not None and rep.success, rep
            tick = rep.tick
            # Keep-last 10 at the reader: take each step's 10 poses before the next.
            end = time.monotonic() + 5
            while (not stamps or stamps[-1] < tick * 1_000_000) and time.monotonic() < end:
                time.sleep(0.0005)
        assert tick == 1000
        end = time.monotonic() + 5
        while node.get_clock().now().nanoseconds < 1_000_000_000 and time.monotonic() < end:
            time.sleep(0.01)
        assert node.get_clock().now().nanoseconds == 1_000_000_000
        ticks = sorted(set(stamps))
        assert ticks[-1] == 1_000_000_000
        assert [t for t in ticks if t > 0] == [k * 1_000_000 for k in range(1, 1001)], len(ticks)
    finally:
        ex.shutdown(timeout_sec=2.0)
        node.destroy_node()
        ctx.try_shutdown()
        thread.join(timeout=2.0)


def test_rviz_topics_robot_description_and_markers_from_rclpy(start_node, jazzy):
    """What RViz's RobotModel and MarkerArray displays subscribe to, as they subscribe: the URDF
    on `/quad/robot_description` (reliable, transient local) reaches a subscriber created after
    the node published it, parses with a real URDF parser and has the configured airframe's
    geometry; `/quad/markers` decodes as `visualization_msgs/MarkerArray` with a rotor arrow on
    each arm of the "+" layout, sized by the hover thrust, and the path in the world frame."""
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from std_msgs.msg import String
    from urdf_parser_py.urdf import URDF
    from visualization_msgs.msg import Marker, MarkerArray

    arm, mass = 0.3, 1.2
    start_node(
        record=False,
        params={
            "airframe.arm_length": arm,
            "airframe.mass": mass,
            "initial_state.position": [1.0, 2.0, 3.0],
            "command.initial": "hover",
        },
    )
    time.sleep(1.0)  # the URDF went out at start: this subscriber joins late
    n = jazzy.node
    urdf: list[str] = []
    markers: list[MarkerArray] = []
    latched = QoSProfile(
        depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL
    )
    subs = [
        n.create_subscription(
            String, "/quad/robot_description", lambda m: urdf.append(m.data), latched
        ),
        n.create_subscription(MarkerArray, "/quad/markers", markers.append, 10),
    ]
    jazzy.spin()
    assert jazzy.wait(lambda: urdf and len(markers) >= 20, 15), (len(urdf), len(markers))
    assert subs

    robot = URDF.from_xml_string(urdf[0])
    assert [link.name for link in robot.links] == ["base_link"]
    link = robot.links[0]
    assert link.inertial.mass == pytest.approx(mass)
    visuals = {v.name: v for v in link.visuals}
    assert visuals["arm_x"].geometry.size[0] == pytest.approx(2 * arm)
    assert visuals["arm_y"].geometry.size[1] == pytest.approx(2 * arm)
    rotors = sorted(
        tuple(round(x, 9) for x in visuals[f"rotor_{i}"].origin.xyz[:2]) for i in range(1, 5)
    )
    assert rotors == sorted([(arm, 0.0), (0.0, arm), (-arm, 0.0), (0.0, -arm)])

    last = markers[-1]
    arrows = [m for m in last.markers if m.type == Marker.ARROW]
    (path,) = [m for m in last.markers if m.type == Marker.LINE_STRIP]
    assert len(arrows) == 4 and all(a.header.frame_id == "base_link" for a in arrows)
    bases = sorted((round(a.points[0].x, 9), round(a.points[0].y, 9)) for a in arrows)
    assert bases == rotors
    # Hovering (`command.initial: hover`): each motor gives m g / 4 of the 4 N maximum.
    hover = mass * 9.81 / 4 / 4.0
    for a in arrows:
        assert a.points[1].z - a.points[0].z == pytest.approx(hover * arm, rel=0.02)
    assert path.header.frame_id == "world"
    assert path.points[-1].x == pytest.approx(1.0, abs=0.01)
    assert path.points[-1].z == pytest.approx(3.0, abs=0.05)
