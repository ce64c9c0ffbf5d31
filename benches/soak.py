"""Soak: `quadsim run` for 10 minutes at 1 kHz with recording on and a Cyclone DDS peer (its own
process) subscribed to every state topic and sending hover commands at 50 Hz.

Prints, and judges against issue 5's targets:
  * RSS growth after the first minute (VmRSS sampled every 2 s): < 5 %;
  * recorder drops (exit summary): 0;
  * lateness p99 of the last minute within 1.5x of the first minute's. The node's /diagnostics
    window is set to one minute (`publish.diagnostics_rate_hz` = 1/60), so each recorded
    /diagnostics message carries the exact p99 of one minute of ticks;
  * the peer's delivery, the node's drift and late ticks.

Not part of the test suite (it takes the whole 10 minutes). Opens DDS participants: it re-runs
itself inside tests/isolated (a private network namespace).

    .venv/bin/python benches/soak.py [--minutes 10]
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

PEER = """
import sys, time
sys.path.insert(0, sys.argv[1])
from cyclonedds.sub import DataReader
from quadsim_dds.peer import Peer
from quadsim_commander.backend_cyclonedds import reliable_qos
from quadsim_commander import dds_types as t
from quadsim_dds.types import TFMessage_
seconds = float(sys.argv[3])
with Peer(domain_id=int(sys.argv[2])) as peer:
    readers = {n: peer.reader(n, ty, reliable_qos(depth=100)) for n, ty in [
        ("pose", t.PoseStamped_), ("twist", t.TwistStamped_), ("odom", t.Odometry_),
        ("imu", t.Imu_), ("/tf", TFMessage_)]}
    counts = {n: 0 for n in readers}
    t0 = time.monotonic()
    next_cmd = t0
    while time.monotonic() - t0 < seconds:
        for n, r in readers.items():
            counts[n] += len(r.take(N=1000))
        if time.monotonic() >= next_cmd:
            peer.send_rates([9.81, 0.0, 0.0, 0.0], reliable=False)
            next_cmd += 0.02
        time.sleep(0.002)
    print(counts, flush=True)
"""

READY = re.compile(r"INFO\s+quadsim\] node \S+ up on domain")


def rss_mb(pid: int) -> float:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    return float("nan")


def minute_diagnostics(path: Path) -> list[dict[str, str]]:
    """The node's /diagnostics of the recording, one per minute (key -> value)."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    out = []
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for _, _, _, m in reader.iter_decoded_messages(topics=["/diagnostics"]):
            out.append({kv.key: kv.value for kv in m.status[0].values})
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=10.0)
    ap.add_argument("--binary", type=Path, default=REPO / "target" / "release" / "quadsim")
    args = ap.parse_args()
    if os.environ.get("QUADSIM_DDS_ISOLATED") != "1":
        os.execvp(
            str(REPO / "tests" / "isolated"),
            [str(REPO / "tests" / "isolated"), sys.executable, *sys.argv],
        )
    seconds = args.minutes * 60
    domain = 77
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain))
    with tempfile.TemporaryDirectory(prefix="quadsim-soak-") as tmp:
        rec = Path(tmp) / "soak.mcap"
        err_path = Path(tmp) / "node.stderr"
        with open(err_path, "wb") as err:
            node = subprocess.Popen(
                [
                    str(args.binary),
                    "run",
                    "--record",
                    str(rec),
                    "--ros-args",
                    "-p",
                    f"publish.diagnostics_rate_hz:={1 / 60!r}",
                ],
                stdout=subprocess.PIPE,
                stderr=err,
                text=True,
                env=env,
            )
        while not READY.search(err_path.read_text()):
            assert node.poll() is None, err_path.read_text()
            time.sleep(0.01)
        t0 = time.monotonic()
        peer = subprocess.Popen(
            [
                sys.executable,
                "-c",
                PEER,
                str(REPO / "tests" / "python"),
                str(domain),
                str(seconds - 2),
            ],
            stdout=subprocess.PIPE,
            text=True,
            env=env,
        )
        rss: list[tuple[float, float]] = []
        while (now := time.monotonic() - t0) < seconds:
            rss.append((now, rss_mb(node.pid)))
            time.sleep(2.0)
        peer_counts = peer.communicate(timeout=60)[0].strip()
        node.send_signal(signal.SIGINT)
        summary = node.communicate(timeout=30)[0]
        assert node.returncode == 0, (summary, err_path.read_text()[-3000:])
        diags = minute_diagnostics(rec)
        size_mb = rec.stat().st_size / 1e6

    print(summary)
    print(f"peer received: {peer_counts}")
    after_first = [r for t, r in rss if t >= 60.0]
    base = after_first[0]
    growth_end = (after_first[-1] - base) / base * 100
    growth_max = (max(after_first) - base) / base * 100
    print(
        f"RSS: {rss[0][1]:.1f} MB at start, {base:.1f} MB at 60 s, {after_first[-1]:.1f} MB at "
        f"the end, max {max(after_first):.1f} MB: growth after the first minute "
        f"{growth_end:+.2f} % (end), {growth_max:+.2f} % (max)"
    )
    p99 = [float(d["lateness p99 us"]) for d in diags]
    print("lateness per minute (p50 / p99 / max us, late ticks):")
    for i, d in enumerate(diags):
        print(
            f"  minute {i + 1:2d}: {d['lateness p50 us']:>6} / {d['lateness p99 us']:>7} / "
            f"{d['lateness max us']:>8}, {d['late ticks (window)']}"
        )
    ratio = p99[-1] / p99[0]
    drops = int(re.search(r"recorder: (\d+) messages dropped", summary).group(1))
    print(f"recording: {size_mb:.1f} MB")
    print(
        f"verdicts: RSS growth {growth_max:+.2f} % (< 5 %: {'ok' if growth_max < 5 else 'FAIL'}); "
        f"recorder drops {drops} (0: {'ok' if drops == 0 else 'FAIL'}); last/first minute p99 "
        f"{p99[-1]:.1f}/{p99[0]:.1f} us = {ratio:.2f} (<= 1.5: {'ok' if ratio <= 1.5 else 'FAIL'})"
    )


if __name__ == "__main__":
    main()
