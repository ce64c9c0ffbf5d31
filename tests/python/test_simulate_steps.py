"""The Simulation Interfaces ``SimulateSteps`` action (``~/simulate_steps``) from a real Jazzy
rclpy ``ActionClient`` (Fast DDS: the enhanced request form), and its ``send_goal`` and
``get_result`` from a Cyclone DDS client in the rmw_cyclonedds header form, against a lockstep
node (paused at start): a goal of 500 steps gets feedback and SUCCEEDED and exactly 500 more
poses, a cancel mid-way stops it with CANCELED, a goal while playing is ABORTED with
OPERATION_FAILED, a second goal while one runs is rejected; the endpoints announce Jazzy's type
hashes (those of the build's ``share/simulation_interfaces/action/SimulateSteps.json``).

Without the Jazzy wheels these tests skip, loudly, with the reason."""

from __future__ import annotations

import json
import sys
import threading
import time
import uuid
from pathlib import Path

import pytest

from commander_testing import rclpy_missing

WHY = rclpy_missing()
pytestmark = pytest.mark.skipif(WHY is not None, reason=f"real Jazzy rclpy not here: {WHY}")
ACTION = "/quad/quadsim/simulate_steps"


class Stepper:
    """An rclpy ActionClient of ``SimulateSteps`` on its own context, subscribed to /quad/pose
    (raw; counting poses) and a Simulation Interfaces client to play and pause."""

    def __init__(self, domain: int):
        from geometry_msgs.msg import PoseStamped
        from rclpy.action import ActionClient
        from rclpy.context import Context
        from rclpy.executors import MultiThreadedExecutor
        from rclpy.node import Node
        from simulation_interfaces.action import SimulateSteps
        from simulation_interfaces.srv import SetSimulationState

        self.ctx = Context()
        self.ctx.init(args=[], domain_id=domain)
        self.node = Node("stepper", context=self.ctx, start_parameter_services=False)
        self.client = ActionClient(self.node, SimulateSteps, ACTION)
        self.set_state = self.node.create_client(
            SetSimulationState, "/quad/quadsim/set_simulation_state"
        )
        self.lock = threading.Lock()
        self.poses = 0
        self.feedback: list[tuple[int, int]] = []

        def on_pose(_: bytes) -> None:
            with self.lock:
                self.poses += 1

        self.node.create_subscription(PoseStamped, "/quad/pose", on_pose, 1000, raw=True)
        # Every feedback message on the wire (rclpy's ActionClient stops calling back once
        # the result is in, and the last feedback may come after it).
        self.wire: list[tuple[int, int]] = []

        def on_wire(m) -> None:
            with self.lock:
                self.wire.append((m.feedback.completed_steps, m.feedback.remaining_steps))

        fb = SimulateSteps.Impl.FeedbackMessage
        self.node.create_subscription(fb, f"{ACTION}/_action/feedback", on_wire, 1000)
        self.ex = MultiThreadedExecutor(context=self.ctx)
        self.ex.add_node(self.node)
        self.thread = threading.Thread(target=self.ex.spin, daemon=True)
        self.thread.start()
        assert self.client.wait_for_server(timeout_sec=20.0), "no SimulateSteps server"
        assert self.set_state.wait_for_service(timeout_sec=20.0)
        end = time.monotonic() + 10.0
        while self.node.count_publishers("/quad/pose") == 0 and time.monotonic() < end:
            time.sleep(0.05)

    def on_feedback(self, msg) -> None:
        with self.lock:
            self.feedback.append((msg.feedback.completed_steps, msg.feedback.remaining_steps))

    def send(self, steps: int):
        from simulation_interfaces.action import SimulateSteps

        goal = SimulateSteps.Goal(steps=steps)
        return wait(self.client.send_goal_async(goal, feedback_callback=self.on_feedback))

    def state(self, state: int) -> None:
        from simulation_interfaces.msg import SimulationState
        from simulation_interfaces.srv import SetSimulationState

        req = SetSimulationState.Request(state=SimulationState(state=state))
        rep = wait(self.set_state.call_async(req))
        assert rep.result.result in (1, 101), rep  # OK, or already in that state

    def pose_count(self, quiet: float = 0.3) -> int:
        """The poses received, once none has arrived for ``quiet`` s."""
        n = -1
        while True:
            with self.lock:
                now = self.poses
            if now == n:
                return now
            n = now
            time.sleep(quiet)

    def close(self) -> None:
        self.ex.shutdown(timeout_sec=2.0)
        self.node.destroy_node()
        self.ctx.try_shutdown()
        self.thread.join(timeout=2.0)


def wait(future, timeout: float = 30.0):
    end = time.monotonic() + timeout
    while not future.done() and time.monotonic() < end:
        time.sleep(0.01)
    assert future.done(), f"no answer in {timeout} s"
    return future.result()


def test_a_goal_steps_exactly_its_steps_with_feedback_and_a_cancel_stops_one(
    start_node, dds_domain
):
    from action_msgs.msg import GoalStatus
    from simulation_interfaces.msg import Result, SimulationState

    node = start_node(params={"clock": "lockstep"}, record=False)
    s = Stepper(dds_domain)
    try:
        before = s.pose_count()
        t0 = time.monotonic()
        handle = s.send(500)
        assert handle.accepted
        res = wait(handle.get_result_async())
        wall = time.monotonic() - t0
        assert res.status == GoalStatus.STATUS_SUCCEEDED, res
        assert res.result.result.result == Result.RESULT_OK, res
        after = s.pose_count()
        assert after - before == 500, (before, after)
        with s.lock:
            fb = list(s.feedback)
        assert fb, "no feedback through the ActionClient"
        assert all(done + left == 500 for done, left in fb), fb
        assert [d for d, _ in fb] == sorted(d for d, _ in fb)
        # On the wire: one feedback per batch of 5 steps, the last with nothing left.
        end = time.monotonic() + 5.0
        while time.monotonic() < end and s.wire[-1:] != [(500, 0)]:
            time.sleep(0.05)
        with s.lock:
            wire = list(s.wire)
        assert wire == [(d, 500 - d) for d in range(5, 501, 5)], wire
        print(f"500 steps in {wall:.3f} s with {len(wire)} feedbacks", file=sys.stderr)

        # A long goal, canceled after its first feedback: CANCELED, short of its steps.
        s.feedback.clear()
        handle = s.send(1_000_000)
        assert handle.accepted
        # A second goal while one runs is rejected.
        assert not s.send(10).accepted
        end = time.monotonic() + 20.0
        while not s.feedback and time.monotonic() < end:
            time.sleep(0.01)
        assert s.feedback, "no feedback from the long goal"
        cancel = wait(handle.cancel_goal_async())
        assert cancel.return_code == 0 and len(cancel.goals_canceling) == 1, cancel
        res = wait(handle.get_result_async())
        assert res.status == GoalStatus.STATUS_CANCELED, res
        done = s.feedback[-1][0]
        assert 0 < done < 1_000_000, done
        assert "canceled after" in res.result.result.error_message, res

        # Playing: a goal is accepted and aborted with OPERATION_FAILED, nothing stepped.
        s.state(SimulationState.STATE_PLAYING)
        handle = s.send(100)
        res = wait(handle.get_result_async())
        assert res.status == GoalStatus.STATUS_ABORTED, res
        assert res.result.result.result == Result.RESULT_OPERATION_FAILED, res
        assert "not paused" in res.result.result.error_message, res
    finally:
        s.close()
    summary = node.stop()
    assert "0 undecodable" in summary.text, summary.text


def test_the_action_endpoints_announce_jazzys_type_hashes(start_node, dds_domain):
    """What rclpy's graph sees of the action: its services and topics with the types and
    RIHS01 hashes of the build's json (the hashes Jazzy's rosidl computes)."""
    start_node(params={"clock": "lockstep"}, record=False)
    stepper = Stepper(dds_domain)
    try:
        check_hashes(stepper.node)
    finally:
        stepper.close()


def check_hashes(n) -> None:
    import simulation_interfaces

    share = Path(simulation_interfaces.__file__).parents[3] / "share"
    if not (share / "simulation_interfaces").is_dir():
        share = Path(sys.prefix) / "share"
    hashes = {}
    for f in [
        share / "simulation_interfaces/action/SimulateSteps.json",
        share / "action_msgs/msg/GoalStatusArray.json",
        share / "action_msgs/srv/CancelGoal.json",
    ]:
        for t in json.loads(f.read_text())["type_hashes"]:
            hashes[t["type_name"]] = t["hash_string"]
    want = {
        f"{ACTION}/_action/feedback": "simulation_interfaces/action/SimulateSteps_FeedbackMessage",
        f"{ACTION}/_action/status": "action_msgs/msg/GoalStatusArray",
    }
    for topic, ty in want.items():
        infos = n.get_publishers_info_by_topic(topic)
        assert len(infos) == 1, (topic, infos)
        assert infos[0].topic_type == ty
        assert str(infos[0].topic_type_hash) == hashes[ty], (topic, infos[0].topic_type_hash)
    services = dict(n.get_service_names_and_types())
    assert services[f"{ACTION}/_action/send_goal"] == [
        "simulation_interfaces/action/SimulateSteps_SendGoal"
    ]
    assert services[f"{ACTION}/_action/get_result"] == [
        "simulation_interfaces/action/SimulateSteps_GetResult"
    ]
    assert services[f"{ACTION}/_action/cancel_goal"] == ["action_msgs/srv/CancelGoal"]
    # The request and reply topics' hashes: the service's `_Request` and `_Response`
    # messages', as Jazzy's rmw announces them.
    for name, ty in [
        ("send_goal", "simulation_interfaces/action/SimulateSteps_SendGoal"),
        ("get_result", "simulation_interfaces/action/SimulateSteps_GetResult"),
        ("cancel_goal", "action_msgs/srv/CancelGoal"),
    ]:
        rq = n.get_subscriptions_info_by_topic(f"rq{ACTION}/_action/{name}Request", no_mangle=True)
        rr = n.get_publishers_info_by_topic(f"rr{ACTION}/_action/{name}Reply", no_mangle=True)
        assert {str(i.topic_type_hash) for i in rq} == {hashes[ty + "_Request"]}, (name, rq)
        assert {str(i.topic_type_hash) for i in rr} == {hashes[ty + "_Response"]}, (name, rr)


def test_a_cyclone_client_sends_a_goal_and_gets_its_result_in_the_header_form(
    start_node, dds_domain
):
    """The rmw_cyclonedds request form (16-byte header {client guid, seq}) on send_goal and
    get_result, with no settling pause before the first request: the replies wait for the
    client's reply reader."""
    from cyclonedds.domain import DomainParticipant
    from quadsim_commander.backend_cyclonedds import ServiceClient

    from action_types import ResultRep, ResultReq, SendRep, SendReq

    node = start_node(params={"clock": "lockstep"}, record=False)
    dp = DomainParticipant(dds_domain)
    ServiceClient.SETTLE = 0.0  # no pause: the node must hold replies until we match
    try:
        send = ServiceClient(dp, f"{ACTION}/_action/send_goal", SendReq, SendRep)
        get = ServiceClient(dp, f"{ACTION}/_action/get_result", ResultReq, ResultRep)
        gid = list(uuid.uuid4().bytes)
        rep = send.call(SendReq(goal_id=gid, steps=50), timeout=20.0)
        assert rep.accepted, rep
        res = get.call(ResultReq(goal_id=gid), timeout=20.0)
        assert (res.status, res.result) == (4, 1), res  # SUCCEEDED, RESULT_OK
        unknown = get.call(ResultReq(goal_id=[9] * 16), timeout=20.0)
        assert unknown.status == 0, unknown  # STATUS_UNKNOWN
    finally:
        ServiceClient.SETTLE = 0.1
    summary = node.stop()
    services = [ln for ln in summary.text.splitlines() if "services:" in ln]
    assert services and "0 undecodable" in services[0], summary.text
    print(services[0].strip(), file=sys.stderr)
