"""Publication lateness of `quadsim run` against the bare loop's wake-up lateness, in one run.

Runs at the same time, on the same machine (so both see the same load):
  1. `quadsim run` (real time, recording on) with a Cyclone DDS peer process subscribed to every
     topic (pose, twist, odom, imu reliable; /tf, /diagnostics too). For each state sample the
     peer takes, publication lateness = RTPS source timestamp - header.stamp: how long after its
     tick was due the node handed the sample to DDS (ros2-client stamps it at `publish()`);
  2. once the peer receives every state topic, the bare absolute-deadline loop
     (`benches/rt_loop.rs`, the node's real-time setup) for the same number of seconds.
Prints p50/p99/p99.9/max of the bare loop's wake-up lateness and of publication lateness (all
state topics, then each), the ratio of the p99s (target <= 2), the node's own loop lateness and
the node's breakdown of where the time goes (from its exit summary: loop -> queue, queue -> DDS
thread, publish()), and the load average before and after.

Opens DDS participants: it re-runs itself inside tests/isolated (a private network namespace).
The binaries come from $CARGO_TARGET_DIR (default target/): `--bin` or $QUADSIM_BIN overrides
the node's.

    .venv/bin/python benches/pub_lateness.py [--seconds 20]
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
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]

BARE = re.compile(
    r"p50 ([0-9.]+) us, p99 ([0-9.]+) us, p99.9 ([0-9.]+) us, max ([0-9.]+) us; (\d+) ticks late"
)

SUBSCRIBER = r"""
import json, sys, time
sys.path.insert(0, sys.argv[1])
from quadsim_dds.peer import Peer
from quadsim_commander.backend_cyclonedds import reliable_qos
from quadsim_commander import dds_types as t
from quadsim_dds.types import TFMessage_
domain, seconds, out = int(sys.argv[2]), float(sys.argv[3]), sys.argv[4]
STATE = [("pose", t.PoseStamped_), ("twist", t.TwistStamped_), ("odom", t.Odometry_),
         ("imu", t.Imu_)]
with Peer(domain_id=domain) as peer:
    readers = [(n, ty, peer.reader(n, ty, reliable_qos(depth=1000))) for n, ty in STATE]
    others = [peer.subscribe("/tf", TFMessage_), peer.subscribe("/diagnostics", t.DiagnosticArray_)]
    lat = {n: [] for n, _, _ in readers}

    def drain(record):
        got_any = set()
        for n, ty, r in readers:
            while True:
                got = r.take(N=256)
                if not got:
                    break
                for s in got:
                    if isinstance(s, ty):
                        got_any.add(n)
                        if record:
                            st = s.header.stamp
                            lat[n].append(s.sample_info.source_timestamp
                                          - (st.sec * 1_000_000_000 + st.nanosec))
        return got_any

    seen, t0 = set(), time.monotonic()
    while len(seen) < len(readers):
        assert time.monotonic() - t0 < 20, f"no samples on {set(lat) - seen}"
        seen |= drain(False)
        time.sleep(0.01)
    time.sleep(0.5)  # discovery settled
    drain(False)
    print("ready", flush=True)
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        drain(True)
        time.sleep(0.002)
    drain(True)
    Path = __import__("pathlib").Path
    Path(out).write_text(json.dumps(lat))
"""


def target_dir() -> Path:
    d = Path(os.environ.get("CARGO_TARGET_DIR", "target"))
    return d if d.is_absolute() else REPO / d


def rt_loop_exe() -> Path:
    """Builds benches/rt_loop.rs if needed (in $CARGO_TARGET_DIR) and returns its executable."""
    r = subprocess.run(
        ["cargo", "bench", "--quiet", "--bench", "rt_loop", "--no-run", "--message-format=json"],
        cwd=REPO,
        capture_output=True,
        text=True,
    )
    if r.returncode != 0:
        raise SystemExit(f"cannot build benches/rt_loop.rs:\n{r.stderr}")
    for line in r.stdout.splitlines():
        m = json.loads(line)
        if (
            m.get("reason") == "compiler-artifact"
            and m["target"]["name"] == "rt_loop"
            and m.get("executable")
        ):
            return Path(m["executable"])
    raise SystemExit("cargo did not report the rt_loop executable")


def pct(xs: list[float]) -> list[float]:
    """p50, p99, p99.9, max of `xs` (nearest rank)."""
    s = sorted(xs)
    at = lambda q: s[min(len(s) - 1, max(0, int(q * len(s) + 0.999999) - 1))]
    return [at(0.5), at(0.99), at(0.999), s[-1]]


def loadavg() -> str:
    return " ".join(Path("/proc/loadavg").read_text().split()[:3])


def run(seconds: int, binary: Path, bare_exe: Path) -> dict:
    domain = 43
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain))
    with tempfile.TemporaryDirectory() as d:
        rec, lat_file = Path(d) / "bench.mcap", Path(d) / "lat.json"
        node = subprocess.Popen(
            [str(binary), "run", "--record", str(rec)],
            env=env,
            stdout=subprocess.PIPE,
            stderr=subprocess.DEVNULL,
            text=True,
        )
        sub = subprocess.Popen(
            [
                sys.executable,
                "-c",
                SUBSCRIBER,
                str(REPO / "tests" / "python"),
                str(domain),
                str(seconds),
                str(lat_file),
            ],
            env=env,
            stdout=subprocess.PIPE,
            text=True,
        )
        try:
            assert sub.stdout.readline().strip() == "ready", "the subscriber did not start"
            bare = subprocess.run(
                [str(bare_exe), str(seconds)], check=True, capture_output=True, text=True
            ).stdout
            assert sub.wait(timeout=60) == 0, "the subscriber failed"
        finally:
            node.send_signal(signal.SIGINT)
            out, _ = node.communicate(timeout=20)
            if sub.poll() is None:
                sub.kill()
        lat = json.loads(lat_file.read_text())
    m = BARE.search(bare)
    assert m, bare
    n = BARE.search(out)
    assert n and node.returncode == 0, out
    return {
        "bare": [float(m.group(i)) for i in range(1, 5)],
        "bare_late": int(m.group(5)),
        "bare_notes": bare.strip().rsplit("; ", 1)[-1],
        "loop": [float(n.group(i)) for i in range(1, 5)],
        "loop_late": int(n.group(5)),
        "lat": {k: [v / 1000 for v in vs] for k, vs in lat.items()},
        "summary": out,
    }


def main() -> None:
    if os.environ.get("QUADSIM_DDS_ISOLATED") != "1":
        iso = str(REPO / "tests" / "isolated")
        os.execv(iso, [iso, sys.executable, *sys.argv])
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=int, default=20)
    ap.add_argument(
        "--bin",
        type=Path,
        default=Path(os.environ.get("QUADSIM_BIN") or target_dir() / "release" / "quadsim"),
        help="the node ($QUADSIM_BIN, else $CARGO_TARGET_DIR/release/quadsim)",
    )
    ap.add_argument("--summary", action="store_true", help="also print the node's exit summary")
    a = ap.parse_args()

    bare_exe = rt_loop_exe()
    load0 = loadavg()
    r = run(a.seconds, a.bin, bare_exe)
    load1 = loadavg()
    allv = [x for vs in r["lat"].values() for x in vs]
    print(
        f"{a.seconds} s, the bare loop and the node at the same time; load average {load0} before, "
        f"{load1} after ({os.cpu_count()} CPUs)"
    )
    print(f"{'[us]':34} {'p50':>8} {'p99':>8} {'p99.9':>8} {'max':>9} {'n':>7}")
    row = lambda label, p, n: print(
        f"{label:34} {p[0]:8.1f} {p[1]:8.1f} {p[2]:8.1f} {p[3]:9.1f} {n:>7}"
    )
    row("bare loop wake-up lateness", r["bare"], f"{r['bare_late']} late")
    row("node loop lateness", r["loop"], f"{r['loop_late']} late")
    pub = pct(allv)
    row("publication lateness, all state", pub, len(allv))
    for k, vs in r["lat"].items():
        row(f"  {k}", pct(vs), len(vs))
    print(
        f"p99 ratio publication / bare loop: {pub[1] / max(r['bare'][1], 1e-9):.2f} (target <= 2)"
    )
    print(f"bare loop: {r['bare_notes']}")
    for line in r["summary"].splitlines():
        if line.startswith("quadsim run:") or "handoff" in line or "recorder:" in line:
            print(f"node: {line.strip()}")
    if a.summary:
        print(r["summary"])


if __name__ == "__main__":
    main()
