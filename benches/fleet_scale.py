"""A fleet in one node at N = 1, 10, 30, 100 vehicles, next to a bare 1 kHz loop, on this machine.

For each N, `quadsim run` (real time, recording on) flies N vehicles for the same number of
seconds while a reader process subscribes to every vehicle's pose, twist, odom and imu (reliable,
volatile, keep-last ``--depth``, 100 by default; ``--best-effort`` for the C/C++ ones) and counts
what arrives. The reader is the Fast
DDS C++ peer in its fleet mode (``--reader cpp``, the default: ``tests/fastdds/build`` builds it),
the Cyclone DDS C reader with the same options and output (``--reader cyclone``:
``tests/cyclone/build``, or ``$QUADSIM_CYCLONE_READER``; 6-8 times less CPU per sample than the
Fast DDS peer, and it gets 93-99 % at N = 30 at 1 kHz where that one gets a fifth to a quarter; at
N = 100 at 1 kHz neither gets samples from the node yet, so ``cpp`` stays the default), or a
Cyclone DDS peer in Python (``--reader python``, ``--peer-topics`` to choose its topics), which
cannot keep up with 400 k samples/s and so measures itself more than the node.

N = 100 publishes its state at 100 Hz (`publish.rate_hz.*`), physics at 1 kHz, unless
``--full-rate``: every N at 1 kHz (the issue's target: 400 k messages/s at N = 100).

Prints per N and binary: loop lateness p50/p99 (and the ratio to the bare loop's p99, measured
first in the same run), node CPU (and its busiest threads), state messages offered per second,
delivered per second to the reader (and its CPU), recorder drops. ``--before PATH`` runs a second
binary (the one before a change) right before this one at each N, and prints both side by side,
with the UDP datagrams sent per second in the namespace (node and reader: /proc/net/snmp).
The engine's compute per tick is `cargo bench --bench fleet_tick`; the recorder alone at the
N = 100 message rate is `cargo bench --bench recorder_fleet`.

Opens DDS participants: it re-runs itself inside tests/isolated (a private network namespace).

    .venv/bin/python benches/fleet_scale.py [--seconds 10] [--sizes 1,10,30,100] [--full-rate]
        [--reader cpp|cyclone|python] [--depth 100] [--before PATH] [--bin PATH]
"""

from __future__ import annotations

import argparse
import json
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

from node_vs_bare import LATENESS, bare_loop, cpu_ticks, thread_ticks

STATE = ("pose", "twist", "odom", "imu")
PEER = Path(
    os.environ.get("QUADSIM_FASTDDS_PEER", REPO / "target/fastdds-peer/quadsim_fastdds_peer")
)
CYCLONE_READER = Path(
    os.environ.get("QUADSIM_CYCLONE_READER", REPO / "target/cyclone-reader/fleet_reader")
)
#: The C/C++ readers: the same options and the same JSON line (fleet mode).
NATIVE = ("cpp", "cyclone")

SUBSCRIBER = """
import sys, time
sys.path.insert(0, sys.argv[1])
from quadsim_dds.peer import Peer
from quadsim_commander.backend_cyclonedds import reliable_qos
from quadsim_commander import dds_types as t
from quadsim_dds.types import TFMessage_
n, seconds, which, depth = int(sys.argv[3]), float(sys.argv[4]), sys.argv[5].split(","), int(sys.argv[6])
types = {"pose": t.PoseStamped_, "twist": t.TwistStamped_, "odom": t.Odometry_, "imu": t.Imu_}
names = ["/quad"] if n == 1 else [f"/quad{i}" for i in range(n)]
with Peer(domain_id=int(sys.argv[2]), namespace="/", poll_interval=0.001) as peer:
    readers = [peer.subscribe(f"{v}/{w}", types[w], qos=reliable_qos(depth))
               for v in names for w in which]
    # Counted from when every reader has its first sample.
    end = time.monotonic() + 60
    while not all(len(c) for c in readers) and time.monotonic() < end:
        time.sleep(0.05)
    print("window starts", file=sys.stderr, flush=True)
    before = sum(len(c) for c in readers)
    t0 = time.monotonic()
    time.sleep(seconds)
    print(sum(len(c) for c in readers) - before, time.monotonic() - t0, flush=True)
"""


def reader_cmd(a: argparse.Namespace, n: int, domain: int) -> list[str]:
    if a.reader in NATIVE:
        peer = a.peer if a.reader == "cpp" else a.cyclone_reader
        return (
            [str(peer), "--fleet", str(n), "--duration", str(a.seconds), "--wait", "30"]
            + [
                "--depth",
                str(a.depth),
                "--domain",
                str(domain),
            ]
            + (["--best-effort"] if a.best_effort else [])
        )
    return [
        sys.executable,
        "-c",
        SUBSCRIBER,
        str(REPO / "tests" / "python"),
        str(domain),
        str(n),
        str(a.seconds),
        a.peer_topics,
        str(a.depth),
    ]


def out_datagrams() -> int:
    """UDP datagrams sent in this network namespace so far (the node's and the reader's)."""
    with open("/proc/net/snmp") as f:
        head, values = [line.split() for line in f if line.startswith("Udp:")][:2]
    return int(values[head.index("OutDatagrams")])


def run_fleet(a: argparse.Namespace, n: int, binary: Path, domain: int) -> dict:
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain))
    rate = 100 if n >= 100 and not a.full_rate else 1000
    which = ",".join(STATE) if a.reader in NATIVE else a.peer_topics
    params = {"fleet.count": str(n)}
    if rate != 1000:
        for t in STATE:
            params[f"publish.rate_hz.{t}"] = str(float(rate))
    args = [x for k, v in params.items() for x in ("-p", f"{k}:={v}")]
    with tempfile.TemporaryDirectory() as d:
        node = subprocess.Popen(
            [str(binary), "run", "--record", str(Path(d) / "fleet.mcap"), "--ros-args", *args],
            env=env,
            stdout=subprocess.PIPE,
            stderr=subprocess.DEVNULL,
            text=True,
        )
        time.sleep(1.0)
        sub = subprocess.Popen(
            reader_cmd(a, n, domain),
            env=env,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        # The node's CPU over the reader's counting window (which starts after discovery, once
        # every reader has a sample: the reader says so on stderr).
        err = []
        for line in sub.stderr:
            err.append(line)
            if "window starts" in line:
                break
        t0 = time.perf_counter()
        c0, th0, d0 = cpu_ticks(node.pid), thread_ticks(node.pid), out_datagrams()
        out = sub.communicate(timeout=a.seconds + 120)[0]
        c1, th1, d1 = cpu_ticks(node.pid), thread_ticks(node.pid), out_datagrams()
        wall = time.perf_counter() - t0
        hz = os.sysconf("SC_CLK_TCK") * wall
        node.send_signal(signal.SIGINT)
        summary, _ = node.communicate(timeout=60)
    readers = n * len(which.split(","))
    if a.reader in NATIVE:
        # Exit 3: some reader had no sample after --wait s; the peer counted all the same.
        assert sub.returncode in (0, 3), f"reader exited {sub.returncode}: {''.join(err)}\n{out}"
        j = json.loads(out.strip().splitlines()[-1])
        got, span, reader_cpu = j["total"], j["window_s"], j["cpu_pct"]
        readers = j["readers_with_samples"]
    else:
        assert sub.returncode == 0, f"reader exited {sub.returncode}: {''.join(err)}\n{out}"
        got, span = out.split()
        got, span, reader_cpu = int(got), float(span), float("nan")
    m = LATENESS.search(summary)
    dropped = re.search(r"recorder: (\d+) messages dropped", summary)
    assert m and dropped and node.returncode == 0, summary
    threads = {k: (v - th0.get(k, 0)) / hz * 100 for k, v in th1.items()}
    return {
        "n": n,
        "rate": rate,
        "p50": float(m.group(1)),
        "p99": float(m.group(2)),
        "late": int(m.group(5)),
        "cpu": (c1 - c0) / hz * 100,
        "threads": threads,
        "offered": n * len(which.split(",")) * rate,
        "delivered": got / span,
        "reader_cpu": reader_cpu,
        "readers": f"{readers}/{n * len(which.split(','))}",
        "dropped": int(dropped.group(1)),
        "datagrams": (d1 - d0) / wall,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=int, default=10)
    ap.add_argument("--sizes", default="1,10,30,100")
    ap.add_argument("--reader", choices=("cpp", "cyclone", "python"), default="cpp")
    ap.add_argument("--peer", type=Path, default=PEER, help="the Fast DDS peer (--reader cpp)")
    ap.add_argument(
        "--cyclone-reader",
        type=Path,
        default=CYCLONE_READER,
        help="the Cyclone DDS fleet reader (--reader cyclone)",
    )
    ap.add_argument("--depth", type=int, default=100, help="the readers' keep-last depth")
    ap.add_argument(
        "--best-effort", action="store_true", help="the C/C++ reader best-effort, not reliable"
    )
    ap.add_argument(
        "--peer-topics",
        default=",".join(STATE),
        help="what the Python reader subscribes to, of every vehicle (the C/C++ ones: all four)",
    )
    ap.add_argument(
        "--full-rate", action="store_true", help="state at 1 kHz for every N (also N = 100)"
    )
    target = Path(os.environ.get("CARGO_TARGET_DIR", "target"))
    default_bin = os.environ.get("QUADSIM_BIN") or (
        (target if target.is_absolute() else REPO / target) / "release" / "quadsim"
    )
    ap.add_argument("--bin", type=Path, default=Path(default_bin))
    ap.add_argument("--before", type=Path, default=None, help="a second binary, run first")
    a = ap.parse_args()
    if os.environ.get("QUADSIM_DDS_ISOLATED") != "1":
        # Outside the namespace: the build may install its packages.
        if a.reader == "cpp" and "QUADSIM_FASTDDS_PEER" not in os.environ:
            subprocess.run([str(REPO / "tests" / "fastdds" / "build")], check=True)
        if a.reader == "cyclone" and "QUADSIM_CYCLONE_READER" not in os.environ:
            subprocess.run([str(REPO / "tests" / "cyclone" / "build")], check=True)
        iso = str(REPO / "tests" / "isolated")
        os.execv(iso, [iso, sys.executable, *sys.argv])
    bins = [("this", a.bin)] if a.before is None else [("before", a.before), ("this", a.bin)]
    bare, bare_late = bare_loop(a.seconds)
    rows = []
    domain = 60
    for n in a.sizes.split(","):
        for label, binary in bins:
            rows.append((label, run_fleet(a, int(n), binary, domain)))
            domain += 1
    reader = {
        "cpp": f"the Fast DDS C++ peer reads {','.join(STATE)}",
        "cyclone": f"the Cyclone DDS C reader reads {','.join(STATE)}",
    }.get(a.reader, f"a Python Cyclone DDS peer reads {a.peer_topics}")
    print(
        f"{a.seconds} s each, one after the other, on this machine; bare loop first; {reader} of "
        f"every vehicle ({'best-effort' if a.best_effort else 'reliable'}, keep-last {a.depth})"
    )
    for label, binary in bins:
        print(f"  {label}: {binary}")
    print(f"bare loop lateness p50 {bare[0]:.1f} us, p99 {bare[1]:.1f} us, {bare_late} late ticks")
    print(
        f"{'N':>4} {'binary':>6} {'state Hz':>8} {'p50 us':>8} {'p99 us':>8} {'p99/bare':>8} "
        f"{'late':>6} {'CPU %':>6} {'offered/s':>10} {'got/s':>10} {'got %':>6} "
        f"{'reader CPU%':>11} {'readers':>9} {'rec drops':>9} {'UDP out/s':>9}"
    )
    for label, r in rows:
        print(
            f"{r['n']:>4} {label:>6} {r['rate']:>8} {r['p50']:>8.1f} {r['p99']:>8.1f} "
            f"{r['p99'] / max(bare[1], 1e-9):>8.2f} {r['late']:>6} {r['cpu']:>6.1f} "
            f"{r['offered']:>10} {r['delivered']:>10.0f} "
            f"{100 * r['delivered'] / r['offered']:>6.1f} {r['reader_cpu']:>11.1f} {r['readers']:>9} "
            f"{r['dropped']:>9} {r['datagrams']:>9.0f}"
        )
    for label, r in rows:
        busy = sorted(r["threads"].items(), key=lambda kv: -kv[1])
        print(
            f"  N={r['n']} {label} by thread: "
            + ", ".join(f"{k} {v:.1f} %" for k, v in busy if v >= 0.5)
        )


if __name__ == "__main__":
    main()
