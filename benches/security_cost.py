"""SROS2's cost, side by side in one run on this machine: `quadsim run` (real time, 1 kHz,
recording on) with the Fast DDS 2.9 peer subscribed to pose and imu and sending a command at
100 Hz, secured (keystore from `quadsim security`, Enforce, the peer with its enclave) and
unsecured, interleaved over ``--rounds`` rounds. Prints per case the medians over rounds of:
loop lateness p50/p99, node CPU, poses delivered, pose stamp → arrival at the peer p50/p99,
command stamp (the peer's wall clock at send) → the tick that applied it p50/p99 (from the
recording: the command's log time is the tick boundary it arrived after), and the sum of the
p50s (command → state at the peer).

Needs a binary built with `--features security` and the Fast DDS peer (tests/fastdds/build).
Opens DDS participants: it re-runs itself inside tests/isolated (a private network namespace).

    .venv/bin/python benches/security_cost.py [--seconds 8] [--rounds 3]
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tests" / "python"))
sys.path.insert(0, str(REPO / "benches"))

from node_util import read_recording, stamp_ns

from node_vs_bare import LATENESS, cpu_ticks

NODE_GRANTS = [
    "--allow-publish",
    "/quad/*",
    "/tf",
    "/diagnostics",
    "/clock",
    "--allow-subscribe",
    "/quad/cmd",
    "--allow-serve",
    "/quad/quadsim/*",
]


def keystore(binary: Path, d: Path) -> Path:
    ks = d / "keystore"
    for args in (
        ["create-keystore", str(ks)],
        ["create-enclave", str(ks), "/quad/quadsim", *NODE_GRANTS],
        [
            "create-enclave",
            str(ks),
            "/peer",
            "--allow-publish",
            "/quad/cmd",
            "--allow-subscribe",
            "/quad/*",
        ],
    ):
        subprocess.run([str(binary), "security", *args], check=True, capture_output=True)
    return ks


def run(secured: bool, seconds: int, binary: Path, peer: Path, ks: Path, domain: int) -> dict:
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain))
    if secured:
        env |= {
            "ROS_SECURITY_ENABLE": "true",
            "ROS_SECURITY_STRATEGY": "Enforce",
            "ROS_SECURITY_KEYSTORE": str(ks),
        }
    with tempfile.TemporaryDirectory() as d:
        record = Path(d) / "run.mcap"
        node = subprocess.Popen(
            [
                str(binary),
                "run",
                "--record",
                str(record),
                "--ros-args",
                "-p",
                "command.initial:=hover",
                "-p",
                "initial_state.position:=[0.0,0.0,2.0]",
            ],
            env=env,
            stdout=subprocess.PIPE,
            stderr=subprocess.DEVNULL,
            text=True,
        )
        time.sleep(1.0)
        args = [
            str(peer),
            "--domain",
            str(domain),
            "--duration",
            str(seconds),
            "--wait",
            "20",
            "--cmd-rate",
            "100",
            "--cmd",
            f"0:{seconds}:0:9.81,0.0,0.0,0.0",
        ]
        if secured:
            args += ["--security", str(ks / "enclaves" / "peer")]
        p = subprocess.Popen(
            args,
            stdout=subprocess.PIPE,
            stderr=subprocess.DEVNULL,
            text=True,
            env={"PATH": "/usr/bin:/bin"},
        )
        time.sleep(2.0)
        t0, c0 = time.perf_counter(), cpu_ticks(node.pid)
        out = json.loads(p.communicate(timeout=seconds + 60)[0].strip().splitlines()[-1])
        c1 = cpu_ticks(node.pid)
        hz = os.sysconf("SC_CLK_TCK") * (time.perf_counter() - t0)
        node.send_signal(signal.SIGINT)
        summary, _ = node.communicate(timeout=30)
        rec = read_recording(record)
    m = LATENESS.search(summary)
    assert m and node.returncode == 0 and "error" not in out, (summary, out)
    # A command is logged at the tick boundary it arrived after and applied at the next one.
    period = int(rec.metadata["quadsim"]["period_ns"])
    applied = np.array([t + period - stamp_ns(c) for t, c in rec.topic("/quad/cmd")]) / 1000.0
    pose = out["pose"]
    return {
        "p50": float(m.group(1)),
        "p99": float(m.group(2)),
        "cpu": (c1 - c0) / hz * 100,
        "delivered": pose["unique"] / max(pose["span_ticks"], 1),
        "pose_p50": pose["latency_us"]["p50"],
        "pose_p99": pose["latency_us"]["p99"],
        "cmd_p50": float(np.percentile(applied, 50)),
        "cmd_p99": float(np.percentile(applied, 99)),
    }


def main() -> None:
    if os.environ.get("QUADSIM_DDS_ISOLATED") != "1":
        iso = str(REPO / "tests" / "isolated")
        os.execv(iso, [iso, sys.executable, *sys.argv])
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=int, default=8)
    ap.add_argument("--rounds", type=int, default=3)
    target = Path(os.environ.get("CARGO_TARGET_DIR", "target"))
    default_bin = os.environ.get("QUADSIM_BIN") or (
        (target if target.is_absolute() else REPO / target) / "release" / "quadsim"
    )
    ap.add_argument("--bin", type=Path, default=Path(default_bin))
    ap.add_argument("--peer", type=Path, default=REPO / "target/fastdds-peer/quadsim_fastdds_peer")
    a = ap.parse_args()
    with tempfile.TemporaryDirectory() as d:
        ks = keystore(a.bin, Path(d))
        rows: dict[str, list[dict]] = {"unsecured": [], "secured": []}
        domain = 80
        for _ in range(a.rounds):
            for case, got in rows.items():
                got.append(run(case == "secured", a.seconds, a.bin, a.peer, ks, domain))
                domain += 1
    med = {c: {k: statistics.median(r[k] for r in rs) for k in rs[0]} for c, rs in rows.items()}
    print(
        f"{a.seconds} s windows, {a.rounds} rounds interleaved, medians; real time, recording "
        "on; Fast DDS peer: pose + imu, a command every 10 ms"
    )
    print(
        f"{'case':<10} {'p50 us':>7} {'p99 us':>7} {'p99 ratio':>9} {'CPU %':>6} "
        f"{'poses':>7} {'pose p50/p99 us':>16} {'cmd->tick p50/p99 us':>21} {'cmd->state p50':>14}"
    )
    for c, r in med.items():
        ratio = r["p99"] / med["unsecured"]["p99"]
        print(
            f"{c:<10} {r['p50']:>7.1f} {r['p99']:>7.1f} {ratio:>9.2f} {r['cpu']:>6.1f} "
            f"{r['delivered']:>7.1%} {r['pose_p50']:>7.0f}/{r['pose_p99']:<8.0f} "
            f"{r['cmd_p50']:>10.0f}/{r['cmd_p99']:<10.0f} {r['cmd_p50'] + r['pose_p50']:>14.0f}"
        )
    for c, rs in rows.items():
        print(f"  {c}: p99 per round " + ", ".join(f"{r['p99']:.0f}" for r in rs))


if __name__ == "__main__":
    main()
