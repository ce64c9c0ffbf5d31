"""`quadsim sim` against the seed's numpy loop on the same 60 s scenario, side by side.

Runs each several times in one invocation and prints medians, real-time factors and their
ratio. quadsim is timed as a whole process (start-up, full recording to MCAP, finalize); the
numpy loop in-process (interpreter start excluded, in its favour).

    .venv/bin/python benches/sim_vs_numpy.py [--runs N] [--bin target/release/quadsim]
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tests" / "python"))
import seed_reference

DURATION = 60.0
SCENARIO = f"""# The seed's yaw run, held for {DURATION:.0f} s.
duration: {DURATION}
initial_state: {{position: [0, 0, 2]}}
commands:
""" + "".join(
    f"  - {{t: {t}, mode: mixer, u: [{', '.join(str(x) for x in u)}]}}\n"
    for t, u in seed_reference.YAW_COMMANDS
)


def time_quadsim(binary: Path, scenario: Path, out: Path, config: str | None) -> float:
    cmd = [str(binary), "sim", "--scenario", str(scenario), "--out", str(out)]
    if config:
        cmd += ["--config", config]
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
    return time.perf_counter() - t0


def time_numpy() -> float:
    t0 = time.perf_counter()
    seed_reference.simulate(seed_reference.YAW_COMMANDS, duration=DURATION)
    return time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=7, help="quadsim runs per config (default 7)")
    ap.add_argument("--numpy-runs", type=int, default=3, help="numpy runs (default 3)")
    ap.add_argument("--bin", type=Path, default=REPO / "target" / "release" / "quadsim")
    args = ap.parse_args()

    steps = int(DURATION * 1000)
    with tempfile.TemporaryDirectory() as d:
        scenario = Path(d) / "seed_yaw_60s.yaml"
        scenario.write_text(SCENARIO)
        out = Path(d) / "run.mcap"
        rows = []
        for label, config in [
            ("default config (RK4, extras, noisy IMU)", None),
            ("config/seed.yaml (Euler)", str(REPO / "config" / "seed.yaml")),
        ]:
            ts = [time_quadsim(args.bin, scenario, out, config) for _ in range(args.runs)]
            rows.append((f"quadsim sim, {label}", ts, out.stat().st_size))
        nts = [time_numpy() for _ in range(args.numpy_runs)]

    numpy_med = statistics.median(nts)
    print(f"scenario: {DURATION:.0f} s at 1 kHz ({steps} steps); medians of the runs (min..max)")
    print(f"{'what':48} {'median s':>9} {'steps/s':>11} {'x real time':>11} {'vs numpy':>9}")
    for label, ts, size in rows:
        med = statistics.median(ts)
        print(
            f"{label:48} {med:9.3f} {steps / med:11.0f} {DURATION / med:11.0f} "
            f"{numpy_med / med:8.1f}x   ({min(ts):.3f}..{max(ts):.3f} s, MCAP {size / 1e6:.1f} MB)"
        )
    print(
        f"{'seed numpy loop (Euler, no recording)':48} {numpy_med:9.3f} {steps / numpy_med:11.0f} "
        f"{DURATION / numpy_med:11.1f} {1.0:8.1f}x   ({min(nts):.3f}..{max(nts):.3f} s)"
    )


if __name__ == "__main__":
    main()
