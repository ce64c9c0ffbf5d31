"""The recording is the truth: a node session driven over DDS as a user would (random commands
from a Cyclone peer; ``~/reset``, a vehicle's own reset, parameter sets, and the Simulation
Interfaces from a real Jazzy rclpy: ``set_entity_state`` teleports, ``spawn_entity``,
``delete_entity``, ``reset_simulation``) is SIGKILLed mid-run, salvaged, and ``quadsim resim``
of the salvaged file is bit-identical over everything it holds; ``quadsim info`` lists its input
events from the recording's input stream. The same for a fleet of three. And a session ended
cleanly: the same resim, and the events ``info`` reads from the stream are those the closing
summary counts.

Without the Jazzy wheels these tests skip, loudly, with the reason."""

from __future__ import annotations

import random
import re
import subprocess
import time
from collections import Counter
from pathlib import Path

import pytest

from commander_testing import rclpy_missing

WHY = rclpy_missing()
pytestmark = pytest.mark.skipif(WHY is not None, reason=f"real Jazzy rclpy not here: {WHY}")


def quadsim(quadsim_bin: Path, *args: object) -> subprocess.CompletedProcess:
    return subprocess.run(
        [str(quadsim_bin), *map(str, args)], capture_output=True, text=True, timeout=120
    )


WORDS = {"spawned": "spawn", "deleted": "delete"}


def info_events(text: str) -> list[tuple[int, str]]:
    """The input events ``quadsim info`` lists: (tick, their kind, as the summary names it)."""
    found = re.findall(r"^  tick (\d+): (\w+)", text, re.MULTILINE)
    return [(int(t), WORDS.get(what, what)) for t, what in found]


class Flight:
    """One session's driver: the Cyclone peer sends commands, the rclpy client (the
    Simulation Interfaces and the parameter client) does the rest."""

    def __init__(self, peer, standard, node_name: str, rng: random.Random):
        self.peer, self.s, self.rng = peer, standard, rng
        self.node_name = node_name
        self.sent = 0

    def commands(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            u = [
                9.81 + self.rng.uniform(-1.5, 2.5),
                self.rng.uniform(-0.5, 0.5),
                self.rng.uniform(-0.5, 0.5),
                self.rng.uniform(-1.0, 1.0),
            ]
            self.peer.send_rates(u)
            self.sent += 1
            time.sleep(0.002)

    def teleport(self, entity: str, x: float, y: float, z: float) -> None:
        from geometry_msgs.msg import Point, Pose, Quaternion, Twist, Vector3
        from simulation_interfaces.msg import EntityState

        st = EntityState()
        st.header.frame_id = "world"
        st.pose = Pose(position=Point(x=x, y=y, z=z), orientation=Quaternion(w=1.0))
        st.twist = Twist(linear=Vector3(x=0.5, y=-0.25, z=1.0), angular=Vector3(z=0.3))
        # Jazzy's release (1.5.1): no set_* flags, pose and twist are both set.
        r = self.s.call("set_entity_state", entity=entity, state=st)
        assert r.result.result == r.result.RESULT_OK, r

    def spawn(self, name: str, x: float, y: float, z: float) -> None:
        from geometry_msgs.msg import PoseStamped

        p = PoseStamped()
        p.header.frame_id = "world"
        p.pose.position.x, p.pose.position.y, p.pose.position.z = x, y, z
        p.pose.orientation.w = 1.0
        r = self.s.call("spawn_entity", name=name, initial_pose=p)
        assert r.result.result == r.result.RESULT_OK, r

    def delete(self, name: str) -> None:
        r = self.s.call("delete_entity", entity=name)
        assert r.result.result == r.result.RESULT_OK, r

    def reset_simulation(self) -> None:
        r = self.s.call("reset_simulation")
        assert r.result.result == r.result.RESULT_OK, r

    def set_parameters(self, **values: float) -> None:
        import rclpy
        from rclpy.parameter import Parameter
        from rclpy.parameter_client import AsyncParameterClient

        client = AsyncParameterClient(self.s.node, self.node_name)
        assert client.wait_for_services(timeout_sec=10.0)
        future = client.set_parameters(
            [Parameter(k.replace("__", "."), value=v) for k, v in values.items()]
        )
        end = time.monotonic() + 10.0
        while not future.done() and time.monotonic() < end:
            time.sleep(0.01)
        assert future.done(), "no reply to set_parameters in 10 s"
        assert all(r.successful for r in future.result().results), future.result()
        del rclpy


def fly(flight: Flight, entity: str, node_reset: str, vehicle_reset: str | None) -> Counter:
    """The session of the tests: what it asked for, by kind (as `info` words them)."""
    asked: Counter = Counter()
    flight.commands(0.4)
    assert flight.peer.call_reset(timeout=5, srv=node_reset).success
    asked["reset"] += 1
    flight.commands(0.3)
    flight.teleport(entity, 1.0, -2.0, 6.0)
    asked["set_entity_state"] += 1
    flight.commands(0.3)
    flight.set_parameters(command__timeout=0.35, publish__tf_rate_hz=50.0)
    asked["parameters"] += 1
    flight.spawn("scout", 5.0, 5.0, 2.0)
    asked["spawn"] += 1
    flight.commands(0.2)
    flight.teleport("scout", 6.0, 5.0, 3.0)
    asked["set_entity_state"] += 1
    if vehicle_reset:
        assert flight.peer.call_reset(timeout=5, srv=vehicle_reset).success
        asked["reset"] += 1
    flight.commands(0.3)
    flight.delete("scout")
    asked["delete"] += 1
    flight.commands(0.2)
    flight.reset_simulation()
    asked["reset"] += 1
    flight.set_parameters(command__timeout=0.5)
    asked["parameters"] += 1
    flight.commands(0.4)
    return asked


def check_resim(quadsim_bin: Path, path: Path) -> str:
    r = quadsim(quadsim_bin, "resim", path)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "bit-identical" in r.stdout, r.stdout
    return r.stdout


def check_info(quadsim_bin: Path, path: Path, asked: Counter) -> tuple[str, Counter]:
    """``info`` of `path`: the events it lists from the input stream, at least those asked."""
    r = quadsim(quadsim_bin, "info", path)
    assert r.returncode == 0, r.stderr
    assert "(input stream)" in r.stdout, r.stdout
    listed = Counter(kind for _, kind in info_events(r.stdout))
    for kind, n in asked.items():
        assert listed[kind] == n, (kind, listed, r.stdout)
    ticks = [t for t, _ in info_events(r.stdout)]
    assert ticks == sorted(ticks) and ticks[0] > 0, ticks
    return r.stdout, listed


def killed_and_salvaged(node, quadsim_bin: Path, tmp_path: Path) -> Path:
    node.kill()
    fixed = tmp_path / "salvaged.mcap"
    s = quadsim(quadsim_bin, "salvage", node.record, fixed)
    assert s.returncode == 0, s.stdout + s.stderr
    return fixed


def standard_client(dds_domain: int, ns: str, pose_topic: str):
    from test_sim_interfaces import Standard

    s = Standard(dds_domain, ns=ns, pose_topic=pose_topic)
    s.ready()
    return s


PARAMS = {"initial_state.position": [0.0, 0.0, 2.0], "command.initial": "hover"}


@pytest.mark.parametrize("ending", ["sigkill", "clean"])
def test_a_session_resimulates_from_its_input_stream(
    ending, start_node, make_peer, dds_domain, quadsim_bin, tmp_path
):
    node = start_node(params=PARAMS)
    peer = make_peer()
    assert peer.wait_command_matched()
    s = standard_client(dds_domain, "/quad/quadsim", "/quad/pose")
    try:
        flight = Flight(peer, s, "/quad/quadsim", random.Random(21))
        asked = fly(flight, "quad", node_reset="reset", vehicle_reset=None)
    finally:
        s.close()
    if ending == "sigkill":
        path = killed_and_salvaged(node, quadsim_bin, tmp_path)
        out, _ = check_info(quadsim_bin, path, asked)
        assert "no closing statistics" in out, out
    else:
        summary = node.stop()
        assert summary.resets == asked["reset"], summary.text  # one vehicle each time
        path = node.record
        out, listed = check_info(quadsim_bin, path, asked)
        # The closing summary counts the same events the stream holds.
        m = re.search(r"^summary:   input events (\S+)$", out, re.MULTILINE)
        assert m, out
        counted = Counter({k: int(n) for k, n in (e.split(":") for e in m.group(1).split(","))})
        assert counted == listed, (counted, listed)
    text = check_resim(quadsim_bin, path)
    assert flight.sent > 500, flight.sent
    n = int(re.search(r"(\d+) commands", text).group(1))
    assert n >= flight.sent * 0.9, (n, flight.sent, text)


def test_a_fleet_of_three_killed_mid_run_resimulates_from_its_input_stream(
    start_node, make_peer, dds_domain, quadsim_bin, tmp_path
):
    node = start_node(params={**PARAMS, "fleet.count": 3})
    peer = make_peer(namespace="/quad1", node="quadsim")
    assert peer.wait_command_matched()
    s = standard_client(dds_domain, "/quadsim", "/quad0/pose")
    try:
        flight = Flight(peer, s, "/quadsim", random.Random(3))
        asked = fly(flight, "quad2", node_reset="/quadsim/reset", vehicle_reset="/quad0/reset")
    finally:
        s.close()
    path = killed_and_salvaged(node, quadsim_bin, tmp_path)
    out, _ = check_info(quadsim_bin, path, asked)
    assert "reset quad0" in out and "spawned scout (vehicle 3)" in out, out
    assert "deleted vehicle 3 (scout)" in out, out
    check_resim(quadsim_bin, path)
