"""The node's services in the ROS 2 graph, as a real Jazzy rclpy (rmw_fastrtps_cpp) sees them by
node: ``get_service_names_and_types_by_node`` lists every service the node serves with its type
(``~/reset``, ``~/step``, the six parameter services, the eleven Simulation Interfaces services
and, in a fleet, each vehicle's ``/<name>/reset``), since the servers' raw endpoints are in the
node's ``ros_discovery_info`` entry (vendor/ros2-client patch 1); a spawned vehicle's reset joins
the list and a deleted one's leaves it. The endpoints ros2-client makes itself
(``ros_discovery_info``, ``/rosout``, ``/parameter_events``) announce their Jazzy type hash
(patch 2).

Without the Jazzy wheels these tests skip, loudly, with the reason."""

from __future__ import annotations

import json
import sys
import threading
import time
from pathlib import Path

import pytest

from commander_testing import rclpy_missing

WHY = rclpy_missing()
pytestmark = pytest.mark.skipif(WHY is not None, reason=f"real Jazzy rclpy not here: {WHY}")

TRIGGER = "std_srvs/srv/Trigger"
PARAMETER_SERVICES = {
    "list_parameters": "ListParameters",
    "describe_parameters": "DescribeParameters",
    "get_parameters": "GetParameters",
    "set_parameters": "SetParameters",
    "get_parameter_types": "GetParameterTypes",
    "set_parameters_atomically": "SetParametersAtomically",
}
SIM_SERVICES = [
    "GetSimulatorFeatures",
    "ResetSimulation",
    "StepSimulation",
    "GetSimulationState",
    "SetSimulationState",
    "GetEntities",
    "GetEntitiesStates",
    "GetEntityState",
    "SetEntityState",
    "SpawnEntity",
    "DeleteEntity",
]


def snake(camel: str) -> str:
    return "".join("_" + c.lower() if c.isupper() else c for c in camel).lstrip("_")


def node_services(fq: str) -> dict[str, list[str]]:
    """Every service node ``fq`` serves under its own name, with its type."""
    want = {f"{fq}/reset": [TRIGGER], f"{fq}/step": ["quadsim_msgs/srv/Step"]}
    want |= {f"{fq}/{s}": [f"rcl_interfaces/srv/{t}"] for s, t in PARAMETER_SERVICES.items()}
    want |= {f"{fq}/{snake(t)}": [f"simulation_interfaces/srv/{t}"] for t in SIM_SERVICES}
    assert len(want) == 2 + 6 + 11
    return want


def jazzy_hash(ty: str) -> str:
    """The RIHS01 hash of ``pkg/msg/Type`` as Jazzy's rosidl wrote it into
    ``share/<pkg>/msg/<Type>.json`` (the wheels' in the venv): not ros2-client's."""
    pkg, kind, name = ty.split("/")
    path = Path(sys.prefix) / "share" / pkg / kind / f"{name}.json"
    return json.loads(path.read_text())["type_hashes"][0]["hash_string"]


class Probe:
    """One rclpy node on its own context, spinning in a thread."""

    def __init__(self, domain: int):
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.node import Node

        self.ctx = Context()
        self.ctx.init(args=[], domain_id=domain)
        self.node = Node("graph_probe", context=self.ctx, start_parameter_services=False)
        self.ex = SingleThreadedExecutor(context=self.ctx)
        self.ex.add_node(self.node)
        self.thread = threading.Thread(target=self.ex.spin, daemon=True)
        self.thread.start()

    def services_of(self, name: str, namespace: str) -> dict[str, list[str]]:
        """The services of node ``namespace``/``name`` (an action's, under ``/_action/``, left
        out: not these tests' subject), each with its types."""
        from rclpy.node import NodeNameNonExistentError

        try:
            got = self.node.get_service_names_and_types_by_node(name, namespace)
        except NodeNameNonExistentError:
            return {}
        return {s: sorted(t) for s, t in got if "/_action/" not in s}

    def wait(self, cond, timeout: float) -> bool:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if cond():
                return True
            time.sleep(0.1)
        return cond()

    def close(self) -> None:
        self.ex.shutdown(timeout_sec=2.0)
        self.node.destroy_node()
        self.ctx.try_shutdown()
        self.thread.join(timeout=2.0)


@pytest.fixture
def probe(dds_domain):
    p = Probe(dds_domain)
    yield p
    p.close()


def test_every_service_of_the_node_is_listed_by_node_with_its_type(start_node, probe):
    start_node(params={"clock": "lockstep"}, record=False)
    want = node_services("/quad/quadsim")
    assert probe.wait(lambda: probe.services_of("quadsim", "/quad") == want, 20), sorted(
        set(want) ^ set(probe.services_of("quadsim", "/quad"))
    )
    # The node's topics are still its own (the entry lists both).
    pubs = dict(probe.node.get_publisher_names_and_types_by_node("quadsim", "/quad"))
    assert pubs.get("/quad/pose") == ["geometry_msgs/msg/PoseStamped"], pubs
    subs = dict(probe.node.get_subscriber_names_and_types_by_node("quadsim", "/quad"))
    assert subs.get("/quad/cmd") == ["quadsim_msgs/msg/Command"], subs


def test_a_fleet_lists_each_vehicles_reset_and_a_deleted_vehicles_leaves(start_node, probe):
    from geometry_msgs.msg import PoseStamped
    from simulation_interfaces.msg import Result
    from simulation_interfaces.srv import DeleteEntity, SpawnEntity

    start_node(params={"fleet.count": 2, "clock": "lockstep"}, record=False)
    want = node_services("/quadsim")
    want |= {"/quad0/reset": [TRIGGER], "/quad1/reset": [TRIGGER]}

    def listed():
        return probe.services_of("quadsim", "/")

    def diff():
        return sorted(set(want) ^ set(listed()))

    assert probe.wait(lambda: listed() == want, 20), diff()

    def call(srv, ty, **fields):
        c = probe.node.create_client(ty, f"/quadsim/{srv}")
        try:
            assert c.wait_for_service(timeout_sec=10), srv
            rep = c.call(ty.Request(**fields), timeout_sec=10)
            assert rep is not None, f"{srv}: no reply in 10 s"
            return rep
        finally:
            probe.node.destroy_client(c)

    pose = PoseStamped()
    pose.header.frame_id = "world"
    pose.pose.position.x, pose.pose.position.y = 5.0, 5.0
    pose.pose.orientation.w = 1.0
    r = call("spawn_entity", SpawnEntity, name="scout", initial_pose=pose)
    assert (r.result.result, r.entity_name) == (Result.RESULT_OK, "scout"), r
    want["/scout/reset"] = [TRIGGER]
    assert probe.wait(lambda: listed() == want, 20), diff()

    for name in ["scout", "quad1"]:
        r = call("delete_entity", DeleteEntity, entity=name)
        assert r.result.result == Result.RESULT_OK, (name, r)
        del want[f"/{name}/reset"]
        assert probe.wait(lambda: listed() == want, 20), (name, diff())
    # Its topics left the node's list too.
    pubs = dict(probe.node.get_publisher_names_and_types_by_node("quadsim", "/"))
    assert "/quad0/pose" in pubs and "/quad1/pose" not in pubs, pubs


def test_ros2_clients_own_endpoints_carry_their_jazzy_type_hash(start_node, probe):
    start_node(params={"clock": "lockstep"}, record=False)
    n = probe.node
    topics = {
        "ros_discovery_info": "rmw_dds_common/msg/ParticipantEntitiesInfo",
        "/rosout": "rcl_interfaces/msg/Log",
        "/parameter_events": "rcl_interfaces/msg/ParameterEvent",
    }

    def ours(topic: str):
        infos = n.get_publishers_info_by_topic(topic, no_mangle=not topic.startswith("/"))
        return [i for i in infos if (i.node_namespace, i.node_name) == ("/quad", "quadsim")]

    # /parameter_events has two: ros2-client's own (unused) and quadsim's.
    count = {"ros_discovery_info": 1, "/rosout": 1, "/parameter_events": 2}
    assert probe.wait(lambda: all(len(ours(t)) == k for t, k in count.items()), 20), {
        t: ours(t) for t in topics
    }
    got = {t: sorted(str(i.topic_type_hash) for i in ours(t)) for t in topics}
    want = {t: [jazzy_hash(ty)] * count[t] for t, ty in topics.items()}
    assert got == want
