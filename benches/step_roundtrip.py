"""Lockstep round trips from Python, both commander backends side by side in one run.

A `quadsim run` in lockstep (no recording); for each backend (cyclonedds, then rclpy on Fast DDS,
then cyclonedds again, ...), a Commander connects and calls `step(1)` back to back (each call
returns once the reply and the tick's pose, twist, odom and imu have arrived), then `step(10)`.
Prints per round and backend: step(1) calls per second and step(10) ticks per second, then the
medians and the rclpy / cyclonedds ratio. Target (issue 12): ≥ 1000 round trips/s.

Opens DDS participants: it re-runs itself inside tests/isolated (a private network namespace).

    .venv/bin/python benches/step_roundtrip.py [--calls 2000] [--rounds 3]
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tests" / "python"))  # quadsim_dds.launch: the node process


def rate(c, ticks: int, calls: int) -> float:
    """Calls of step(ticks) per second, after a warm-up."""
    for _ in range(50):
        c.step(ticks)
    t0 = time.perf_counter()
    for _ in range(calls):
        c.step(ticks)
    return calls / (time.perf_counter() - t0)


def main() -> None:
    if os.environ.get("QUADSIM_DDS_ISOLATED") != "1":
        iso = str(REPO / "tests" / "isolated")
        os.execv(iso, [iso, sys.executable, *sys.argv])
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--calls", type=int, default=2000, help="step(1) calls per measurement")
    ap.add_argument("--rounds", type=int, default=3)
    default_bin = os.environ.get("QUADSIM_BIN") or REPO / "target" / "release" / "quadsim"
    ap.add_argument("--bin", type=Path, default=Path(default_bin))
    args = ap.parse_args()

    from quadsim_commander import Commander
    from quadsim_dds.launch import NodeProcess

    domain = 42
    os.environ["ROS_DOMAIN_ID"] = str(domain)
    with tempfile.TemporaryDirectory() as tmp:
        node = NodeProcess(args.bin, domain, Path(tmp), params={"clock": "lockstep"}).start()
        results: dict[str, list[tuple[float, float]]] = {"cyclonedds": [], "rclpy": []}
        try:
            for r in range(args.rounds):
                for backend, got in results.items():
                    with Commander.connect("/quad", domain=domain, backend=backend) as c:
                        one = rate(c, 1, args.calls)
                        ten = rate(c, 10, args.calls // 10) * 10
                    got.append((one, ten))
                    print(
                        f"round {r + 1} {backend:10s}: step(1) {one:7.0f} calls/s, "
                        f"step(10) {ten:7.0f} ticks/s",
                        flush=True,
                    )
        finally:
            print(node.stop().text)
    med = {
        b: (statistics.median(x[0] for x in v), statistics.median(x[1] for x in v))
        for b, v in results.items()
    }
    for b, (one, ten) in med.items():
        verdict = "meets" if one >= 1000 else "misses"
        print(
            f"median {b:10s}: step(1) {one:7.0f} calls/s ({verdict} >= 1000), "
            f"step(10) {ten:7.0f} ticks/s"
        )
    print(
        f"rclpy / cyclonedds: step(1) {med['rclpy'][0] / med['cyclonedds'][0]:.2f}x, "
        f"step(10) {med['rclpy'][1] / med['cyclonedds'][1]:.2f}x"
    )


if __name__ == "__main__":
    main()
