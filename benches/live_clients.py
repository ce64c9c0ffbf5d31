"""The live view's cost to the loop, side by side in one run on this machine: `quadsim run`
(real time, recording on, 1 kHz) for the same number of seconds with

  * no live view,
  * `--live` and no client,
  * `--live` and ten clients reading every state topic (pose, twist, odom, imu, markers, /tf),
  * `--live` and one client that subscribes to everything and then stops reading,

the cases interleaved over ``--rounds`` rounds. Prints per case the median over rounds of loop
lateness p50/p99 (and p99 against the no-view runs), node CPU, the messages the view served and
dropped (at the loop's handoff; from slow clients' outboxes), and what the clients received.

Opens DDS participants: it re-runs itself inside tests/isolated (a private network namespace).

    .venv/bin/python benches/live_clients.py [--seconds 10] [--rounds 3]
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
sys.path.insert(0, str(REPO / "benches"))

from foxglove_ws import LIVE, FoxgloveClient
from websockets.exceptions import ConnectionClosed

from node_vs_bare import LATENESS, cpu_ticks

SERVED = re.compile(
    r"live view: (\d+) messages served, (\d+) dropped at the handoff, (\d+) dropped for slow clients"
)
TOPICS = ["/quad/pose", "/quad/twist", "/quad/odom", "/quad/imu", "/quad/markers", "/tf"]
CASES = ["no view", "view, no client", "view, 10 clients", "view, 1 stalled client"]


def run(case: str, seconds: int, binary: Path, domain: int) -> dict:
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), RUST_LOG="warn,quadsim=info")
    live = case != "no view"
    with tempfile.TemporaryDirectory() as d:
        args = [str(binary), "run", "--record", str(Path(d) / "live.mcap")]
        if live:
            args += ["--live", "127.0.0.1:0"]
        node = subprocess.Popen(
            args, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
        )
        url = None
        if live:
            err_lines: list[str] = []
            while url is None:
                line = node.stderr.readline()
                assert line, "".join(err_lines)
                err_lines.append(line)
                if m := LIVE.search(line):
                    url = f"ws://{m.group(1)}"
        threading.Thread(target=node.stderr.read, daemon=True).start()
        clients: list[FoxgloveClient] = []
        n = {"view, 10 clients": 10, "view, 1 stalled client": 1}.get(case, 0)
        for _ in range(n):
            c = FoxgloveClient(url).connect()
            c.wait_for_channels(TOPICS)
            c.subscribe(*TOPICS)
            clients.append(c)
        stop = threading.Event()
        readers = []
        if case == "view, 10 clients":

            def read(c: FoxgloveClient) -> None:
                try:
                    while not stop.is_set():
                        c.pump(0.05)
                except ConnectionClosed:  # the node stopped first
                    pass

            readers = [threading.Thread(target=read, args=(c,), daemon=True) for c in clients]
            for r in readers:
                r.start()
        time.sleep(1.0)
        t0 = time.perf_counter()
        c0 = cpu_ticks(node.pid)
        time.sleep(seconds)
        c1 = cpu_ticks(node.pid)
        hz = os.sysconf("SC_CLK_TCK") * (time.perf_counter() - t0)
        stop.set()
        for r in readers:
            r.join()
        node.send_signal(signal.SIGINT)
        out, _ = node.communicate(timeout=30)
        received = sum(len(v) for c in clients for v in c.received.values())
        for c in clients:
            c.close()
    m = LATENESS.search(out)
    assert m and node.returncode == 0, out
    s = SERVED.search(out)
    return {
        "p50": float(m.group(1)),
        "p99": float(m.group(2)),
        "cpu": (c1 - c0) / hz * 100,
        "served": int(s.group(1)) if s else 0,
        "handoff": int(s.group(2)) if s else 0,
        "slow": int(s.group(3)) if s else 0,
        "received": received if case != "view, 1 stalled client" else 0,
    }


def main() -> None:
    if os.environ.get("QUADSIM_DDS_ISOLATED") != "1":
        iso = str(REPO / "tests" / "isolated")
        os.execv(iso, [iso, sys.executable, *sys.argv])
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=int, default=10)
    ap.add_argument("--rounds", type=int, default=3)
    target = Path(os.environ.get("CARGO_TARGET_DIR", "target"))
    default_bin = os.environ.get("QUADSIM_BIN") or (
        (target if target.is_absolute() else REPO / target) / "release" / "quadsim"
    )
    ap.add_argument("--bin", type=Path, default=Path(default_bin))
    a = ap.parse_args()
    results: dict[str, list[dict]] = {c: [] for c in CASES}
    domain = 70
    for _ in range(a.rounds):
        for case in CASES:
            results[case].append(run(case, a.seconds, a.bin, domain))
            domain += 1
    med = {c: {k: statistics.median(r[k] for r in rs) for k in rs[0]} for c, rs in results.items()}
    base = med["no view"]["p99"]
    print(f"{a.seconds} s per run, {a.rounds} rounds interleaved, medians; real time, recording on")
    print(
        f"{'case':<24} {'p50 us':>7} {'p99 us':>7} {'p99/none':>8} {'CPU %':>6} "
        f"{'served':>8} {'handoff drop':>12} {'slow drop':>9} {'clients got':>11}"
    )
    for c in CASES:
        r = med[c]
        print(
            f"{c:<24} {r['p50']:>7.1f} {r['p99']:>7.1f} {r['p99'] / max(base, 1e-9):>8.2f} "
            f"{r['cpu']:>6.1f} {r['served']:>8.0f} {r['handoff']:>12.0f} {r['slow']:>9.0f} "
            f"{r['received']:>11.0f}"
        )
    for c in CASES:
        print(f"  {c}: p99 per round " + ", ".join(f"{r['p99']:.0f}" for r in results[c]))


if __name__ == "__main__":
    main()
