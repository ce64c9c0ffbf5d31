"""The Cyclone DDS fleet reader (``tests/cyclone/fleet_reader.c``) against a node flying three
vehicles: it sees every vehicle's pose, twist, odom and imu, in order, and what it counted agrees
with the node's own recording and publication count, as the Fast DDS peer's fleet mode does in
``test_fastdds_peer.py``. The rates are printed, never asserted (they depend on the load).

The binary: ``$QUADSIM_CYCLONE_READER``, else what ``tests/cyclone/build`` builds (fast when up
to date; it cannot install packages inside ``tests/isolated``, so ``tests/run`` builds it
first). The test skips, saying so loudly, only when the reader is not built; a build that fails
otherwise fails it.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
from pathlib import Path

import pytest

from node_util import NOISE_OFF, NS_PER_MS, read_recording, stamp_ns

REPO = Path(__file__).resolve().parents[2]
BUILD_SCRIPT = REPO / "tests" / "cyclone" / "build"
READER_ENV = "QUADSIM_CYCLONE_READER"
BUILD_DIR = Path(os.environ.get("QUADSIM_CYCLONE_BUILD", REPO / "target" / "cyclone-reader"))

FLEET_N = 3
FLEET_WINDOW_S = 3.0


@pytest.fixture(scope="session")
def cyclone_reader() -> Path:
    """The Cyclone DDS fleet reader; skips when it is not built, fails when it does not build."""
    env = os.environ.get(READER_ENV)
    if env:
        path = Path(env)
        if not (path.is_file() and os.access(path, os.X_OK)):
            pytest.fail(f"${READER_ENV}={env} is not an executable file", pytrace=False)
        return path
    try:
        res = subprocess.run(
            [str(BUILD_SCRIPT)], capture_output=True, text=True, timeout=600, cwd=REPO
        )
    except (OSError, subprocess.TimeoutExpired) as e:
        pytest.fail(f"could not run {BUILD_SCRIPT}: {e}", pytrace=False)
    lines = res.stdout.strip().splitlines()
    if res.returncode != 0 or not lines:
        why = (
            f"{BUILD_SCRIPT} exited {res.returncode}\n--- stdout\n{res.stdout}\n"
            f"--- stderr\n{res.stderr[-6000:]}"
        )
        if not (BUILD_DIR / "fleet_reader").exists() and "missing Debian packages" in res.stderr:
            pytest.skip(
                "THE CYCLONE DDS FLEET READER IS NOT BUILT: run tests/cyclone/build outside "
                f"tests/isolated first (it installs cyclonedds-dev and cyclonedds-tools), or set "
                f"${READER_ENV}. {why}"
            )
        pytest.fail(f"the Cyclone DDS fleet reader did not build: {why}", pytrace=False)
    path = Path(lines[-1])
    if not (path.is_file() and os.access(path, os.X_OK)):
        pytest.fail(f"{BUILD_SCRIPT} printed {path}, which is not an executable", pytrace=False)
    return path


def test_cyclone_reader_sees_every_vehicles_state(cyclone_reader, start_node):
    node = start_node(params={**NOISE_OFF, "fleet.count": FLEET_N})
    args = [str(cyclone_reader), "--fleet", str(FLEET_N), "--duration", str(FLEET_WINDOW_S)]
    args += ["--wait", "15"]
    env = dict(os.environ, ROS_DOMAIN_ID=str(node.domain_id))
    res = subprocess.run(args, capture_output=True, text=True, timeout=60, env=env)
    summary = node.stop()
    what = f"$ {' '.join(args)}\n--- stdout\n{res.stdout}\n--- stderr\n{res.stderr[-4000:]}"
    assert res.returncode == 0, f"Cyclone reader exited {res.returncode}\n{what}\n{node.describe()}"
    assert "window starts" in res.stderr, what
    out = json.loads(res.stdout.strip().splitlines()[-1])
    want = [f"/quad{v}/{t}" for v in range(FLEET_N) for t in ("pose", "twist", "odom", "imu")]
    assert out["peer"] == "cyclonedds" and out["reliable"] is True, out
    assert out["mode"] == "fleet" and out["fleet"] == FLEET_N, out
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
        f"fleet of {FLEET_N} to Cyclone DDS: {out['samples_per_s']:.0f} samples/s in "
        f"{out['window_s']:.2f} s ({out['per_topic_per_s']:.0f}/s per topic), discovery "
        f"{out['discovery_s']:.2f} s, reader CPU {out['cpu_pct']:.1f} %"
    )
    for topic, (hz, share) in rates.items():
        print(f"  {topic}: {hz:.0f}/s, {share:.1%} of the ticks the node recorded")
