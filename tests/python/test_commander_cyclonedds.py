"""The parts of the commander's Cyclone DDS backend that raw Cyclone DDS peers of a node use (the
suite's ``quadsim_dds.Peer`` is one): the QoS the node matches, the command message, service
clients in the rmw_cyclonedds form for any service of the node, and node discovery."""

from __future__ import annotations

import time
from collections.abc import Callable

import pytest
from cyclonedds.core import Policy, Qos
from cyclonedds.domain import DomainParticipant
from cyclonedds.util import duration
from quadsim_commander.backend_cyclonedds import (
    Discovery,
    ServiceClient,
    best_effort_qos,
    command_message,
    reliable_qos,
)
from quadsim_commander.dds_types import (
    MODE_MOTORS,
    Command_,
    Step_Request_,
    Step_Response_,
    Trigger_Request_,
    Trigger_Response_,
)

from rcl_types import GetParameters_Request_, GetParameters_Response_


def _wait(predicate: Callable[[], bool], timeout: float) -> bool:
    deadline = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() >= deadline:
            return False
        time.sleep(0.01)
    return True


def test_the_qos_helpers() -> None:
    reliable = Policy.Reliability.Reliable(duration(seconds=1))
    volatile, latched = Policy.Durability.Volatile, Policy.Durability.TransientLocal
    assert reliable_qos() == Qos(reliable, volatile, Policy.History.KeepLast(10))
    assert reliable_qos(1) == Qos(reliable, volatile, Policy.History.KeepLast(1))
    assert reliable_qos(100, transient_local=True) == Qos(
        reliable, latched, Policy.History.KeepLast(100)
    )
    best_effort = Policy.Reliability.BestEffort
    assert best_effort_qos() == Qos(best_effort, volatile, Policy.History.KeepLast(1))
    assert best_effort_qos(50) == Qos(best_effort, volatile, Policy.History.KeepLast(50))


def test_the_command_message_is_as_given() -> None:
    cmd = command_message(MODE_MOTORS, (1, 2.5, -3, 4), 12_000_000_345, frame_id="7")
    assert (cmd.header.stamp.sec, cmd.header.stamp.nanosec) == (12, 345)
    assert cmd.header.stamp.nanos() == 12_000_000_345
    assert (cmd.header.frame_id, cmd.mode) == ("7", MODE_MOTORS)
    assert cmd.u == [1.0, 2.5, -3.0, 4.0] and all(type(x) is float for x in cmd.u)
    assert Command_.deserialize(cmd.serialize()) == cmd
    # No checks: a bad command is sent as it is (tests of the node's rejection need that).
    assert command_message(9, [float("nan")] * 4, 0).mode == 9


def test_service_clients_and_discovery_against_a_node(start_node, dds_domain) -> None:
    node = start_node(params={"clock": "lockstep"}, record=False)
    dp = DomainParticipant(dds_domain)
    graph = Discovery(dp)
    assert _wait(lambda: ("/quad", "quadsim") in graph.nodes(), 5), graph.nodes()
    assert graph.nodes() == {("/quad", "quadsim")}

    # The node's own services, and one of the standard families (rcl_interfaces).
    step = ServiceClient(dp, "/quad/quadsim/step", Step_Request_, Step_Response_)
    first = step.call(Step_Request_(ticks=3), timeout=10)
    assert (first.success, first.tick) == (True, 3), first
    assert step.call(Step_Request_(ticks=2), timeout=10).tick == 5  # the next seq is answered
    reset = ServiceClient(dp, "/quad/quadsim/reset", Trigger_Request_, Trigger_Response_)
    assert _wait(reset.matched, 5)
    assert reset.call(Trigger_Request_(), timeout=10).success
    params = ServiceClient(
        dp, "/quad/quadsim/get_parameters", GetParameters_Request_, GetParameters_Response_
    )
    rep = params.call(GetParameters_Request_(names=["command.timeout"]), timeout=10)
    assert [(v.type, v.double_value) for v in rep.values] == [(3, 0.5)], rep

    nobody = ServiceClient(dp, "/quad/nobody/reset", Trigger_Request_, Trigger_Response_)
    with pytest.raises(TimeoutError, match="no server for /quad/nobody/reset"):
        nobody.call(Trigger_Request_(), timeout=0.3)
    assert not nobody.matched()

    node.stop()
    assert _wait(lambda: ("/quad", "quadsim") not in graph.nodes(), 3), graph.nodes()
