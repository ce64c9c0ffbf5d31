"""`quadsim resim` of a real-time session: 2000+ commands (some rejected), a reset, a noisy IMU
from the seeded RNG: the re-simulation is bit-identical; a recording altered on purpose is
caught at the altered tick, on the altered field."""

from __future__ import annotations

import math
import struct
import subprocess
import time
from pathlib import Path

from mcap.reader import make_reader
from mcap.writer import Writer


def resim(quadsim_bin: Path, path: Path) -> subprocess.CompletedProcess:
    return subprocess.run([str(quadsim_bin), "resim", str(path)], capture_output=True, text=True)


def copy_with_one_pose_changed(src: Path, dst: Path, nth_pose: int) -> int:
    """Copies `src` record by record, adding 1e-6 to pose.position.z of its `nth_pose`-th pose
    (CDR: 4-byte header, stamp 8, frame_id "world" 4+6 and 2 padding, x y z). Returns its
    log_time."""
    changed = None
    with open(src, "rb") as f, open(dst, "wb") as out:
        r = make_reader(f)
        w = Writer(out)
        h = r.get_header()
        w.start(profile=h.profile, library=h.library)
        schema_ids, channel_ids, n = {}, {}, 0
        for m in r.iter_metadata():
            w.add_metadata(m.name, m.metadata)
        for schema, channel, msg in r.iter_messages(log_time_order=False):
            if schema.id not in schema_ids:
                schema_ids[schema.id] = w.register_schema(schema.name, schema.encoding, schema.data)
            if channel.id not in channel_ids:
                channel_ids[channel.id] = w.register_channel(
                    channel.topic, channel.message_encoding, schema_ids[schema.id], channel.metadata
                )
            data = msg.data
            if channel.topic == "/quad/pose":
                if n == nth_pose:
                    z = struct.unpack_from("<d", data, 4 + 24 + 16)[0]
                    data = data[:44] + struct.pack("<d", z + 1e-6) + data[52:]
                    changed = msg.log_time
                n += 1
            w.add_message(channel_ids[channel.id], msg.log_time, data, msg.publish_time)
        w.finish()
    assert changed is not None
    return changed


def test_node_resim_of_a_realtime_session_is_bit_identical(start_node, make_peer, quadsim_bin, tmp_path):
    node = start_node(params={"initial_state.position": [0.0, 0.0, 2.0], "command.initial": "hover"})
    peer = make_peer()
    assert peer.wait_command_matched()
    sent = 0
    t0 = time.monotonic()
    while sent < 2100:
        k = sent
        u = [9.81 + 0.5 * math.sin(k / 50), 0.3 * math.sin(k / 70), 0.2 * math.cos(k / 90), 0.4]
        if k % 300 == 150:
            u[1] = float("nan")  # rejected, recorded, re-validated identically
        peer.send_rates(u, reliable=(k % 2 == 0))
        sent += 1
        if k == 1000:
            assert peer.call_reset(timeout=5).success
        time.sleep(0.002)
    assert time.monotonic() - t0 > 4.0
    summary = node.stop()
    assert summary.accepted + summary.rejected >= 2000, summary.text
    assert summary.rejected >= 6 and summary.resets == 1, summary.text

    r = resim(quadsim_bin, node.record)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "bit-identical" in r.stdout, r.stdout

    altered = tmp_path / "altered.mcap"
    nth = 3000
    log_time = copy_with_one_pose_changed(node.record, altered, nth)
    r = resim(quadsim_bin, altered)
    assert r.returncode != 0, r.stdout
    assert f"DIVERGED at tick {nth} on /quad/pose field pose.position[2]" in r.stdout, (r.stdout, log_time)
