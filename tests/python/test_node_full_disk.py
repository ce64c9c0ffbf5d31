"""Recording under adversity: the disk fills up mid-run (the recording goes to a 768 KiB tmpfs
mounted by the test inside its private mount namespace). The loop keeps its 1 kHz, the error
("No space left on device") is reported on /diagnostics and stdout as it happens, what was
written stays readable (``quadsim info``; ``quadsim salvage`` then rosbags), and the node exits
non-zero."""

from __future__ import annotations

import signal
import subprocess
import time
from pathlib import Path

import pytest
from quadsim_commander.dds_types import DiagnosticArray_, PoseStamped_

from conftest import require_isolated_dds
from node_util import diag_values, read_recording, stamp_ns
from quadsim_dds.launch import NodeProcess

DISK_BYTES = 768 * 1024
FULL = "No space left on device"


@pytest.fixture
def small_disk(tmp_path: Path):
    """A 768 KiB tmpfs at ``tmp_path/disk`` (this test runs in tests/isolated's own mount
    namespace, so the mount is private to it); unmounted at teardown."""
    require_isolated_dds()
    d = tmp_path / "disk"
    d.mkdir()
    r = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", f"size={DISK_BYTES}", "tmpfs", str(d)],
        capture_output=True,
        text=True,
    )
    if r.returncode != 0:
        pytest.fail(f"cannot mount a small tmpfs for the full-disk test: {r.stderr}", pytrace=False)
    yield d
    subprocess.run(["umount", "-l", str(d)], check=False)


def test_node_full_disk_keeps_the_loop_running_reports_and_exits_non_zero(
    quadsim_bin, dds_domain, tmp_path, small_disk, make_peer
):
    record = small_disk / "session.mcap"
    node = NodeProcess(quadsim_bin, dds_domain, tmp_path, record=record, name="fulldisk")
    peer = make_peer()
    poses = peer.subscribe("pose", PoseStamped_)
    diags = peer.subscribe("/diagnostics", DiagnosticArray_)
    t_start = time.monotonic()
    try:
        node.start()
        # ~250 KB/s of noisy state fills 768 KiB in a few seconds.
        assert peer.wait_for(lambda: FULL in node.stdout(), 20), (
            f"the recorder never reported a full disk\n{node.describe()}"
        )
        failed_at = time.monotonic()
        line = next(ln for ln in node.stdout().splitlines() if FULL in ln)
        assert line.startswith("quadsim: error: the recorder failed"), line

        # /diagnostics says so, with the cause, while the loop goes on.
        def diag_failed() -> bool:
            d = diags.latest()
            return d is not None and diag_values(d)["recorder failed"] == "true"

        assert peer.wait_for(diag_failed, 3), diag_values(diags.latest())
        d = diags.latest()
        assert d.status[0].level == 2, d.status[0]
        assert FULL in diag_values(d)["recorder error"], diag_values(d)

        # The loop keeps its rate after the failure: 1.5 s of poses, none missing.
        poses.clear()
        time.sleep(1.5)
        stamps = sorted(stamp_ns(p) for p in poses.values())
        span = (stamps[-1] - stamps[0]) // 1_000_000 + 1
        rate = len(stamps) / 1.5
        print(
            f"recorder failed {failed_at - t_start:.2f} s into the run; "
            f"afterwards {len(stamps)}/{span} ticks in 1.5 s ({rate:.0f}/s)"
        )
        assert 900 <= rate <= 1100, rate
        assert len(stamps) >= span - 2, (len(stamps), span)  # best effort over loopback

        node.send_signal(signal.SIGINT)
        rc = node.proc.wait(5)
    finally:
        node.kill()
    assert rc != 0, f"a failed recording must exit non-zero\n{node.describe()}"
    assert f"recording {record} failed" in node.stderr() and FULL in node.stderr(), node.stderr()
    ticks = int(node.stdout().split(" ticks")[0].rsplit(" ", 1)[-1])
    assert ticks > 3000, node.stdout()

    # What was written is readable: info reads it, salvage turns it into a file rosbags opens.
    info = subprocess.run([quadsim_bin, "info", record], capture_output=True, text=True, timeout=30)
    assert info.returncode == 0, info.stderr
    print(info.stdout.splitlines()[:8])
    fixed = tmp_path / "salvaged.mcap"
    s = subprocess.run(
        [quadsim_bin, "salvage", record, fixed], capture_output=True, text=True, timeout=60
    )
    assert s.returncode == 0, s.stderr
    rec = read_recording(fixed)
    pose_ticks = [rec.tick_of(t) for t, _ in rec.topic("/quad/pose")]
    assert len(pose_ticks) > 500 and pose_ticks == list(range(len(pose_ticks))), pose_ticks[:5]

    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    with AnyReader([fixed], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as r:
        n = sum(1 for c, _, _ in r.messages() if c.topic == "/quad/pose")
    assert n == len(pose_ticks)
    print(f"salvaged {len(pose_ticks)} poses ({len(pose_ticks) / 1000:.2f} s) of {ticks} ticks")
