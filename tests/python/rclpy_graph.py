"""Run as a child process (rclpy on the RMW of its environment, :func:`rmw.rmw_env`): what the
ROS graph of rclpy shows of the endpoints of some DDS participants.

    python rclpy_graph.py DOMAIN PREFIXES WANT TIMEOUT

``PREFIXES``: a JSON list of participant GUID prefixes (24 hex digits each); ``WANT``: a JSON
list of ``[kind, topic, count]`` (``kind`` ``pub`` or ``sub``, ``topic`` the DDS name, e.g.
``rt/quad/cmd``, ``rq/quad/quadsim/resetRequest``, ``ros_discovery_info``). Waits until rclpy's
graph holds ``count`` endpoints of those participants of each kind on each topic (at most
``TIMEOUT`` s), then prints (stdout, one JSON list) ``[kind, topic, type, hash]`` of every such
endpoint, and exits 0 when each count was reached, 1 when not. Opens a DDS participant: run it
only inside ``tests/isolated``."""

from __future__ import annotations

import json
import sys
import time


def main() -> int:
    from rclpy.context import Context
    from rclpy.node import Node

    domain, prefixes = int(sys.argv[1]), set(json.loads(sys.argv[2]))
    want, timeout = json.loads(sys.argv[3]), float(sys.argv[4])
    ctx = Context()
    ctx.init(args=[], domain_id=domain)
    node = Node("rclpy_graph", context=ctx, start_parameter_services=False)
    get = {"pub": node.get_publishers_info_by_topic, "sub": node.get_subscriptions_info_by_topic}

    def ours() -> list[list]:
        return [
            [kind, topic, i.topic_type, str(i.topic_type_hash)]
            for kind, topic, _ in want
            for i in get[kind](topic, no_mangle=True)
            if bytes(i.endpoint_gid[:12]).hex() in prefixes
        ]

    def complete(seen: list[list]) -> bool:
        return all(sum(1 for s in seen if s[:2] == [kind, topic]) >= n for kind, topic, n in want)

    deadline = time.monotonic() + timeout
    seen = ours()
    while not complete(seen) and time.monotonic() < deadline:
        time.sleep(0.05)
        seen = ours()
    print(json.dumps(seen))
    node.destroy_node()
    ctx.try_shutdown()
    return 0 if complete(seen) else 1


if __name__ == "__main__":
    sys.exit(main())
