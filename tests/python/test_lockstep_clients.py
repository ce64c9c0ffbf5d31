"""Lockstep, one node, clients coming and going: a Cyclone DDS commander and an rclpy (Fast DDS)
commander take turns, each stepping 2600 ticks, past the reliable writers' 8192-sample
acknowledgement window. Every step's state arrives, and the node publishes without an error.
(With acknowledgements asked for only every 16 samples, the lossless writers' window filled and
a commander waited forever for the state of tick 8192.)"""

from __future__ import annotations

from quadsim_commander import Commander

from commander_testing import require_backend


def test_commanders_taking_turns_step_past_the_acknowledgement_window(start_node, dds_domain):
    require_backend("rclpy")
    node = start_node(params={"clock": "lockstep"}, record=False)
    tick = 0
    for backend in ("cyclonedds", "rclpy", "cyclonedds", "rclpy"):
        with Commander.connect("/quad", domain=dds_domain, backend=backend) as c:
            for _ in range(100):
                tick = c.step(1, timeout=10)  # waits for the tick's four state messages
            for _ in range(250):
                tick = c.step(10, timeout=10)
            assert c.state().stamp_ns == tick * 1_000_000, (backend, tick)
    assert tick == 4 * 2600
    summary = node.stop()
    assert summary.ticks == tick, summary.text
    assert "0 publish errors" in summary.text, summary.text
