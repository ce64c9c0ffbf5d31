"""No lost replies: a client that calls the moment it has found a service may not be matched
yet by the node's reply writer (discovery runs both ways at its own pace), and a reply written
before that never reaches it. The node holds such a reply until the client's reply reader
matches (bounded, then written anyway and counted). Proved by many fresh clients each calling
at once, in both request/reply forms: rclpy on Fast DDS (the enhanced form, its reply reader
named in the request) and a Cyclone DDS client in the rmw_cyclonedds header form with no
settling pause (the suite's client otherwise waits 0.1 s after matching, for this reason).

Without the Jazzy wheels the rclpy half skips, loudly, with the reason."""

from __future__ import annotations

import re
import sys
import time

import pytest

from commander_testing import rclpy_missing

ROUNDS = 20


def held_replies(summary: str) -> tuple[int, int]:
    """(replies that waited for their client, of those written unmatched), from the node's
    exit summary."""
    m = re.search(r"(\d+) replies waited for their client's reply reader \((\d+) written", summary)
    assert m, summary
    return int(m.group(1)), int(m.group(2))


@pytest.mark.skipif(rclpy_missing() is not None, reason=f"no Jazzy rclpy: {rclpy_missing()}")
def test_fresh_rclpy_clients_calling_at_once_all_get_their_replies(start_node, dds_domain):
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from simulation_interfaces.srv import GetSimulatorFeatures
    from std_srvs.srv import Trigger

    node = start_node(record=False)
    took = []
    for i in range(ROUNDS):
        ctx = Context()
        ctx.init(args=[], domain_id=dds_domain)
        n = Node(f"caller{i}", context=ctx, start_parameter_services=False)
        ex = SingleThreadedExecutor(context=ctx)
        ex.add_node(n)
        try:
            # Answered at once by the DDS thread (the tightest race) and by the loop.
            for ty, name in [
                (GetSimulatorFeatures, "/quad/quadsim/get_simulator_features"),
                (Trigger, "/quad/quadsim/reset"),
            ]:
                c = n.create_client(ty, name)
                assert c.wait_for_service(timeout_sec=20.0), name
                t0 = time.monotonic()
                future = c.call_async(ty.Request())
                end = t0 + 15.0
                while not future.done() and time.monotonic() < end:
                    ex.spin_once(timeout_sec=0.01)
                assert future.done(), f"round {i}: no reply from {name} in 15 s"
                took.append(time.monotonic() - t0)
        finally:
            ex.shutdown()
            n.destroy_node()
            ctx.try_shutdown()
    summary = node.stop().text
    held, unmatched = held_replies(summary)
    took.sort()
    print(
        f"{len(took)} calls from fresh clients: reply in p50 {took[len(took) // 2] * 1e3:.1f} ms, "
        f"max {took[-1] * 1e3:.1f} ms; {held} replies held for their client, {unmatched} unmatched",
        file=sys.stderr,
    )
    assert unmatched == 0, summary


def test_fresh_cyclone_clients_calling_at_once_all_get_their_replies(start_node, dds_domain):
    from cyclonedds.domain import DomainParticipant
    from quadsim_commander.backend_cyclonedds import ServiceClient
    from quadsim_commander.dds_types import Trigger_Request_, Trigger_Response_

    node = start_node(record=False)
    dp = DomainParticipant(dds_domain)
    took = []
    settle = ServiceClient.SETTLE
    ServiceClient.SETTLE = 0.0
    try:
        for i in range(ROUNDS):
            c = ServiceClient(dp, "/quad/quadsim/reset", Trigger_Request_, Trigger_Response_)
            t0 = time.monotonic()
            rep = c.call(Trigger_Request_(), timeout=15.0)  # waits for the match, then calls
            took.append(time.monotonic() - t0)
            assert rep.success, (i, rep)
            del c
    finally:
        ServiceClient.SETTLE = settle
    summary = node.stop().text
    held, unmatched = held_replies(summary)
    took.sort()
    print(
        f"{ROUNDS} header-form calls from fresh clients: p50 {took[ROUNDS // 2] * 1e3:.1f} ms, "
        f"max {took[-1] * 1e3:.1f} ms; {held} replies held for their client, {unmatched} unmatched",
        file=sys.stderr,
    )
    assert unmatched == 0, summary
