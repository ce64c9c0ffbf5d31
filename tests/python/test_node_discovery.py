"""End to end: the node shows in ros_discovery_info under its (remappable) namespace and name,
and its topics and services follow the remap."""

from __future__ import annotations

import time

from quadsim_commander.dds_types import PoseStamped_

from node_util import NS_PER_MS, read_recording, stamp_ns


def test_node_discovery_default_name_and_leaving(start_node, make_peer):
    node = start_node(params={"clock": "lockstep"}, record=False)
    peer = make_peer()
    names = peer.node_names(timeout=5, expect=("/quad", "quadsim"))
    assert names == {("/quad", "quadsim")}, names
    node.stop()
    # On shutdown the node leaves the graph (its participant is disposed; it also publishes an
    # empty node list, which need not arrive before the participant goes).
    assert peer.wait_for(lambda: ("/quad", "quadsim") not in peer.node_names(timeout=0), 3), (
        peer.node_names(timeout=0)
    )


def test_node_discovery_remapped_namespace_and_name(start_node, make_peer):
    node = start_node(
        params={"clock": "lockstep"}, ros_args=("-r", "__ns:=/drone1", "-r", "__node:=sim")
    )
    peer = make_peer(namespace="/drone1", node="sim")
    names = peer.node_names(timeout=5, expect=("/drone1", "sim"))
    assert names == {("/drone1", "sim")}, names
    poses = peer.subscribe("pose", PoseStamped_)  # rt/drone1/pose
    default = peer.subscribe("/quad/pose", PoseStamped_)
    rep = peer.step(10)  # rq/drone1/sim/stepRequest
    assert rep.success and rep.tick == 10, rep
    assert peer.wait_for(lambda: len(poses) >= 10, 2), len(poses)
    time.sleep(0.1)
    assert [stamp_ns(p) for p in poses.values()] == [(i + 1) * NS_PER_MS for i in range(10)]
    assert len(default) == 0
    assert peer.call_reset(timeout=5).success  # rq/drone1/sim/resetRequest
    node.stop()
    rec = read_recording(node.record)
    assert rec.metadata["quadsim"]["node"] == "/drone1/sim"
    topics = {c.topic for c in rec.summary.channels.values()}
    assert {"/drone1/pose", "/drone1/twist", "/drone1/odom", "/drone1/imu", "/drone1/cmd"} <= topics
