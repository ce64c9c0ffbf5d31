"""End to end: the session recording of ``quadsim run`` after SIGINT is a finalized,
rosbag2-shaped MCAP; after SIGKILL it loses at most ~250 ms and ``quadsim salvage`` turns it into
a finalized one."""

from __future__ import annotations

import re
import signal
import subprocess
import time

from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore

from node_util import NOISE_OFF, read_recording, stamp_ns

TOPICS = {
    "/tf",
    "/diagnostics",
    "/quad/pose",
    "/quad/twist",
    "/quad/odom",
    "/quad/imu",
    "/quad/cmd",
}


def _rosbags_counts(path) -> dict[str, int]:
    counts: dict[str, int] = {}
    with AnyReader([path], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        for conn, _, raw in reader.messages():
            reader.deserialize(raw, conn.msgtype)
            counts[conn.topic] = counts.get(conn.topic, 0) + 1
    return counts


def _fly(peer, seconds: float) -> None:
    """Hover commands at ~100 Hz (so /quad/cmd has messages)."""
    t0, n = time.monotonic(), 0
    while time.monotonic() - t0 < seconds:
        peer.send_rates([9.81, 0.0, 0.0, 0.0])
        n += 1
        time.sleep(max(0.0, t0 + n * 0.01 - time.monotonic()))


def test_node_recording_after_sigint_is_finalized(start_node, make_peer):
    node = start_node(params=NOISE_OFF)
    peer = make_peer()
    poses = peer.state("pose")
    assert peer.wait_command_matched()
    _fly(peer, 1.3)  # > 1 s: at least one /diagnostics
    summary = node.stop(signal.SIGINT, timeout=2.0)
    print(f"SIGINT -> exit 0 in {node.exit_seconds:.3f} s")
    last_received = stamp_ns(poses.latest())

    rec = read_recording(node.record)
    s = rec.summary
    assert s is not None and s.statistics is not None, "no summary/statistics: not finalized"
    assert s.chunk_indexes, "no chunk indexes"
    by_channel = {
        s.channels[cid].topic: n for cid, n in s.statistics.channel_message_counts.items()
    }
    assert set(by_channel) >= TOPICS, sorted(by_channel)
    assert all(by_channel[t] > 0 for t in TOPICS), by_channel
    assert s.statistics.message_count == rec.count() == summary.recorded, summary.text
    assert {t: len(v) for t, v in rec.messages.items()} == {
        t: n for t, n in by_channel.items() if n
    }
    # The summary names every recorded channel, with 0 for one that got nothing (here
    # /parameter_events); the MCAP's statistics count only channels with messages.
    assert {t: n for t, n in summary.per_topic.items() if n} == by_channel, summary.text
    assert set(summary.per_topic) >= set(by_channel) | {"/parameter_events"}, summary.text
    assert {"config", "period_ns", "seed", "stamp_offset_ns", "node", "clock"} <= set(
        rec.metadata["quadsim"]
    )
    assert (rec.metadata["quadsim"]["node"], rec.metadata["quadsim"]["clock"]) == (
        "/quad/quadsim",
        "realtime",
    )
    assert {"ticks", "commands_accepted", "failsafe_changes", "lateness_p99_ns"} <= set(rec.stats)
    assert rec.stats["ticks"] == str(summary.ticks)
    # Ticks 0..N, every one, and the last one the peer saw is in the file.
    pose_ticks = [rec.tick_of(t) for t, _ in rec.topic("/quad/pose")]
    assert pose_ticks == list(range(summary.ticks + 1)), "recorded pose ticks are not 0..N"
    assert stamp_ns(rec.topic("/quad/pose")[-1][1]) >= last_received
    # rosbags reads the lone file (custom quadsim_msgs/Command from the file's schema).
    assert _rosbags_counts(node.record) == {t: n for t, n in by_channel.items() if n}


def test_node_recording_after_sigkill_loses_little_and_salvages(start_node, make_peer, quadsim_bin):
    node = start_node(params=NOISE_OFF)
    peer = make_peer()
    poses = peer.state("pose")
    assert peer.wait_command_matched()
    _fly(peer, 2.0)
    last_received = stamp_ns(poses.latest())
    node.send_signal(signal.SIGKILL)
    node.proc.wait(5)
    assert node.proc.returncode == -signal.SIGKILL

    killed = read_recording(node.record, finalized=False)
    last_killed = stamp_ns(killed.topic("/quad/pose")[-1][1])
    lost_ms = (last_received - last_killed) / 1e6
    print(
        f"SIGKILL: last pose received {last_received}, last in the killed file {last_killed} "
        f"({lost_ms:.1f} ms lost), {killed.count()} messages readable ({killed.truncated})"
    )
    assert lost_ms <= 250, f"the killed file lost {lost_ms:.1f} ms of poses"

    out = node.record.with_name("salvaged.mcap")
    res = subprocess.run(
        [str(quadsim_bin), "salvage", str(node.record), str(out)],
        check=False,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert res.returncode == 0, (
        f"quadsim salvage exited {res.returncode}\n{res.stdout}\n{res.stderr}"
    )
    m = re.search(r"salvaged (\d+) messages", res.stdout)
    assert m, f"no 'salvaged N messages' in:\n{res.stdout}"
    rec = read_recording(out)
    assert rec.summary is not None and rec.summary.statistics is not None, (
        "salvaged file not finalized"
    )
    n = int(m.group(1))
    assert n == rec.summary.statistics.message_count == rec.count() >= killed.count(), (
        n,
        rec.count(),
        killed.count(),
    )
    last_salvaged = stamp_ns(rec.topic("/quad/pose")[-1][1])
    print(
        f"salvage: {n} messages (the killed file streams {killed.count()}), last pose "
        f"{(last_received - last_salvaged) / 1e6:.1f} ms before the last one received"
    )
    assert (last_received - last_salvaged) / 1e6 <= 250, (last_received, last_salvaged)
    assert "quadsim" in rec.metadata, sorted(rec.metadata)
    counts = _rosbags_counts(out)
    assert counts == {t: len(v) for t, v in rec.messages.items()}, counts
