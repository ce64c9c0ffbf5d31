"""Peak memory of the log tools against recording length: flat when they stream.

Records the seed's yaw scenario held for 1 minute and for 10 minutes with `quadsim sim` (in a
temporary folder, deleted afterwards), then runs `quadsim info FILE` and `quadsim resim FILE`
on each and prints the file size, each run's peak RSS (the child's ru_maxrss, from wait4) and
the ratio 10-min / 1-min: about 1 for a tool that streams, about 10 for one that reads the
whole file. With --baseline, the same runs of another binary (e.g. one from before the
streaming reader) follow, on the same files.

    .venv/bin/python benches/log_rss.py [--bin target/release/quadsim]
        [--baseline OLD_BINARY]
"""

from __future__ import annotations

import argparse
import os
import subprocess
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
DURATIONS = (60.0, 600.0)
TOOLS = ("info", "resim")


def scenario(duration: float) -> str:
    """The seed's yaw scenario (tests/data/golden/scenario.yaml's commands), held `duration` s."""
    return f"""# The seed's yaw commands, held for {duration:.0f} s (benches/log_rss.py).
duration: {duration}
initial_state: {{position: [0, 0, 2]}}
commands:
  - {{t: 0.0, mode: mixer, u: [9.86, 0, 0, 0]}}
  - {{t: 1.0, mode: mixer, u: [9.86, 0, 0, 10]}}
  - {{t: 2.0, mode: mixer, u: [9.86, 0, 0, 0]}}
  - {{t: 2.2, mode: rates, u: [10.2, 0.5, -0.3, 1.0]}}
"""


def peak_rss_kib(cmd: list[str]) -> tuple[int, int]:
    """(exit status, peak resident set [KiB]) of `cmd` run alone as a child."""
    p = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    _, status, usage = os.wait4(p.pid, 0)
    p.returncode = os.waitstatus_to_exitcode(status)
    if p.stderr is not None:
        p.stderr.close()
    return p.returncode, usage.ru_maxrss


def record(binary: Path, d: Path, duration: float) -> Path:
    yaml = d / f"yaw_{duration:.0f}s.yaml"
    yaml.write_text(scenario(duration))
    out = d / f"yaw_{duration:.0f}s.mcap"
    subprocess.run(
        [str(binary), "sim", "--scenario", str(yaml), "--out", str(out)],
        check=True,
        stdout=subprocess.DEVNULL,
    )
    return out


def measure(label: str, binary: Path, files: list[Path]) -> None:
    print(f"{label}: {binary}")
    for tool in TOOLS:
        peaks = []
        for f in files:
            rc, kib = peak_rss_kib([str(binary), tool, str(f)])
            peaks.append(kib)
            note = "" if rc == 0 else f"  (exit {rc})"
            print(f"  {tool:5} {f.name:14} peak RSS {kib / 1024:8.1f} MiB{note}")
        print(f"  {tool:5} ratio 10-min / 1-min: {peaks[-1] / peaks[0]:.2f}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--bin", type=Path, default=REPO / "target" / "release" / "quadsim")
    ap.add_argument("--baseline", type=Path, default=None, help="another binary to compare")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp)
        files = [record(args.bin, d, t) for t in DURATIONS]
        for f in files:
            print(f"recording {f.name}: {f.stat().st_size / 2**20:.1f} MiB")
        measure("streaming", args.bin, files)
        if args.baseline is not None:
            measure("baseline", args.baseline, files)


if __name__ == "__main__":
    main()
