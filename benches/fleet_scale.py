"""A fleet in one node at N = 1, 10, 30, 100 vehicles, next to a bare 1 kHz loop, on this machine.

For each N, `quadsim run` (real time, recording on) flies N vehicles for the same number of
seconds while a peer process (Cyclone DDS, Python) subscribes to every vehicle's pose, twist,
odom and imu (reliable, keep-last 100; ``--peer-topics`` to choose) and counts what arrives. N = 100 publishes its state at
100 Hz (`publish.rate_hz.*`), physics at 1 kHz. Prints per N: loop lateness p50/p99 (and the
ratio to the bare loop's p99, measured first in the same run), node CPU (and its busiest
threads), state messages offered per second, delivered per second to the peer, recorder drops,
UDP datagrams sent per second in the namespace (node and peer: /proc/net/snmp OutDatagrams).
The engine's compute per tick is `cargo bench --bench fleet_tick`.

Opens DDS participants: it re-runs itself inside tests/isolated (a private network namespace).

    .venv/bin/python benches/fleet_scale.py [--seconds 10] [--sizes 1,10,30,100]
"""

from __future__ import annotations

import argparse
import os
import re
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tests" / "python"))
sys.path.insert(0, str(REPO / "benches"))

from node_vs_bare import LATENESS, bare_loop, cpu_ticks, thread_ticks  # noqa: E402

SUBSCRIBER = """
import sys, time
sys.path.insert(0, sys.argv[1])
from quadsim_dds.peer import Peer
from quadsim_commander.backend_cyclonedds import reliable_qos
from quadsim_commander import dds_types as t
from quadsim_dds.types import TFMessage_
n, seconds, which = int(sys.argv[3]), float(sys.argv[4]), sys.argv[5].split(",")
types = {"pose": t.PoseStamped_, "twist": t.TwistStamped_, "odom": t.Odometry_, "imu": t.Imu_}
names = ["/quad"] if n == 1 else [f"/quad{i}" for i in range(n)]
with Peer(domain_id=int(sys.argv[2]), namespace="/", poll_interval=0.001) as peer:
    readers = [peer.subscribe(f"{v}/{w}", types[w], qos=reliable_qos(100))
               for v in names for w in which]
    # Counted from when every reader has its first sample.
    end = time.monotonic() + 30
    while not all(len(c) for c in readers) and time.monotonic() < end:
        time.sleep(0.05)
    before = sum(len(c) for c in readers)
    t0 = time.monotonic()
    time.sleep(seconds)
    print(sum(len(c) for c in readers) - before, time.monotonic() - t0, flush=True)
"""


def out_datagrams() -> int:
    """UDP datagrams sent in this network namespace so far (the node's and the peer's)."""
    with open("/proc/net/snmp") as f:
        head, values = [line.split() for line in f if line.startswith("Udp:")][:2]
    return int(values[head.index("OutDatagrams")])


def run_fleet(n: int, seconds: int, binary: Path, domain: int, which: str) -> dict:
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain))
    rate = 100 if n >= 100 else 1000
    params = {"fleet.count": str(n)}
    if rate != 1000:
        for t in ("pose", "twist", "odom", "imu"):
            params[f"publish.rate_hz.{t}"] = str(float(rate))
    args = [a for k, v in params.items() for a in ("-p", f"{k}:={v}")]
    with tempfile.TemporaryDirectory() as d:
        node = subprocess.Popen(
            [str(binary), "run", "--record", str(Path(d) / "fleet.mcap"), "--ros-args", *args],
            env=env, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True,
        )
        time.sleep(1.0)
        sub = subprocess.Popen(
            [sys.executable, "-c", SUBSCRIBER, str(REPO / "tests" / "python"), str(domain),
             str(n), str(seconds), which],
            env=env, stdout=subprocess.PIPE, text=True,
        )
        # The node's CPU over the peer's counting window (after its discovery).
        time.sleep(min(10.0, 2.0 + n * 0.1))
        t0 = time.perf_counter()
        c0, th0, d0 = cpu_ticks(node.pid), thread_ticks(node.pid), out_datagrams()
        got, span = sub.communicate(timeout=seconds + 120)[0].split()
        c1, th1, d1 = cpu_ticks(node.pid), thread_ticks(node.pid), out_datagrams()
        wall = time.perf_counter() - t0
        hz = os.sysconf("SC_CLK_TCK") * wall
        node.send_signal(signal.SIGINT)
        out, _ = node.communicate(timeout=30)
    m = LATENESS.search(out)
    dropped = re.search(r"recorder: (\d+) messages dropped", out)
    assert m and dropped and node.returncode == 0, out
    threads = {k: (v - th0.get(k, 0)) / hz * 100 for k, v in th1.items()}
    return {
        "n": n, "rate": rate, "p50": float(m.group(1)), "p99": float(m.group(2)),
        "late": int(m.group(5)), "cpu": (c1 - c0) / hz * 100, "threads": threads,
        "offered": n * len(which.split(",")) * rate, "delivered": int(got) / float(span),
        "dropped": int(dropped.group(1)), "datagrams": (d1 - d0) / wall,
    }


def main() -> None:
    if os.environ.get("QUADSIM_DDS_ISOLATED") != "1":
        iso = str(REPO / "tests" / "isolated")
        os.execv(iso, [iso, sys.executable, *sys.argv])
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=int, default=10)
    ap.add_argument("--sizes", default="1,10,30,100")
    ap.add_argument("--peer-topics", default="pose,twist,odom,imu",
                    help="what the peer subscribes to, of every vehicle")
    target = Path(os.environ.get("CARGO_TARGET_DIR", "target"))
    default_bin = os.environ.get("QUADSIM_BIN") or (
        (target if target.is_absolute() else REPO / target) / "release" / "quadsim"
    )
    ap.add_argument("--bin", type=Path, default=Path(default_bin))
    a = ap.parse_args()
    bare, bare_late = bare_loop(a.seconds)
    rows = [
        run_fleet(int(n), a.seconds, a.bin, 60 + i, a.peer_topics)
        for i, n in enumerate(a.sizes.split(","))
    ]
    print(f"{a.seconds} s each, one after the other, on this machine; bare loop first; "
          f"the peer reads {a.peer_topics} of every vehicle")
    print(f"bare loop lateness p50 {bare[0]:.1f} us, p99 {bare[1]:.1f} us, {bare_late} late ticks")
    print(f"{'N':>4} {'state Hz':>8} {'p50 us':>8} {'p99 us':>8} {'p99/bare':>8} {'late':>6} "
          f"{'CPU %':>6} {'offered/s':>10} {'peer got/s':>10} {'rec drops':>9} {'UDP out/s':>9}")
    for r in rows:
        print(f"{r['n']:>4} {r['rate']:>8} {r['p50']:>8.1f} {r['p99']:>8.1f} "
              f"{r['p99'] / max(bare[1], 1e-9):>8.2f} {r['late']:>6} {r['cpu']:>6.1f} "
              f"{r['offered']:>10} {r['delivered']:>10.0f} {r['dropped']:>9} {r['datagrams']:>9.0f}")
    for r in rows:
        busy = sorted(r["threads"].items(), key=lambda kv: -kv[1])
        print(f"  N={r['n']} by thread: " + ", ".join(f"{k} {v:.1f} %" for k, v in busy if v >= 0.5))


if __name__ == "__main__":
    main()
