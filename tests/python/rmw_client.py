"""An rclpy client of a lockstep node, run as a child process on the RMW its environment chooses
(:func:`rmw.rmw_env`), for test_rmw_mixed_graph.py::

    python rmw_client.py DOMAIN [NAMESPACE]

It subscribes to ``<ns>/pose`` (reliable, keep last 1000; raw: the stamp read from the CDR),
makes ``~/step`` (quadsim_msgs/Step) and ``~/get_entity_state`` (Simulation Interfaces) clients,
waits for both services and the pose writer, calls each once and prints a line ``@rmw_client``
then JSON ``{"ready": rmw, "ticks": [...]}`` (so marked: Fast DDS prints its log on stdout). Then it reads commands from stdin, one a line:
``run N`` makes N rounds of ``step(1)`` then ``get_entity_state("quad")`` and prints one such
line with what came back (:func:`run`); ``quit`` ends it. A reply that does not come within 10 s
is counted as missing, never waited for longer."""

from __future__ import annotations

import json
import struct
import sys
import threading
import time

TIMEOUT = 10.0
MARK = "@rmw_client "


def say(obj: dict) -> None:
    print(MARK + json.dumps(obj), flush=True)


class Client:
    def __init__(self, domain: int, ns: str):
        import rclpy
        from geometry_msgs.msg import PoseStamped
        from quadsim_msgs.srv import Step
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.node import Node
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from simulation_interfaces.srv import GetEntityState

        self.rmw = rclpy.get_rmw_implementation_identifier()
        self.Step, self.GetEntityState = Step, GetEntityState
        self.ctx = Context()
        self.ctx.init(args=[], domain_id=domain)
        self.node = Node("rmw_client", context=self.ctx, start_parameter_services=False)
        self.lock = threading.Lock()
        self.stamps: set[int] = set()

        def on_pose(m: bytes) -> None:
            sec, nsec = struct.unpack_from("<iI", m, 4)
            with self.lock:
                self.stamps.add(sec * 1_000_000_000 + nsec)

        qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
        self.pose_topic = f"{ns}/pose"
        self.node.create_subscription(PoseStamped, self.pose_topic, on_pose, qos, raw=True)
        self.step = self.node.create_client(Step, f"{ns}/quadsim/step")
        self.entity = self.node.create_client(GetEntityState, f"{ns}/quadsim/get_entity_state")
        self.ex = SingleThreadedExecutor(context=self.ctx)
        self.ex.add_node(self.node)
        self.thread = threading.Thread(target=self.ex.spin, daemon=True)
        self.thread.start()

    def ready(self) -> list[int]:
        assert self.step.wait_for_service(timeout_sec=20), "no ~/step service"
        assert self.entity.wait_for_service(timeout_sec=20), "no ~/get_entity_state service"
        end = time.monotonic() + 20
        while self.node.count_publishers(self.pose_topic) == 0 and time.monotonic() < end:
            time.sleep(0.05)
        assert self.node.count_publishers(self.pose_topic) > 0, "no pose writer"
        time.sleep(0.5)
        # One call of each first: on Fast DDS the first request after discovery may wait for a
        # repair (heartbeat period 3 s), which would count in the figure.
        rep = self.step.call(self.Step.Request(ticks=1), timeout_sec=TIMEOUT)
        assert rep is not None and rep.success, rep
        ent = self.entity.call(self.GetEntityState.Request(entity="quad"), timeout_sec=TIMEOUT)
        assert ent is not None, "no get_entity_state reply"
        return [rep.tick]

    def run(self, n: int) -> dict:
        """N rounds; returns the ticks the step replies gave, the missing replies, the
        get_entity_state replies that were not RESULT_OK or not in ``world`` (as text), the own
        ticks whose pose did not arrive, and the step round trip (calls/s over the step calls'
        time alone)."""
        ticks: list[int] = []
        missing = {"step": 0, "get_entity_state": 0}
        bad: list[str] = []
        step_time = 0.0
        t_all = time.monotonic()
        for _ in range(n):
            t0 = time.monotonic()
            rep = self.step.call(self.Step.Request(ticks=1), timeout_sec=TIMEOUT)
            step_time += time.monotonic() - t0
            if rep is None:
                missing["step"] += 1
            elif not rep.success:
                bad.append(f"step: {rep.message}")
            else:
                ticks.append(rep.tick)
            ent = self.entity.call(self.GetEntityState.Request(entity="quad"), timeout_sec=TIMEOUT)
            if ent is None:
                missing["get_entity_state"] += 1
            elif ent.result.result != ent.result.RESULT_OK or ent.state.header.frame_id != "world":
                bad.append(f"get_entity_state: {ent.result} {ent.state.header.frame_id!r}")
        wall = time.monotonic() - t_all
        # The pose of each tick this client stepped (reliable: all of them), within 5 s.
        want = {t * 1_000_000 for t in ticks}
        end = time.monotonic() + 5
        while time.monotonic() < end:
            with self.lock:
                if want <= self.stamps:
                    break
            time.sleep(0.01)
        with self.lock:
            no_pose = sorted(t // 1_000_000 for t in want - self.stamps)
        return {
            "rmw": self.rmw,
            "ticks": ticks,
            "missing": missing,
            "bad": bad,
            "no_pose": no_pose,
            "step_calls_per_s": len(ticks) / step_time if step_time > 0 else 0.0,
            "rounds_per_s": n / wall if wall > 0 else 0.0,
        }

    def close(self) -> None:
        self.ex.shutdown(timeout_sec=2.0)
        self.node.destroy_node()
        self.ctx.try_shutdown()
        self.thread.join(timeout=2.0)


def main() -> int:
    domain = int(sys.argv[1])
    ns = sys.argv[2] if len(sys.argv) > 2 else "/quad"
    c = Client(domain, ns)
    say({"ready": c.rmw, "ticks": c.ready()})
    for line in sys.stdin:
        cmd = line.split()
        if cmd[:1] == ["run"]:
            say(c.run(int(cmd[1])))
        elif cmd == ["quit"]:
            break
        else:
            say({"error": f"unknown command {line!r}"})
    c.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
