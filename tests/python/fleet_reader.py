"""A fleet reader's run against the node (the Fast DDS C++ peer's ``--fleet`` mode and the
Cyclone DDS C reader print the same JSON): what both tests assert of it. Every vehicle's pose,
twist, odom and imu is seen, in order, and what the reader counted agrees with the node's own
recording and publication count. The rates are printed, never asserted (they depend on load).
"""

from __future__ import annotations

import json
import os
import re
import subprocess
from pathlib import Path

import pytest

from node_util import NOISE_OFF, NS_PER_MS, read_recording, stamp_ns

STATE = ("pose", "twist", "odom", "imu")


def run_fleet_reader(reader: Path, start_node, n: int, window_s: float, label: str) -> dict:
    """Runs ``reader --fleet n`` for ``window_s`` against a node flying ``n`` vehicles, checks
    its output against the node's recording and summary, prints the rates and returns the
    output (its last JSON line)."""
    node = start_node(params={**NOISE_OFF, "fleet.count": n})
    args = [str(reader), "--fleet", str(n), "--duration", str(window_s), "--wait", "15"]
    env = dict(os.environ, ROS_DOMAIN_ID=str(node.domain_id))
    res = subprocess.run(args, capture_output=True, text=True, timeout=60, env=env)
    summary = node.stop()
    what = f"$ {' '.join(args)}\n--- stdout\n{res.stdout}\n--- stderr\n{res.stderr[-4000:]}"
    assert res.returncode == 0, f"{label} exited {res.returncode}\n{what}\n{node.describe()}"
    assert "window starts" in res.stderr, what
    out = json.loads(res.stdout.strip().splitlines()[-1])
    want = [f"/quad{v}/{t}" for v in range(n) for t in STATE]
    assert out["mode"] == "fleet" and out["fleet"] == n, out
    assert list(out["topics"]) == want, list(out["topics"])
    assert out["readers"] == out["readers_with_samples"] == len(want), out
    counts = {k: v["count"] for k, v in out["topics"].items()}
    assert out["total"] == sum(counts.values()), out
    assert out["non_increasing"] == 0, out
    assert "error" not in out, out

    rec = read_recording(node.record)
    published = re.search(r"DDS: (\d+) published", summary.text)
    assert published, summary.text
    taken = sum(v["taken"] for v in out["topics"].values())
    # Everything the reader took was published by the node (its total also counts node topics).
    assert taken <= int(published.group(1)), (taken, published.group(1))
    rates = {}
    for topic, st in out["topics"].items():
        assert st["matched_writers"] == 1, (topic, st)
        assert st["count"] > 0, (topic, st)
        # Reliable, volatile, keep-last, one writer: in order, never a stamp twice.
        assert st["non_increasing"] == 0, (topic, st)
        # At most one sample per tick the node recorded (it records every tick) between the
        # window's first and last stamps, and never more than the ticks spanned.
        first, last = st["first_stamp_ns"], st["last_stamp_ns"]
        recorded = sum(1 for _, m in rec.topic(topic) if first <= stamp_ns(m) <= last)
        span = (last - first) // NS_PER_MS + 1
        assert st["count"] <= recorded <= span, (topic, st, recorded, span)
        assert st["taken"] >= st["count"], (topic, st)
        rates[topic] = (st["count"] / out["window_s"], st["count"] / recorded)
    print(
        f"fleet of {n} to {label}: {out['samples_per_s']:.0f} samples/s in "
        f"{out['window_s']:.2f} s ({out['per_topic_per_s']:.0f}/s per topic), discovery "
        f"{out['discovery_s']:.2f} s, reader CPU {out['cpu_pct']:.1f} %"
    )
    for topic, (hz, share) in rates.items():
        print(f"  {topic}: {hz:.0f}/s, {share:.1%} of the ticks the node recorded")
    return out


def built_binary(build_script: Path, env_var: str, what: str, packages: str) -> Path:
    """The binary ``$env_var`` names, else the one ``build_script`` builds (it prints its path on
    its last line; fast when up to date). Fails, never skips, when it is missing or does not
    build: ``tests/run`` builds it outside ``tests/isolated``, where ``packages`` can be
    installed."""
    env = os.environ.get(env_var)
    if env:
        path = Path(env)
        if not (path.is_file() and os.access(path, os.X_OK)):
            pytest.fail(f"${env_var}={env} is not an executable file", pytrace=False)
        return path
    try:
        res = subprocess.run(
            [str(build_script)],
            capture_output=True,
            text=True,
            timeout=600,
            cwd=build_script.parents[2],
        )
    except (OSError, subprocess.TimeoutExpired) as e:
        pytest.fail(f"could not run {build_script}: {e}", pytrace=False)
    lines = res.stdout.strip().splitlines()
    if res.returncode != 0 or not lines:
        pytest.fail(
            f"{what} did not build: {build_script} exited {res.returncode} (run it outside "
            f"tests/isolated first: it installs {packages}, or set ${env_var})\n--- stdout\n"
            f"{res.stdout}\n--- stderr\n{res.stderr[-6000:]}",
            pytrace=False,
        )
    path = Path(lines[-1])
    if not (path.is_file() and os.access(path, os.X_OK)):
        pytest.fail(f"{build_script} printed {path}, which is not an executable", pytrace=False)
    return path
