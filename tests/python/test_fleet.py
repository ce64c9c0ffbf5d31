"""End to end, a fleet in one node (``fleet.count``): ten vehicles at 1 kHz, each under its own
name (``/quad7/pose``, ``/quad7/cmd``, TF ``quad7/base_link``), one node ``/quadsim``. A command
to one vehicle moves only it, a vehicle whose commands stop goes to failsafe alone, lockstep
steps them all with identical stamps, ``/quad3/reset`` resets one, and resim of the fleet's
recording is bit-exact."""

from __future__ import annotations

import math
import subprocess
import threading
import time

from quadsim_commander.dds_types import PoseStamped_

from node_util import (
    NOISE_OFF,
    NS_PER_MS,
    delivery,
    read_recording,
    skipped_publications,
    stamp_ns,
    yaw,
)
from quadsim_dds.types import TFMessage_

N = 10
NAMES = [f"quad{i}" for i in range(N)]
FLEET = {**NOISE_OFF, "fleet.count": N}
RUN_S = 5.0


def fly(peer, commands: dict[str, list[float]], stop: threading.Event, hz: float = 50.0) -> None:
    """Sends each vehicle its rates command at ``hz`` until ``stop`` (a vehicle whose entry is
    removed from ``commands`` stops getting any)."""
    while not stop.is_set():
        for name, u in list(commands.items()):
            peer.send_rates(u, topic=f"/{name}/cmd")
        stop.wait(1.0 / hz)


def test_fleet_of_ten_at_1khz_each_vehicle_its_own_commands_and_failsafe(
    start_node, make_peer, quadsim_bin, tmp_path
):
    node = start_node(params=FLEET)
    assert "node /quadsim up" in node.stderr(), node.describe()
    peer = make_peer(namespace="/")
    poses = {n: peer.subscribe(f"/{n}/pose", PoseStamped_, depth=20000) for n in NAMES}
    tf = peer.subscribe("/tf", TFMessage_, depth=2000)
    for n in ("quad7", "quad2"):
        assert peer.wait_command_matched(topic=f"/{n}/cmd", timeout=10), n
    assert peer.wait_for(lambda: all(len(c) > 0 for c in poses.values()), timeout=10), {
        n: len(c) for n, c in poses.items()
    }

    # quad7 climbs, quad2 lifts off slowly and turns at 1 rad/s; the others get nothing.
    commands = {"quad7": [14.0, 0.0, 0.0, 0.0], "quad2": [10.0, 0.0, 0.0, 1.0]}
    stop = threading.Event()
    sender = threading.Thread(target=fly, args=(peer, commands, stop), daemon=True)
    sender.start()
    time.sleep(RUN_S - 1.5)
    del commands["quad2"]  # quad2's commands stop: its failsafe (0.5 s), no one else's
    time.sleep(1.5)
    stop.set()
    sender.join()
    summary = node.stop()
    time.sleep(0.3)
    # Ticks the machine's stalls made the node skip publishing (counted) are not DDS's losses.
    skipped = skipped_publications(summary.text)
    assert skipped <= 0.1 * RUN_S * 1000, f"the loop stalled: {skipped} skipped\n{summary.text}"

    report = {}
    for n, c in poses.items():
        got, span, _ = delivery([stamp_ns(p) for p in c.values()])
        ratio = got / max(1, span - skipped)
        report[n] = f"{got}/{span}"
        assert span >= (RUN_S - 0.5) * 1000, f"{n}: stamps span {span} ticks"
        assert ratio >= 0.99, (
            f"{n}: received {got} of {span} ticks, {skipped} skipped ({ratio:.2%})"
        )
    print(f"delivery per vehicle ({skipped} publications skipped by the node):", report)

    last = {n: c.latest().pose for n, c in poses.items()}
    first = {n: c.values()[0].pose for n, c in poses.items()}
    assert last["quad7"].position.z > 2.0, last["quad7"]
    assert abs(yaw(last["quad2"].orientation)) > 1.0, last["quad2"]
    for n in NAMES:
        if n not in ("quad7", "quad2"):
            assert abs(last[n].position.z) < 1e-9, (n, last[n])
        if n != "quad2":
            assert abs(yaw(last[n].orientation)) < 1e-6, (n, last[n])
        if n not in ("quad7", "quad2"):
            p0, p1 = first[n].position, last[n].position
            assert math.dist((p0.x, p0.y, p0.z), (p1.x, p1.y, p1.z)) < 1e-9, (n, p0, p1)
    # Ten distinct spawn points on the 2 m grid.
    spawn = {(round(p.position.x, 9), round(p.position.y, 9)) for p in first.values()}
    assert len(spawn) == N, spawn
    # One /tf message carries every vehicle's body frame in world.
    t = tf.latest()
    assert sorted(x.child_frame_id for x in t.transforms) == sorted(f"{n}/base_link" for n in NAMES)
    assert {x.header.frame_id for x in t.transforms} == {"world"}

    rec = read_recording(node.record)
    changes = rec.stats["failsafe_changes"].split(",")
    engaged = [c for c in changes if ":Engaged" in c]
    # quad2 (index 2) engaged once when its commands stopped; quad7 never; the idle vehicles
    # never had a command, so their watchdogs never armed.
    assert [c.split(":")[2:] for c in engaged] == [["2"]], changes
    diag = rec.topic("/diagnostics")[-1][1]
    status = {s.hardware_id: s for s in diag.status}
    assert set(status) == {"quadsim", *NAMES}, list(status)
    values = {k.key: k.value for k in status["quad2"].values}
    assert values["failsafe"] == "engaged" and status["quad2"].level == 1, status["quad2"]
    assert {k.key: k.value for k in status["quad7"].values}["failsafe"] == "ok"
    assert int({k.key: k.value for k in status["quad0"].values}["commands accepted"]) == 0
    assert {c.header.frame_id for _, c in rec.topic("/quad4/odom")} == {"world"}
    assert {c.child_frame_id for _, c in rec.topic("/quad4/odom")} == {"quad4/base_link"}
    assert {m.header.frame_id for _, m in rec.topic("/quad4/imu")} == {"quad4/base_link"}

    # The recording re-simulates bit for bit, every vehicle.
    res = subprocess.run(
        [str(quadsim_bin), "resim", str(node.record)], capture_output=True, text=True, timeout=120
    )
    assert res.returncode == 0, res.stdout + res.stderr
    assert "resim: bit-identical" in res.stdout, res.stdout


def test_fleet_lockstep_steps_every_vehicle_with_identical_stamps(start_node, make_peer):
    node = start_node(params={**FLEET, "clock": "lockstep"})
    peer = make_peer(namespace="/")
    poses = {n: peer.subscribe(f"/{n}/pose", PoseStamped_, depth=5000) for n in NAMES}
    rep = peer.step(1000, timeout=20)
    assert rep.success and rep.tick == 1000, rep
    assert peer.wait_for(lambda: all(len(c) >= 1000 for c in poses.values()), 10), {
        n: len(c) for n, c in poses.items()
    }
    time.sleep(0.2)
    stamps = {n: [stamp_ns(p) for p in c.values() if stamp_ns(p) > 0] for n, c in poses.items()}
    expected = [k * NS_PER_MS for k in range(1, 1001)]
    for n in NAMES:
        assert stamps[n] == expected, f"{n}: {len(stamps[n])} poses, {stamps[n][:3]}..."
    summary = node.stop()
    assert summary.ticks == 1000, summary.text


def test_fleet_vehicle_reset_resets_only_that_vehicle(start_node, make_peer):
    node = start_node(params={**NOISE_OFF, "fleet.count": 4, "clock": "lockstep"})
    peer = make_peer(namespace="/")
    poses = {n: peer.subscribe(f"/{n}/pose", PoseStamped_) for n in ("quad1", "quad3")}
    for n in poses:
        assert peer.wait_command_matched(topic=f"/{n}/cmd", timeout=10), n
    time.sleep(0.3)  # until the node has discovered our writers too
    for _ in range(3):
        for n in poses:
            peer.send_rates([15.0, 0.0, 0.0, 0.0], topic=f"/{n}/cmd")
        time.sleep(0.01)
        assert peer.step(100).success
    assert peer.wait_for(
        lambda: all(stamp_ns(c.latest()) == 300 * NS_PER_MS for c in poses.values()), 5
    )
    flown = {n: c.latest().pose.position.z for n, c in poses.items()}
    assert min(flown.values()) > 0.1, flown
    for n in poses:
        peer.send_rates([0.0, 0.0, 0.0, 0.0], topic=f"/{n}/cmd")
    time.sleep(0.01)
    assert peer.call_reset(srv="/quad3/reset").success
    assert peer.step(1).tick == 301
    assert peer.wait_for(
        lambda: all(stamp_ns(c.latest()) == 301 * NS_PER_MS for c in poses.values()), 5
    )
    z3 = poses["quad3"].latest().pose.position.z
    z1 = poses["quad1"].latest().pose.position.z
    assert abs(z3) < 1e-9, z3
    assert z1 > 0.1, z1
    summary = node.stop()
    assert summary.resets == 1, summary.text
    rec = read_recording(node.record)
    assert rec.stats["reset_ticks"] == "300:3", rec.stats


def test_fleet_commander_finds_every_vehicle_of_every_node_and_steps_them_together(
    start_node, dds_domain
):
    """:class:`quadsim_commander.Fleet` on one host: a node with a fleet of three and a node of
    one vehicle (namespace ``/solo``) make one fleet of four; one ``step`` advances both."""
    from quadsim_commander import Fleet

    start_node(params={**NOISE_OFF, "fleet.count": 3, "clock": "lockstep"}, name="fleet")
    start_node(
        params={**NOISE_OFF, "clock": "lockstep"}, ros_args=("-r", "__ns:=/solo"), name="solo"
    )
    with Fleet.connect(domain=dds_domain, expect=4) as fleet:
        assert fleet.vehicles == ["/quad0", "/quad1", "/quad2", "/solo"], fleet.vehicles
        assert fleet.nodes == ["/quadsim", "/solo/quadsim"], fleet.nodes
        assert fleet.node_of["/quad2"] == "/quadsim"
        fleet["/quad1"].rates(15.0, 0.0, 0.0, 0.0)
        assert fleet.step(300) == 300
        z = {n: c.state().position[2] for n, c in fleet}
        assert all(c.state().stamp_ns == 300 * NS_PER_MS for _, c in fleet)
    assert z["/quad1"] > 0.1 and all(abs(z[n]) < 1e-9 for n in ("/quad0", "/quad2", "/solo")), z
