"""`quadsim run` against a bare absolute-deadline loop, side by side on this machine.

Runs, one after the other for the same number of seconds each:
  1. the bare loop (`cargo bench --bench rt_loop`): the limit any 1 kHz loop reaches here;
  2. `quadsim run` with recording on and a Cyclone DDS peer subscribed to every topic, which also
     measures command -> state latency (a thrust step in mixer mode, then the first IMU sample
     whose specific force shows it).
Prints both loops' lateness p50/p99/p99.9/max and late ticks, the node's drift, recorder drops,
CPU and peak RSS, the latency percentiles, and each target's verdict.

Opens DDS participants: it re-runs itself inside tests/isolated (a private network namespace).

    .venv/bin/python benches/node_vs_bare.py [--seconds 20]
"""

from __future__ import annotations

import argparse
import os
import re
import signal
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tests" / "python"))

LATENESS = re.compile(
    r"p50 ([0-9.]+) us, p99 ([0-9.]+) us, p99.9 ([0-9.]+) us, max ([0-9.]+) us; (\d+) ticks late"
)


def bare_loop(seconds: int) -> tuple[list[float], int]:
    out = subprocess.run(
        ["cargo", "bench", "--quiet", "--bench", "rt_loop", "--", str(seconds)],
        cwd=REPO,
        check=True,
        capture_output=True,
        text=True,
    ).stdout
    m = LATENESS.search(out)
    assert m, out
    return [float(m.group(i)) for i in range(1, 5)], int(m.group(5))


def cpu_ticks(pid: int) -> int:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return int(fields[11]) + int(fields[12])  # utime + stime


def thread_ticks(pid: int) -> dict[str, int]:
    """utime + stime of each of the process's threads, by thread name (names summed)."""
    out: dict[str, int] = {}
    for task in Path(f"/proc/{pid}/task").iterdir():
        try:
            name, rest = task.joinpath("stat").read_text().split("(", 1)[1].rsplit(")", 1)
        except OSError:
            continue
        fields = rest.split()
        out[name] = out.get(name, 0) + int(fields[11]) + int(fields[12])
    return out


def peak_rss_mb(pid: int) -> float:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmHWM:"):
            return int(line.split()[1]) / 1024
    return float("nan")


SUBSCRIBER = """
import sys, time
sys.path.insert(0, sys.argv[1])
from quadsim_dds.peer import Peer
from quadsim_commander.backend_cyclonedds import reliable_qos
from quadsim_commander import dds_types as t
from quadsim_dds.types import TFMessage_
with Peer(domain_id=int(sys.argv[2])) as peer:
    readers = {n: peer.subscribe(n, ty, qos=reliable_qos()) for n, ty in [
        ("pose", t.PoseStamped_), ("twist", t.TwistStamped_), ("odom", t.Odometry_),
        ("/tf", TFMessage_), ("/diagnostics", t.DiagnosticArray_)]}
    time.sleep(float(sys.argv[3]))
    print({n: len(c) for n, c in readers.items()}, flush=True)
"""


def node_run(seconds: int, binary: Path) -> dict:
    from cyclonedds.core import Listener
    from cyclonedds.sub import DataReader
    from quadsim_commander import dds_types as t
    from quadsim_commander.backend_cyclonedds import best_effort_qos
    from quadsim_dds.peer import Peer

    domain = 42
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain))
    params = {
        "initial_state.position": "[0.0,0.0,5.0]",
        "motors.time_constant": "0.0",
        "airframe.linear_drag": "[0.0,0.0,0.0]",
        "imu.gyro_noise_density": "0.0",
        "imu.gyro_bias_random_walk": "0.0",
        "imu.accel_noise_density": "0.0",
        "imu.accel_bias_random_walk": "0.0",
        "command.timeout": "5.0",
    }
    args = [a for k, v in params.items() for a in ("-p", f"{k}:={v}")]
    with tempfile.TemporaryDirectory() as d:
        rec = Path(d) / "bench.mcap"
        node = subprocess.Popen(
            [str(binary), "run", "--record", str(rec), "--ros-args", *args],
            env=env,
            stdout=subprocess.PIPE,
            stderr=subprocess.DEVNULL,
            text=True,
        )
        # Every topic is subscribed once: imu by the latency probe here, the rest by a separate
        # peer process, so its Python work does not delay the probe's callbacks (one GIL each).
        sub = subprocess.Popen(
            [
                sys.executable,
                "-c",
                SUBSCRIBER,
                str(REPO / "tests" / "python"),
                str(domain),
                str(seconds + 3),
            ],
            env=env,
            stdout=subprocess.PIPE,
            text=True,
        )
        with Peer(domain_id=domain) as peer:
            # The latency probe: a listener timestamps IMU samples as they arrive.
            want = {"u": None, "sent": 0.0}
            lat: list[float] = []
            lock = threading.Lock()

            class OnImu(Listener):
                def on_data_available(self, reader):
                    now = time.perf_counter()
                    if reader is None:  # the reader is being deleted
                        return
                    for s in reader.take(N=64):
                        if not isinstance(s, t.Imu_):
                            continue
                        seen["imu"] += 1
                        with lock:
                            u = want["u"]
                            if u is not None and abs(s.linear_acceleration.z - u) < 1e-6:
                                lat.append(now - want["sent"])
                                want["u"] = None

            imu_reader = DataReader(
                peer.dp, peer._topic("rt/quad/imu", t.Imu_), qos=best_effort_qos(), listener=OnImu()
            )
            seen = {"imu": 0}
            assert peer.wait_for(lambda: seen["imu"] > 100, timeout=15), "no IMU samples"
            peer.wait_command_matched(reliable=True, timeout=5)
            t0 = time.perf_counter()
            c0, th0 = cpu_ticks(node.pid), thread_ticks(node.pid)
            k = 0
            while time.perf_counter() - t0 < seconds - 1:
                u = 9.31 if k % 2 else 10.31
                with lock:
                    want["u"], want["sent"] = u, time.perf_counter()
                peer.send_mixer([u, 0.0, 0.0, 0.0], reliable=True)
                k += 1
                time.sleep(0.1)
            c1, th1 = cpu_ticks(node.pid), thread_ticks(node.pid)
            span = os.sysconf("SC_CLK_TCK") * (time.perf_counter() - t0)
            cpu = (c1 - c0) / span * 100
            threads = {n: (v - th0.get(n, 0)) / span * 100 for n, v in th1.items()}
            rss = peak_rss_mb(node.pid)
            imu_count = seen["imu"]
            del imu_reader
        received = sub.communicate(timeout=30)[0].strip()
        node.send_signal(signal.SIGINT)
        out, _ = node.communicate(timeout=10)
    m = LATENESS.search(out)
    drift = re.search(r"(\d+) ticks due, (\d+) run \(drift (-?\d+)\)", out)
    dropped = re.search(r"recorder: (\d+) messages dropped", out)
    assert m and drift and dropped and node.returncode == 0, out
    lat_ms = sorted(x * 1000 for x in lat)
    q = lambda p: lat_ms[min(len(lat_ms) - 1, int(p * len(lat_ms)))]
    return {
        "lateness": [float(m.group(i)) for i in range(1, 5)],
        "late": int(m.group(5)),
        "due": int(drift.group(1)),
        "ran": int(drift.group(2)),
        "drift": int(drift.group(3)),
        "dropped": int(dropped.group(1)),
        "cpu": cpu,
        "threads": threads,
        "rss": rss,
        "received": received,
        "latency": (statistics.median(lat_ms), q(0.99), max(lat_ms), len(lat_ms), k),
        "imu": imu_count,
    }


def main() -> None:
    if os.environ.get("QUADSIM_DDS_ISOLATED") != "1":
        os.execv(
            str(REPO / "tests" / "isolated"),
            [str(REPO / "tests" / "isolated"), sys.executable, *sys.argv],
        )
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=int, default=20)
    target = Path(os.environ.get("CARGO_TARGET_DIR", "target"))
    default_bin = (
        os.environ.get("QUADSIM_BIN")
        or (target if target.is_absolute() else REPO / target) / "release" / "quadsim"
    )
    ap.add_argument(
        "--bin",
        type=Path,
        default=Path(default_bin),
        help="the node ($QUADSIM_BIN, else $CARGO_TARGET_DIR/release/quadsim)",
    )
    a = ap.parse_args()

    bare, bare_late = bare_loop(a.seconds)
    n = node_run(a.seconds, a.bin)
    print(f"{a.seconds} s each, one after the other, on this machine")
    print(f"{'lateness [us]':24} {'p50':>8} {'p99':>8} {'p99.9':>8} {'max':>9} {'late ticks':>11}")
    for label, l, late in [
        ("bare loop", bare, bare_late),
        ("quadsim run + peer + rec", n["lateness"], n["late"]),
    ]:
        print(f"{label:24} {l[0]:8.1f} {l[1]:8.1f} {l[2]:8.1f} {l[3]:9.1f} {late:11d}")
    ratio = n["lateness"][1] / max(bare[1], 1e-9)
    p50, p99, mx, count, sent = n["latency"]
    print(f"p99 ratio node/bare: {ratio:.2f} (target <= 1.5)")
    print(f"drift: {n['ran']} ticks run, {n['due']} due ({n['drift']:+d}; target within 1)")
    print(f"recorder drops: {n['dropped']} (target 0)")
    print(
        f"node CPU: {n['cpu']:.1f} % of a core (target <= 25); peak RSS {n['rss']:.1f} MB (target <= 50)"
    )
    busy = sorted(n["threads"].items(), key=lambda kv: -kv[1])
    print("  by thread: " + ", ".join(f"{k} {v:.1f} %" for k, v in busy if v >= 0.1))
    print(
        f"command -> state latency: p50 {p50:.2f} ms, p99 {p99:.2f} ms, max {mx:.2f} ms over {count}/{sent} steps "
        f"(targets 1.5 / 3 ms)"
    )
    print(
        f"subscriber peer received (reliable readers, while the node ran): {n['received']}; "
        f"the probe's best-effort imu reader: {n['imu']}"
    )


if __name__ == "__main__":
    main()
