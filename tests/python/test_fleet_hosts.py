"""End to end, one fleet over two nodes on two hosts, flown by a commander on a third
(netlab :class:`~netlab.Lan`: three network namespaces on one bridge, inside the private
namespace of ``tests/isolated``). Each node flies five vehicles of its own names in lockstep;
:class:`quadsim_commander.Fleet` discovers all ten, flies each to its own hover point in
distributed lockstep (every node's tick k out before any node's tick k + 1), and the same run
twice ends in the same states bit for bit."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import netlab
from conftest import require_isolated_dds
from quadsim_dds.launch import NodeProcess

HERE = Path(__file__).resolve().parent
TICKS = 3000


def _uri() -> str:
    return (
        "<CycloneDDS><Domain id='any'><General><Interfaces>"
        f"<NetworkInterface name='{netlab.DEV}'/></Interfaces></General></Domain></CycloneDDS>"
    )


def _node_params(prefix: str, x: float, clock: str = "lockstep") -> dict[str, object]:
    return {
        "clock": clock,
        "fleet.names": [f"{prefix}{i}" for i in range(5)],
        "initial_state.position": [x, 0.0, 0.0],
        "imu.gyro_noise_density": 0.0,
    }


def _fly(lan: netlab.Lan, quadsim_bin: Path, domain: int, tmp: Path, realtime: float = 0.0) -> dict:
    clock = "realtime" if realtime else "lockstep"
    nodes = [
        NodeProcess(
            quadsim_bin,
            domain,
            tmp,
            params=_node_params(p, x, clock),
            record=tmp / f"{p}.mcap",
            ros_args=("-r", f"__node:=quadsim_{p}"),
            name=f"node_{p}",
            prefix=lan.exec(i),
        )
        for i, (p, x) in enumerate((("a", 0.0), ("b", 20.0)))
    ]
    try:
        for n in nodes:
            n.start(timeout=20)
        env = dict(os.environ, ROS_DOMAIN_ID=str(domain), CYCLONEDDS_URI=_uri())
        res = subprocess.run(
            [
                *lan.exec(2),
                sys.executable,
                str(HERE / "fleet_commander.py"),
                "--expect",
                "10",
                "--ticks",
                str(TICKS),
                "--realtime",
                str(realtime),
            ],
            capture_output=True,
            text=True,
            timeout=240,
            env=env,
        )
        assert res.returncode == 0, res.stdout + res.stderr + "".join(n.describe() for n in nodes)
        for n in nodes:
            summary = n.stop(timeout=5)
            assert realtime or summary.ticks == TICKS + 1, summary.text
        return json.loads(res.stdout.strip().splitlines()[-1])
    finally:
        for n in nodes:
            if n.running():
                n.kill()


def test_fleet_over_two_hosts_flies_in_distributed_lockstep_bit_for_bit(
    quadsim_bin, dds_domain, tmp_path
):
    require_isolated_dds()
    with netlab.Lan(3) as lan:
        first = _fly(lan, quadsim_bin, dds_domain, tmp_path / "1")
        again = _fly(lan, quadsim_bin, dds_domain, tmp_path / "2")
    names = [f"/{p}{i}" for p in "ab" for i in range(5)]
    assert first["vehicles"] == names, first["vehicles"]
    assert {v: first["nodes"][v] for v in names} == {v: f"/quadsim_{v[1]}" for v in names}, first[
        "nodes"
    ]
    assert first["tick"] == TICKS + 1
    targets = first["targets"]
    assert len({tuple(t) for t in targets.values()}) == 10, targets
    for v in names:
        p = [float(x) for x in first["final"][v][:3]]
        assert math.dist(p, targets[v]) < 0.05, (v, p, targets[v])
    assert first["final"] == again["final"], "the same run twice differs"
    print(
        f"3000 distributed lockstep ticks of 2 nodes x 5 vehicles: {first['seconds']:.1f} s, "
        f"then {again['seconds']:.1f} s"
    )


def test_fleet_over_two_hosts_flies_in_real_time(quadsim_bin, dds_domain, tmp_path):
    """The same fleet in real time: the commander on the third host finds all ten vehicles and
    holds each at its own hover point with a command every 10 ms for 6 s."""
    require_isolated_dds()
    with netlab.Lan(3) as lan:
        got = _fly(lan, quadsim_bin, dds_domain, tmp_path, realtime=6.0)
    names = [f"/{p}{i}" for p in "ab" for i in range(5)]
    assert got["vehicles"] == names, got["vehicles"]
    for v in names:
        p = [float(x) for x in got["final"][v][:3]]
        assert math.dist(p, got["targets"][v]) < 0.15, (v, p, got["targets"][v])
