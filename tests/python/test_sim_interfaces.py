"""ROS 2 Simulation Interfaces (simulation_interfaces 1.5.1, Jazzy's release, built by
tests/jazzy/build-msgs from the standard's own files) served by the node, driven by a client
written against the standard: a real Jazzy rclpy on Fast DDS that asks GetSimulatorFeatures first
and uses only what it says. Pause holds the clock and the vehicle in real time, steps advance it
by exactly the steps asked, teleports and resets take effect at a tick boundary and resim replays
them bit for bit; lockstep starts paused and can be played; the Cyclone peer (the other
request/reply form) is answered in the same run; clients on 1.5.1 and on 2.1.0 (the set_* flags,
entity_resource) are answered in one run.

Without the Jazzy wheels these tests skip, loudly, with the reason."""

from __future__ import annotations

import itertools
import math
import struct
import subprocess
import sys
import threading
import time

import pytest

from commander_testing import rclpy_missing

WHY = rclpy_missing()
pytestmark = pytest.mark.skipif(WHY is not None, reason=f"real Jazzy rclpy not here: {WHY}")
NS = "/quad/quadsim"


class Standard:
    """A Simulation Interfaces client on its own rclpy context, subscribed to /quad/pose (raw:
    the header stamp and position read from the CDR)."""

    def __init__(self, domain: int, ns: str = NS, pose_topic: str = "/quad/pose"):
        import rclpy  # noqa: F401
        from geometry_msgs.msg import PoseStamped
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.node import Node
        from simulation_interfaces import srv

        self.srv = srv
        self.ctx = Context()
        self.ctx.init(args=[], domain_id=domain)
        self.node = Node("standard_client", context=self.ctx, start_parameter_services=False)
        self.ex = SingleThreadedExecutor(context=self.ctx)
        self.ex.add_node(self.node)
        self.lock = threading.Lock()
        self.poses: list[tuple[int, float]] = []  # (stamp ns, z)

        def on_pose(m: bytes) -> None:
            sec, nsec = struct.unpack_from("<iI", m, 4)
            (flen,) = struct.unpack_from("<I", m, 12)
            off = 16 + flen
            off += (-off + 4) % 8  # the doubles are 8-aligned after the 4-byte header
            z = struct.unpack_from("<d", m, off + 16)[0]
            with self.lock:
                self.poses.append((sec * 1_000_000_000 + nsec, z))

        self.pose_topic = pose_topic
        self.node.create_subscription(PoseStamped, pose_topic, on_pose, 1000, raw=True)
        self.clients = {}
        for name, ty in [
            ("get_simulator_features", srv.GetSimulatorFeatures),
            ("get_simulation_state", srv.GetSimulationState),
            ("set_simulation_state", srv.SetSimulationState),
            ("step_simulation", srv.StepSimulation),
            ("reset_simulation", srv.ResetSimulation),
            ("get_entities", srv.GetEntities),
            ("get_entities_states", srv.GetEntitiesStates),
            ("get_entity_state", srv.GetEntityState),
            ("set_entity_state", srv.SetEntityState),
            ("spawn_entity", srv.SpawnEntity),
            ("delete_entity", srv.DeleteEntity),
        ]:
            self.clients[name] = (self.node.create_client(ty, f"{ns}/{name}"), ty)
        self.thread = threading.Thread(target=self.ex.spin, daemon=True)
        self.thread.start()

    def ready(self, timeout: float = 20.0) -> None:
        for name, (c, _) in self.clients.items():
            assert c.wait_for_service(timeout_sec=timeout), name
        end = time.monotonic() + timeout
        while self.node.count_publishers(self.pose_topic) == 0 and time.monotonic() < end:
            time.sleep(0.05)
        time.sleep(0.5)

    def call(self, service: str, **fields):
        name = service
        c, ty = self.clients[name]
        req = ty.Request()
        for k, v in fields.items():
            setattr(req, k, v)
        rep = c.call(req, timeout_sec=10.0)
        assert rep is not None, f"{name}: no reply in 10 s"
        return rep

    def state(self) -> int:
        rep = self.call("get_simulation_state")
        assert rep.result.result == rep.result.RESULT_OK, rep
        return rep.state.state

    def set_state(self, state: int):
        from simulation_interfaces.msg import SimulationState

        return self.call("set_simulation_state", state=SimulationState(state=state)).result

    def poses_now(self) -> list[tuple[int, float]]:
        with self.lock:
            return list(self.poses)

    def settle(self, quiet: float = 0.3, timeout: float = 5.0) -> list[tuple[int, float]]:
        """The poses once none has arrived for ``quiet`` s."""
        end = time.monotonic() + timeout
        n = -1
        while time.monotonic() < end:
            p = self.poses_now()
            if len(p) == n:
                return p
            n = len(p)
            time.sleep(quiet)
        return self.poses_now()

    def close(self) -> None:
        self.ex.shutdown(timeout_sec=2.0)
        self.node.destroy_node()
        self.ctx.try_shutdown()
        self.thread.join(timeout=2.0)


@pytest.fixture
def standard(dds_domain):
    s = Standard(dds_domain)
    yield s
    s.close()


def test_a_standard_client_pauses_steps_teleports_and_resets_a_realtime_node(
    start_node, standard, quadsim_bin
):
    from geometry_msgs.msg import Point, Pose, Quaternion
    from simulation_interfaces.msg import (
        EntityFilters,
        EntityState,
        Result,
        SimulationState,
        SimulatorFeatures,
    )

    node = start_node()
    s = standard
    s.ready()
    ok = Result.RESULT_OK
    f = s.call("get_simulator_features").features
    F = SimulatorFeatures
    for want in [
        F.SIMULATION_STATE_GETTING,
        F.SIMULATION_STATE_SETTING,
        F.SIMULATION_STATE_PAUSE,
        F.STEP_SIMULATION_SINGLE,
        F.STEP_SIMULATION_MULTIPLE,
        F.ENTITY_STATE_GETTING,
        F.ENTITY_STATE_SETTING,
        F.SIMULATION_RESET,
        F.SIMULATION_RESET_STATE,
        F.SPAWNING,
        F.DELETING,
        F.STEP_SIMULATION_ACTION,
    ]:
        assert want in f.features, (want, list(f.features))
    # Truthful: no time reset, no worlds, no resource strings.
    for never in [
        F.SIMULATION_RESET_TIME,
        F.WORLD_LOADING,
        F.SPAWNING_RESOURCE_STRING,
    ]:
        assert never not in f.features, never

    assert s.state() == SimulationState.STATE_PLAYING
    # Stepping while playing is refused.
    assert s.call("step_simulation", steps=1).result.result == Result.RESULT_INCORRECT_STATE

    # Pause: the clock and the vehicle hold; nothing is published.
    assert s.set_state(SimulationState.STATE_PAUSED).result == ok
    assert s.state() == SimulationState.STATE_PAUSED
    held = s.settle()
    time.sleep(1.0)
    assert s.poses_now() == held, "poses published while paused"
    last = held[-1][0]
    again = s.set_state(SimulationState.STATE_PAUSED)
    assert again.result == SetSimulationStateAlready(), again

    # Ten steps: exactly ten poses, one period apart, from where the clock stopped.
    assert s.call("step_simulation", steps=10).result.result == ok
    after = s.settle()
    new = [t for t, _ in after[len(held) :]]
    assert new == [last + k * 1_000_000 for k in range(1, 11)], new

    # Entities: the vehicle, by name, category and bounds.
    assert list(s.call("get_entities").entities) == ["quad"]
    assert list(s.call("get_entities", filters=EntityFilters(filter="^nope")).entities) == []
    es = s.call("get_entities_states")
    assert list(es.entities) == ["quad"] and len(es.states) == 1
    st = s.call("get_entity_state", entity="quad")
    assert st.result.result == ok and st.state.header.frame_id == "world", st
    assert st.state.pose.position.z == 0.0  # resting on the ground
    missing = s.call("get_entity_state", entity="ghost").result
    assert missing.result == Result.RESULT_NOT_FOUND and "ghost" in missing.error_message

    # Teleport 10 m up (paused: seen at once, flown from on the next step).
    up = EntityState()
    up.header.frame_id = "world"
    up.pose = Pose(position=Point(x=1.0, y=-2.0, z=10.0), orientation=Quaternion(w=1.0))
    r = s.call("set_entity_state", entity="quad", state=up)  # 1.5.1: sets pose and twist (0)
    assert r.result.result == ok, r
    st = s.call("get_entity_state", entity="quad").state
    assert (st.pose.position.x, st.pose.position.y, st.pose.position.z) == (1.0, -2.0, 10.0)
    assert abs(st.acceleration.linear.z + 9.81) < 1e-9, st.acceleration  # motors off: free fall
    bad = EntityState()
    bad.pose.orientation = Quaternion(x=0.0, y=0.0, z=0.0, w=0.0)
    r = s.call("set_entity_state", entity="quad", state=bad).result
    assert r.result == SetEntityStateInvalidPose() and "not a rotation" in r.error_message, r

    # 200 steps of free fall from rest under linear drag (the default airframe: m = 0.8 kg,
    # c_z = 0.1 N·s/m; motors off): z(t) = z0 − (g/λ)(t − (1 − e^(−λt))/λ), λ = c_z/m.
    # (A burst of 200 outruns the pose writer's keep-last 10: the last pose is what counts.)
    start = s.settle()[-1][0]
    assert s.call("step_simulation", steps=200).result.result == ok
    end = s.settle()[-1]
    assert end[0] == start + 200_000_000, (end, start)
    lam, t = 0.1 / 0.8, 0.2
    z = 10.0 - 9.81 / lam * (t - (1 - math.exp(-lam * t)) / lam)
    assert abs(end[1] - z) < 1e-9, (end, z)

    # Reset (the state, not the time): back on the ground, the clock goes on.
    r = s.call("reset_simulation", scope=2).result  # SCOPE_STATE
    assert r.result == ok, r
    assert s.call("get_entity_state", entity="quad").state.pose.position.z == 0.0
    time_only = s.call("reset_simulation", scope=1).result  # SCOPE_TIME
    assert time_only.result == Result.RESULT_FEATURE_UNSUPPORTED, time_only

    # Play: real time again, from where the clock stood (not from the wall clock, which ran on
    # for the seconds paused). A loaded machine may cost the reader a few poses, never the
    # node its cadence.
    held = s.settle()
    paused_for = time.time_ns() - held[-1][0]
    assert s.set_state(SimulationState.STATE_PLAYING).result == ok
    time.sleep(1.0)
    played = s.poses_now()[len(held) :]
    assert len(played) > 100, len(played)
    stamps = [t for t, _ in played]
    assert paused_for > 1_000_000_000
    assert 0 < stamps[0] - held[-1][0] < paused_for / 4, (stamps[0], held[-1][0], paused_for)
    assert all(b > a and (b - a) % 1_000_000 == 0 for a, b in itertools.pairwise(stamps))
    print(
        f"played {len(played)} poses in 1 s after a pause of {paused_for / 1e9:.2f} s",
        file=sys.stderr,
    )

    summary = node.stop()
    assert summary.resets == 1, summary.text
    r = subprocess.run(
        [str(quadsim_bin), "resim", str(node.record)], capture_output=True, text=True
    )
    assert r.returncode == 0 and "bit-identical" in r.stdout, r.stdout + r.stderr


def SetSimulationStateAlready() -> int:
    from simulation_interfaces.srv import SetSimulationState

    return SetSimulationState.Response.ALREADY_IN_TARGET_STATE


def SetEntityStateInvalidPose() -> int:
    from simulation_interfaces.srv import SetEntityState

    return SetEntityState.Response.INVALID_POSE


def test_lockstep_starts_paused_plays_in_real_time_and_stops(start_node, standard, make_peer):
    from simulation_interfaces.msg import Result, SimulationState

    from sim_types import GetSimulationState_Request_, GetSimulationState_Response_

    start_node(params={"clock": "lockstep"}, record=False)
    s = standard
    s.ready()
    assert s.state() == SimulationState.STATE_PAUSED
    assert s.call("step_simulation", steps=5).result.result == Result.RESULT_OK
    assert [t for t, _ in s.settle()][-1] == 5_000_000

    # Played, lockstep runs at real-time pace on its sim clock.
    assert s.set_state(SimulationState.STATE_PLAYING).result == Result.RESULT_OK
    t0 = time.monotonic()
    time.sleep(1.0)
    assert s.set_state(SimulationState.STATE_PAUSED).result == Result.RESULT_OK
    wall = time.monotonic() - t0
    held = s.settle()
    ran = (held[-1][0] - 5_000_000) / 1e9
    print(f"lockstep played {ran:.3f} s of sim time in {wall:.3f} s of wall time", file=sys.stderr)
    assert 0.05 < ran <= wall + 0.05, (ran, wall)

    # The Cyclone peer's GetSimulationState (16-byte header form) in the same run.
    peer = make_peer()
    rep = peer.call(
        "get_simulation_state",
        GetSimulationState_Request_(),
        GetSimulationState_Response_,
        timeout=10,
    )
    assert (rep.state.state, rep.result.result) == (SimulationState.STATE_PAUSED, 1), rep

    # Stopped: reset and paused; stepping needs a pause first.
    assert s.set_state(SimulationState.STATE_STOPPED).result == Result.RESULT_OK
    assert s.state() == SimulationState.STATE_STOPPED
    assert s.call("get_entity_state", entity="quad").state.pose.position.z == 0.0
    assert s.call("step_simulation", steps=1).result.result == Result.RESULT_INCORRECT_STATE
    assert s.set_state(SimulationState.STATE_PAUSED).result == Result.RESULT_OK
    assert s.call("step_simulation", steps=1).result.result == Result.RESULT_OK


def test_a_standard_client_spawns_and_deletes_vehicles_of_a_fleet(
    start_node, dds_domain, make_peer, quadsim_bin
):
    """SpawnEntity and DeleteEntity from a Jazzy rclpy client on a lockstep fleet of two: the
    spawned vehicle's topics appear in the graph and fly, its name is checked, it leaves the
    graph when deleted, and the recording (its channels, the spawn and the deletion at their
    ticks) re-simulates bit for bit. The live view advertises the spawned vehicle's topics and
    serves its poses (the recorded bytes)."""
    from geometry_msgs.msg import Point, Pose, PoseStamped, Quaternion
    from simulation_interfaces.msg import Result
    from simulation_interfaces.srv import SpawnEntity

    from foxglove_ws import FoxgloveClient, live_url

    node = start_node(
        params={"fleet.count": 2, "clock": "lockstep"}, extra_args=("--live", "127.0.0.1:0")
    )
    live = FoxgloveClient(live_url(node)).connect()
    s = Standard(dds_domain, ns="/quadsim", pose_topic="/quad0/pose")
    try:
        s.ready()
        ok = Result.RESULT_OK
        assert list(s.call("get_entities").entities) == ["quad0", "quad1"]

        def pose(x: float, y: float, z: float, w: float = 1.0) -> PoseStamped:
            p = PoseStamped()
            p.header.frame_id = "world"
            p.pose = Pose(position=Point(x=x, y=y, z=z), orientation=Quaternion(w=w))
            return p

        r = s.call("spawn_entity", name="scout", initial_pose=pose(5.0, 5.0, 2.0))
        assert (r.result.result, r.entity_name) == (ok, "scout"), r
        taken = s.call("spawn_entity", name="scout", initial_pose=pose(8.0, 5.0, 0.0))
        assert taken.result.result == SpawnEntity.Response.NAME_NOT_UNIQUE, taken
        renamed = s.call(
            "spawn_entity", name="scout", allow_renaming=True, initial_pose=pose(8.0, 5.0, 0.0)
        )
        assert (renamed.result.result, renamed.entity_name) == (ok, "scout_1"), renamed
        bad = s.call("spawn_entity", name="9lives", initial_pose=pose(9.0, 9.0, 0.0))
        assert bad.result.result == SpawnEntity.Response.NAME_INVALID, bad
        under = s.call("spawn_entity", name="mole", initial_pose=pose(9.0, 9.0, -1.0))
        assert under.result.result == SpawnEntity.Response.INVALID_POSE, under
        on_top = s.call("spawn_entity", name="twin", initial_pose=pose(5.0, 5.0, 2.0))
        assert on_top.result.result == SpawnEntity.Response.INVALID_POSE, on_top
        assert list(s.call("get_entities").entities) == ["quad0", "quad1", "scout", "scout_1"]
        st = s.call("get_entity_state", entity="scout").state
        assert (st.pose.position.x, st.pose.position.z) == (5.0, 2.0), st

        # Its topics are in the graph; it flies on its own commands.
        end = time.monotonic() + 10
        while s.node.count_publishers("/scout/pose") == 0 and time.monotonic() < end:
            time.sleep(0.05)
        assert s.node.count_publishers("/scout/pose") == 1
        peer = make_peer(namespace="/")
        assert peer.wait_command_matched(topic="/scout/cmd", timeout=10)
        live.wait_for_channels(["/scout/pose", "/scout_1/pose", "/quad1/pose", "/markers"])
        live.subscribe("/scout/pose")
        time.sleep(0.3)  # until the node has discovered our writer too
        for _ in range(5):  # resent before each step: one lost to a late match costs 100 ticks
            peer.send_rates([18.0, 0.0, 0.0, 0.0], topic="/scout/cmd")
            time.sleep(0.02)
            assert s.call("step_simulation", steps=100).result.result == ok
        z = s.call("get_entity_state", entity="scout").state.pose.position.z
        assert z > 2.2, z  # 3.0 m; 2.5 m had the first command been lost
        live.pump(0.5)
        live_scout = live.received.get("/scout/pose", [])
        assert len(live_scout) >= 400, len(live_scout)

        r = s.call("delete_entity", entity="scout")
        assert r.result.result == ok, r
        assert s.call("delete_entity", entity="scout").result.result == Result.RESULT_NOT_FOUND
        assert list(s.call("get_entities").entities) == ["quad0", "quad1", "scout_1"]
        # Its endpoints leave the graph, for rclpy on Fast DDS (vendor/rustdds patch 5) and a
        # Cyclone DDS participant alike.
        from quadsim_commander.fleet import find_vehicles

        def vehicles() -> list[str]:
            return [v.name for v in find_vehicles(peer.dp)]

        end = time.monotonic() + 10
        while (
            s.node.count_publishers("/scout/pose") or "/scout" in vehicles()
        ) and time.monotonic() < end:
            time.sleep(0.05)
        assert s.node.count_publishers("/scout/pose") == 0, "the deleted vehicle's writer stayed"
        assert s.node.count_subscribers("/scout/cmd") == 0, "its command reader stayed"
        assert vehicles() == ["/quad0", "/quad1", "/scout_1"], vehicles()
        assert s.call("step_simulation", steps=50).result.result == ok
    finally:
        s.close()
        live.close()
    node.stop()
    from node_util import read_recording, recorded_bytes

    raw = recorded_bytes(node.record)[0]["/scout/pose"]
    assert all(raw[t] == data for t, data in live_scout)
    rec = read_recording(node.record)
    scout = rec.topic("/scout/pose")
    assert len(scout) == 500 and len(rec.topic("/scout_1/pose")) == 550, (
        len(scout),
        len(rec.topic("/scout_1/pose")),
    )
    assert rec.channels["/scout/pose"] == "geometry_msgs/msg/PoseStamped"
    changes = rec.stats["fleet_changes"].split(";")
    assert [c.split(":")[1:4] for c in changes] == [
        ["spawn", "2", "scout"],
        ["spawn", "3", "scout_1"],
        ["delete", "2"],
    ], changes
    r = subprocess.run(
        [str(quadsim_bin), "resim", str(node.record)], capture_output=True, text=True
    )
    assert r.returncode == 0 and "bit-identical" in r.stdout, r.stdout + r.stderr
    info = subprocess.run(
        [str(quadsim_bin), "info", str(node.record)], capture_output=True, text=True
    )
    assert "fleet:     2 vehicles: quad0, quad1" in info.stdout, info.stdout
    assert "tick 0: spawned scout (vehicle 2) at [5, 5, 2]" in info.stdout, info.stdout
    assert "tick 500: deleted vehicle 2" in info.stdout, info.stdout


def test_clients_on_jazzy_1_5_1_and_on_2_1_0_teleport_spawn_and_list_in_one_run(
    start_node, dds_domain, quadsim_bin
):
    """Two client processes, one on Jazzy's simulation_interfaces 1.5.1 and one on 2.1.0 (the
    prefix tests/jazzy/build-msgs builds it into first), each teleport a vehicle of a paused
    lockstep fleet (1.5.1 sets pose and twist; 2.1.0 asks set_pose only, and its twist is not
    applied), spawn one (1.5.1 from ``uri``, 2.1.0 from ``entity_resource``) and list the
    entities; a third client (1.5.1) then sees both teleports and both spawned vehicles, a step
    flies the teleported vehicles from there, and the recording re-simulates bit for bit."""
    import json
    import os
    from pathlib import Path

    from simulation_interfaces.msg import Result

    import sim_interfaces_2

    share = Path(sys.prefix) / "share" / "simulation_interfaces" / "srv"
    share2 = sim_interfaces_2.prefix() / "share" / "simulation_interfaces" / "srv"

    def rihs(d: Path, ty: str, part: str = "") -> str:
        hashes = json.loads((d / f"{ty}.json").read_text())["type_hashes"]
        name = f"simulation_interfaces/srv/{ty}{part}"
        return next(h["hash_string"] for h in hashes if h["type_name"] == name)

    node = start_node(params={"fleet.count": 2, "clock": "lockstep"})
    client = Path(__file__).with_name("sim_release_client.py")

    def run(env: dict[str, str], entity: str, to: tuple[float, ...], name: str, at: float):
        args = [str(v) for v in (dds_domain, "/quadsim", entity, *to, name, at)]
        return subprocess.Popen(
            [sys.executable, str(client), *args], env=env, stdout=subprocess.PIPE, text=True
        )

    # Both at once: the node answers the two releases' requests in the same run.
    v1 = run(dict(os.environ), "quad0", (3.0, -1.0, 4.0), "scout_a", 6.0)
    v2 = run(sim_interfaces_2.env(), "quad1", (-3.0, 2.0, 5.0), "scout_b", 9.0)
    outs = []
    for p in (v1, v2):
        out, _ = p.communicate(timeout=120)
        assert p.returncode == 0, (p.args, out)
        outs.append(json.loads(out.strip().splitlines()[-1]))
    a, b = outs
    print(json.dumps(outs, indent=1), file=sys.stderr)
    ok = Result.RESULT_OK
    assert (a["release"], b["release"]) == ("1.5.1", "2.x")
    # Each client is really on its release: its request writers announce the hash of that
    # release's request type (rmw_fastrtps_cpp announces <Type>_Request's).
    for out, d in [(a, share), (b, share2)]:
        for srv, ty in [("set_entity_state", "SetEntityState"), ("spawn_entity", "SpawnEntity")]:
            assert out["own_hashes"][srv] == [rihs(d, ty, "_Request")], (out["release"], srv)
    assert rihs(share, "SetEntityState") != rihs(share2, "SetEntityState")
    assert rihs(share, "SpawnEntity") != rihs(share2, "SpawnEntity")

    assert a["set_entity_state"] == ok and b["set_entity_state"] == ok, (a, b)
    assert a["state"] == {"result": ok, "position": [3.0, -1.0, 4.0], "twist_x": 0.5}, a
    assert b["state"] == {"result": ok, "position": [-3.0, 2.0, 5.0], "twist_x": 0.0}, b
    assert a["spawn_entity"] == [ok, "scout_a", ""], a
    assert b["spawn_entity"] == [ok, "scout_b", ""], b
    for out in (a, b):
        res, names = out["get_entities"]
        assert res == ok and {"quad0", "quad1", out["spawn_entity"][1]} <= set(names), out

    s = Standard(dds_domain, ns="/quadsim", pose_topic="/quad0/pose")
    try:
        s.ready()
        names = list(s.call("get_entities").entities)
        # The two clients ran at once: their spawns come in either order, after the fleet.
        assert names[:2] == ["quad0", "quad1"], names
        assert sorted(names[2:]) == ["scout_a", "scout_b"], names
        for entity, pos in [
            ("quad0", (3.0, -1.0, 4.0)),
            ("quad1", (-3.0, 2.0, 5.0)),
            ("scout_a", (6.0, 0.0, 0.0)),
            ("scout_b", (9.0, 0.0, 0.0)),
        ]:
            st = s.call("get_entity_state", entity=entity).state.pose.position
            assert (st.x, st.y, st.z) == pos, (entity, st)
        # One step: quad0 flies on from there at 0.5 m/s along x, quad1 from rest.
        assert s.call("step_simulation", steps=1).result.result == ok
        q0 = s.call("get_entity_state", entity="quad0").state
        q1 = s.call("get_entity_state", entity="quad1").state
        assert abs(q0.pose.position.x - (3.0 + 0.5e-3)) < 1e-6, q0.pose.position
        assert abs(q0.pose.position.z - 4.0) < 1e-4 and abs(q1.pose.position.z - 5.0) < 1e-4
        assert abs(q1.pose.position.x + 3.0) < 1e-9 and abs(q1.twist.linear.x) < 1e-9, q1
    finally:
        s.close()
    node.stop()
    r = subprocess.run(
        [str(quadsim_bin), "resim", str(node.record)], capture_output=True, text=True
    )
    assert r.returncode == 0 and "bit-identical" in r.stdout, r.stdout + r.stderr
