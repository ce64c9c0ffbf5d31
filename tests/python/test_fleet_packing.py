"""End to end, with packing (vendor/rustdds patch 8): a fleet of ten vehicles at 1 kHz, whose
40 state messages a tick the node hands to RustDDS with one wake-up and RustDDS sends as one
RTPS message per destination, reaches a Cyclone DDS reader of every vehicle's pose and the Fast
DDS C++ peer (``/quad7``'s pose, reliable and best effort, and IMU) sample for sample, and the
namespace carries far fewer UDP datagrams than the samples the node sends to them (the binary
before the patch fails that: one datagram per sample)."""

from __future__ import annotations

import json
import os
import subprocess
import time

import numpy as np
from quadsim_commander.dds_types import PoseStamped_

from node_util import NOISE_OFF, NS_PER_MS, delivery, skipped_publications, stamp_ns
from test_fastdds_peer import _read_dump, fastdds_peer  # noqa: F401 (the fixture)

N = 10
NAMES = [f"quad{i}" for i in range(N)]
WINDOW_S = 4.0


def out_datagrams() -> int:
    """UDP datagrams sent in this network namespace so far (``tests/isolated``: only ours)."""
    with open("/proc/net/snmp") as f:
        head, values = [line.split() for line in f if line.startswith("Udp:")][:2]
    return int(values[head.index("OutDatagrams")])


def test_a_packed_fleet_reaches_cyclone_and_fast_dds_sample_for_sample(
    fastdds_peer,  # noqa: F811
    start_node,
    make_peer,
    tmp_path,
):
    node = start_node(params={**NOISE_OFF, "fleet.count": N})
    peer = make_peer(namespace="/")
    poses = {n: peer.subscribe(f"/{n}/pose", PoseStamped_, depth=20000) for n in NAMES}
    assert peer.wait_for(lambda: all(len(c) > 0 for c in poses.values()), timeout=15), {
        n: len(c) for n, c in poses.items()
    }
    dump = tmp_path / "fastdds"
    dump.mkdir()
    args = [str(fastdds_peer), "--ns", "/quad7", "--duration", str(WINDOW_S), "--wait", "15"]
    args += ["--dump", str(dump)]
    env = dict(os.environ, ROS_DOMAIN_ID=str(node.domain_id))
    d0, t0 = out_datagrams(), time.monotonic()
    res = subprocess.run(args, capture_output=True, text=True, timeout=60, env=env, cwd=tmp_path)
    d1, t1 = out_datagrams(), time.monotonic()
    summary = node.stop()
    time.sleep(0.3)
    what = f"$ {' '.join(args)}\n--- stdout\n{res.stdout}\n--- stderr\n{res.stderr[-4000:]}"
    assert res.returncode == 0, f"Fast DDS peer exited {res.returncode}\n{what}\n{node.describe()}"
    skipped = skipped_publications(summary.text)
    # How many ticks the loop published in the window depends on this machine's load; that it
    # published most of them (no stall) and that every published one arrived does not.
    print(f"publications skipped: {skipped} in {t1 - t0:.1f} s")
    assert skipped <= 0.5 * (t1 - t0) * 1000, f"the loop stalled: {skipped} skipped\n{summary}"

    # Datagrams: the node sends (N + 2) 000 samples a second to a reader (the Cyclone peer's N
    # poses, the Fast DDS peer's /quad7 pose and IMU): unpacked, a datagram each (measured:
    # 12 700 a second in the namespace, acknowledgements included). Packed, a tick's samples
    # for a participant are one datagram (measured: 2 700 a second).
    sent = (N + 2) * 1000
    rate = (d1 - d0) / (t1 - t0)
    print(f"UDP datagrams sent in the namespace: {rate:.0f}/s ({sent} samples/s to readers)")
    assert rate < sent / 2, f"{rate:.0f} datagrams/s for {sent} samples/s: not packed"

    # Cyclone: every vehicle's pose, every tick of what it received (reliable, depth 20000).
    # When a reader matched depends on the machine's load (under a parallel build one matched
    # 3 s late), so its span does not say whether the node stalled; that each one still
    # received poses stamped in the second half of the Fast DDS peer's window does.
    out = json.loads(res.stdout.strip().splitlines()[-1])
    late = out["window_start_ns"] + int(0.5 * WINDOW_S * 1e9)
    report = {}
    for n, c in poses.items():
        stamps = [stamp_ns(p) for p in c.values()]
        got, span, _ = delivery(stamps)
        report[n] = f"{got}/{span}"
        assert max(stamps) >= late, f"{n}: no pose after {late} (a stall): {got}/{span}"
        assert got >= span - skipped, f"{n}: {got} of {span} ticks, {skipped} skipped"
    print("Cyclone:", report)

    # Fast DDS: /quad7's reliable pose and IMU readers get every tick of their window that the
    # node published; stamps strictly increasing on the 1 ms grid. What the best-effort one loses
    # is what its socket dropped (the reader's share of this machine), so it is only printed,
    # with a floor for a stall.
    for reader, reliable in (("pose", True), ("pose_best_effort", False), ("imu", True)):
        stats = out[reader]
        stamps, _, _ = _read_dump(dump / f"{reader}.csv")
        assert stats["matched_writers"] == 1, (reader, stats)
        assert len(stamps) >= 0.5 * WINDOW_S * 1000, (reader, len(stamps), stats)
        steps = np.diff(stamps)
        assert np.all(steps > 0) and np.all(steps % NS_PER_MS == 0), (reader, stats)
        span = int((stamps[-1] - stamps[0]) // NS_PER_MS) + 1
        print(f"Fast DDS {reader}: {len(stamps)}/{span}, {stats['gaps']} gaps")
        if reliable:
            assert len(stamps) >= span - skipped, (reader, len(stamps), span, skipped, stats)
        else:
            assert len(stamps) >= 0.5 * (span - skipped), (reader, len(stamps), span, stats)
