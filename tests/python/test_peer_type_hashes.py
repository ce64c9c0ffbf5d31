"""End to end: the raw Cyclone DDS endpoints of the suite's peer (``quadsim_dds.Peer``) and of the
commander's Cyclone backend announce their types' Jazzy hashes, as rclpy's graph sees them, on
rmw_fastrtps_cpp and on rmw_cyclonedds_cpp (rclpy in a child process, :mod:`rclpy_graph`), with
a node in the same graph; and rclpy on rmw_cyclonedds_cpp warns of none of them (``Failed to
parse type hash``)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from commander_testing import rclpy_missing
from rmw import TYPE_HASH, cyclonedds_missing, rmw_env

WHY = rclpy_missing()
pytestmark = pytest.mark.skipif(WHY is not None, reason=f"real Jazzy rclpy not here: {WHY}")

HERE = Path(__file__).parent


def _rmws() -> list:
    why = cyclonedds_missing()
    skip = pytest.mark.skip(reason=f"rclpy on Cyclone DDS not here: {why}") if why else ()
    return ["rmw_fastrtps_cpp", pytest.param("rmw_cyclonedds_cpp", marks=skip)]


@pytest.mark.parametrize("rmw", _rmws())
def test_the_peers_and_the_commanders_endpoints_carry_their_type_hashes(
    rmw, start_node, make_peer, dds_domain
):
    from quadsim_commander.backend_cyclonedds import CycloneBackend
    from quadsim_commander.dds_types import (
        Command_,
        DiagnosticArray_,
        Imu_,
        Odometry_,
        ParticipantEntitiesInfo_,
        PoseStamped_,
        Step_Request_,
        Step_Response_,
        Trigger_Request_,
        Trigger_Response_,
        TwistStamped_,
    )

    from quadsim_dds.types import Clock_, TFMessage_
    from rcl_types import GetParameters_Request_, GetParameters_Response_
    from sim_types import GetSimulationState_Request_, GetSimulationState_Response_

    start_node(record=False)
    peer = make_peer()
    peer.command_writer(reliable=True)
    peer.state("pose")
    peer.subscribe("/diagnostics", DiagnosticArray_)
    peer.subscribe("/clock", Clock_, reliable=False)
    peer.subscribe("/tf", TFMessage_)
    rep = peer.call(
        "get_parameters",
        GetParameters_Request_(names=["rate_hz"]),
        GetParameters_Response_,
        timeout=15,
    )
    assert len(rep.values) == 1, rep
    peer.call(
        "get_simulation_state",
        GetSimulationState_Request_(),
        GetSimulationState_Response_,
        timeout=15,
    )
    commander = CycloneBackend("/quad", dds_domain, "unused", "quadsim")
    try:
        srv = "rq/quad/quadsim/{}Request", "rr/quad/quadsim/{}Reply"
        # (kind, DDS topic): (endpoints of the peer and the commander, their type)
        want = {
            ("pub", "rt/quad/cmd"): (2, Command_),
            ("sub", "rt/quad/pose"): (2, PoseStamped_),
            ("sub", "rt/quad/twist"): (1, TwistStamped_),
            ("sub", "rt/quad/odom"): (1, Odometry_),
            ("sub", "rt/quad/imu"): (1, Imu_),
            ("sub", "rt/diagnostics"): (2, DiagnosticArray_),
            ("sub", "rt/clock"): (1, Clock_),
            ("sub", "rt/tf"): (1, TFMessage_),
            ("sub", "ros_discovery_info"): (2, ParticipantEntitiesInfo_),
            ("pub", srv[0].format("reset")): (2, Trigger_Request_),
            ("sub", srv[1].format("reset")): (2, Trigger_Response_),
            ("pub", srv[0].format("step")): (2, Step_Request_),
            ("sub", srv[1].format("step")): (2, Step_Response_),
            ("pub", srv[0].format("get_parameters")): (1, GetParameters_Request_),
            ("sub", srv[1].format("get_parameters")): (1, GetParameters_Response_),
            ("pub", srv[0].format("get_simulation_state")): (1, GetSimulationState_Request_),
            ("sub", srv[1].format("get_simulation_state")): (1, GetSimulationState_Response_),
        }
        prefixes = [dp.guid.bytes[:12].hex() for dp in (peer.dp, commander._live().dp)]
        spec = [[kind, topic, n] for (kind, topic), (n, _) in want.items()]
        run = subprocess.run(
            [sys.executable, str(HERE / "rclpy_graph.py"), str(dds_domain)]
            + [json.dumps(prefixes), json.dumps(spec), "30"],
            env=rmw_env(rmw),
            cwd=HERE,
            capture_output=True,
            text=True,
            timeout=120,
        )
    finally:
        commander.close()
    out = f"--- stdout\n{run.stdout}\n--- stderr\n{run.stderr[-4000:]}"
    assert run.returncode == 0, out
    seen = json.loads(run.stdout.strip().splitlines()[-1])
    # Every endpoint of the two participants on those topics (no_mangle: the DDS type names),
    # each with its type's hash.
    got = sorted((kind, topic, ty, h) for kind, topic, ty, h in seen)
    expected = sorted(
        (kind, topic, cls.__idl_typename__, cls.TYPE_HASH)
        for (kind, topic), (n, cls) in want.items()
        for _ in range(n)
    )
    assert got == expected, out
    if rmw == "rmw_cyclonedds_cpp":
        # rmw_cyclonedds_cpp warns of each endpoint it discovers without a parsable hash: of
        # none (the peer's, the commander's, the node's).
        assert [m.group("topic") for m in TYPE_HASH.finditer(run.stderr)] == [], out
