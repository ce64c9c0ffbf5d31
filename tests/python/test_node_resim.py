"""`quadsim resim` of a real-time session: 2000+ commands (some rejected), a reset, a noisy IMU
from the seeded RNG: the re-simulation is bit-identical; a recording altered on purpose is
caught at the altered tick, on the altered field. And of a lockstep session: the re-simulation
flies the recorded commands, so one changed command makes it diverge at the first state that
command drives."""

from __future__ import annotations

import math
import struct
import subprocess
import time
from collections.abc import Callable
from pathlib import Path

from mcap.reader import make_reader
from mcap.writer import Writer

from node_util import read_recording


def resim(quadsim_bin: Path, path: Path) -> subprocess.CompletedProcess:
    return subprocess.run([str(quadsim_bin), "resim", str(path)], capture_output=True, text=True)


def copy_with_one_message_changed(
    src: Path, dst: Path, topic: str, nth: int, change: Callable[[bytes], bytes]
) -> int:
    """Copies `src` record by record, replacing the CDR of the `nth` message (from 0) on `topic`
    with `change(cdr)`. Returns its log_time."""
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
            if channel.topic == topic:
                if n == nth:
                    data = change(data)
                    changed = msg.log_time
                n += 1
            w.add_message(channel_ids[channel.id], msg.log_time, data, msg.publish_time)
        w.finish()
    assert changed is not None
    return changed


def pose_z_plus_1e6(data: bytes) -> bytes:
    """pose.position.z + 1e-6 (CDR: 4-byte header, stamp 8, frame_id "world" 4+6 and 2
    padding, x y z)."""
    z = struct.unpack_from("<d", data, 4 + 24 + 16)[0]
    return data[:44] + struct.pack("<d", z + 1e-6) + data[52:]


def command_u0_plus_half(data: bytes) -> bytes:
    """u[0] + 0.5 of a quadsim_msgs/msg/Command (CDR: 4-byte header, stamp 8, frame_id as a u32
    length with its NUL and the bytes, mode u8, then u aligned to 8 within the payload)."""
    mode_at = 16 + struct.unpack_from("<I", data, 12)[0]
    u_at = 4 + (mode_at + 1 - 4 + 7) // 8 * 8
    u0 = struct.unpack_from("<d", data, u_at)[0]
    return data[:u_at] + struct.pack("<d", u0 + 0.5) + data[u_at + 8 :]


def test_node_resim_of_a_realtime_session_is_bit_identical(
    start_node, make_peer, quadsim_bin, tmp_path
):
    node = start_node(
        params={"initial_state.position": [0.0, 0.0, 2.0], "command.initial": "hover"}
    )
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
    log_time = copy_with_one_message_changed(
        node.record, altered, "/quad/pose", nth, pose_z_plus_1e6
    )
    r = resim(quadsim_bin, altered)
    assert r.returncode != 0, r.stdout
    assert f"DIVERGED at tick {nth} on /quad/pose field pose.position[2]" in r.stdout, (
        r.stdout,
        log_time,
    )


def test_node_resim_of_a_lockstep_session_flies_the_recorded_commands(
    start_node, make_peer, quadsim_bin, tmp_path
):
    """Commands between lockstep steps, each recorded at the tick the node took it (its log
    time). The session re-simulates bit for bit; a copy with its third command's u[0] raised by
    0.5 diverges at the tick after that command's: the first state it drives."""
    node = start_node(
        params={
            "clock": "lockstep",
            "initial_state.position": [0.0, 0.0, 2.0],
            "command.initial": "hover",
        }
    )
    peer = make_peer()
    assert peer.wait_command_matched()
    for i in range(6):
        peer.send_rates([9.81 + 0.2 * i, 0.1 * i, -0.05 * i, 0.2])
        time.sleep(0.05)  # delivered before the step that takes it
        assert peer.step(50).success
    summary = node.stop()
    rec = read_recording(node.record)
    cmds = rec.topic("/quad/cmd")  # the first may be lost to discovery
    assert len(cmds) >= 5, (cmds, summary.text)
    tick = rec.tick_of(cmds[2][0])
    assert 0 < tick < summary.ticks, (tick, summary.text)

    r = resim(quadsim_bin, node.record)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "bit-identical" in r.stdout and f"{len(cmds)} commands" in r.stdout, r.stdout

    altered = tmp_path / "altered_command.mcap"
    log_time = copy_with_one_message_changed(
        node.record, altered, "/quad/cmd", 2, command_u0_plus_half
    )
    assert log_time == cmds[2][0]
    third = read_recording(altered).topic("/quad/cmd")[2][1]
    assert list(third.u) == [cmds[2][1].u[0] + 0.5, *cmds[2][1].u[1:]], third
    r = resim(quadsim_bin, altered)
    assert r.returncode != 0, r.stdout
    assert "bit-identical" not in r.stdout, r.stdout
    assert f"DIVERGED at tick {tick + 1} on /quad/" in r.stdout, (r.stdout, tick)
