"""A default-config `quadsim sim` recording of the seed's yaw scenario opens with both independent
readers that docs/recordings.md names ( Python `mcap` + `mcap-ros2-support`, and
`rosbags`' AnyReader with the ROS2_JAZZY typestore) and is rosbag2-shaped: Jazzy type hashes on the
channels, each channel's messages numbered 1, 2, 3, … in the order written, and no chunk without
messages."""

from __future__ import annotations

from collections import Counter, defaultdict
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap.records import Channel, Chunk, Message
from mcap.stream_reader import StreamReader, breakup_chunk
from mcap_ros2.decoder import DecoderFactory
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore

import seed_reference as ref
from conftest import CMD_TOPIC, SCENARIO_DIR, run_sim

SCENARIO = SCENARIO_DIR / "seed_yaw.yaml"
N_STATES = 10_001
EXPECTED_TYPES = {
    "/quad/pose": "geometry_msgs/msg/PoseStamped",
    "/quad/twist": "geometry_msgs/msg/TwistStamped",
    "/quad/odom": "nav_msgs/msg/Odometry",
    "/quad/imu": "sensor_msgs/msg/Imu",
    CMD_TOPIC: "quadsim_msgs/msg/Command",
}
# Jazzy's RIHS01 hashes: the published ones (the wheels' share/<pkg>/msg/<T>.json), and for
# Command the one rosidl_adapter + rosidl_generator_type_description (Jazzy wheels) compute from
# msg/msg/Command.msg.
EXPECTED_HASHES = {
    "/quad/pose": "RIHS01_10f3786d7d40fd2b54367835614bff85d4ad3b5dab62bf8bca0cc232d73b4cd8",
    "/quad/twist": "RIHS01_5f0fcd4f81d5d06ad9b4c4c63e3ea51b82d6ae4d0558f1d475229b1121db6f64",
    "/quad/odom": "RIHS01_3cc97dc7fb7502f8714462c526d369e35b603cfc34d946e3f2eda2766dfec6e0",
    "/quad/imu": "RIHS01_7d9a00ff131080897a5ec7e26e315954b8eae3353c3f995c55faf71574000b5b",
    CMD_TOPIC: "RIHS01_cbd615bf61118ec517c59c9d6c7ffd960315240e63073227d31f1839bb8c81fc",
}


@dataclass
class Decoded:
    """What one reader saw: message counts per topic, the last pose and the commands, each as
    ``(log_time, decoded message)``."""

    counts: Counter
    last_pose: tuple[int, Any]
    commands: list[tuple[int, Any]]


@dataclass
class Recording:
    path: Path
    final: dict
    mcap: Decoded
    rosbags: Decoded
    rosbags_counts: dict[str, int]  # AnyReader's connection.msgcount
    header: Any
    summary: Any
    metadata: dict[str, dict[str, str]]


def _read_with_mcap(path: Path) -> tuple[Decoded, Any, Any, dict[str, dict[str, str]]]:
    counts: Counter = Counter()
    last_pose: tuple[int, Any] | None = None
    commands: list[tuple[int, Any]] = []
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        header, summary = reader.get_header(), reader.get_summary()
        metadata = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
        for _, channel, message, decoded in reader.iter_decoded_messages(log_time_order=True):
            counts[channel.topic] += 1
            if channel.topic == "/quad/pose":
                last_pose = (message.log_time, decoded)
            elif channel.topic == CMD_TOPIC:
                commands.append((message.log_time, decoded))
    assert last_pose is not None, "no /quad/pose message"
    return Decoded(counts, last_pose, commands), header, summary, metadata


def _read_with_rosbags(path: Path) -> tuple[Decoded, dict[str, int]]:
    counts: Counter = Counter()
    last_pose: tuple[int, Any] | None = None
    commands: list[tuple[int, Any]] = []
    with AnyReader([path], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        msgcounts = {c.topic: c.msgcount for c in reader.connections}
        for conn, timestamp, raw in reader.messages():
            msg = reader.deserialize(raw, conn.msgtype)
            counts[conn.topic] += 1
            if conn.topic == "/quad/pose":
                last_pose = (timestamp, msg)
            elif conn.topic == CMD_TOPIC:
                commands.append((timestamp, msg))
    assert last_pose is not None, "no /quad/pose message"
    return Decoded(counts, last_pose, commands), msgcounts


@pytest.fixture(scope="module")
def rec(tmp_path_factory: pytest.TempPathFactory) -> Recording:
    path, final = run_sim(tmp_path_factory.mktemp("readers"), SCENARIO)  # default config
    by_mcap, header, summary, metadata = _read_with_mcap(path)
    by_rosbags, msgcounts = _read_with_rosbags(path)
    return Recording(path, final, by_mcap, by_rosbags, msgcounts, header, summary, metadata)


def _stat_counts(rec: Recording) -> dict[str, int]:
    s = rec.summary
    return {s.channels[cid].topic: n for cid, n in s.statistics.channel_message_counts.items()}


def test_header_profile_is_ros2(rec: Recording) -> None:
    assert rec.header.profile == "ros2"


def test_channels_are_rosbag2_shaped(rec: Recording) -> None:
    s = rec.summary
    topics = {ch.topic: ch for ch in s.channels.values()}
    assert set(topics) == set(EXPECTED_TYPES)
    for topic, ch in topics.items():
        schema = s.schemas[ch.schema_id]
        assert ch.message_encoding == "cdr", topic
        assert schema.encoding == "ros2msg", topic
        assert schema.name == EXPECTED_TYPES[topic], topic
        qos = ch.metadata.get("offered_qos_profiles")
        assert qos, f"{topic}: no offered_qos_profiles metadata"
        assert "reliability:" in qos and "durability:" in qos, f"{topic}: {qos!r}"
        assert "transient_local" not in qos, f"{topic}: 1 kHz topics are never transient-local"
        # Dependencies as `MSG: pkg/Type` after a line of 80 '=' (the form Foxglove accepts).
        text = schema.data.decode()
        for line in text.splitlines():
            if line.startswith("MSG: "):
                assert "/msg/" not in line, f"{topic}: {line!r}"
        if topic != CMD_TOPIC:
            assert "=" * 80 + "\nMSG: std_msgs/Header" in text, topic


def test_channels_carry_the_jazzy_type_hashes(rec: Recording) -> None:
    hashes = {ch.topic: ch.metadata.get("topic_type_hash") for ch in rec.summary.channels.values()}
    assert hashes == EXPECTED_HASHES


def test_every_chunk_holds_a_message(rec: Recording) -> None:
    # The chunks as they are in the data section, not as the summary describes them.
    with open(rec.path, "rb") as f:
        chunks = [r for r in StreamReader(f, emit_chunks=True).records if isinstance(r, Chunk)]
    assert len(chunks) == len(rec.summary.chunk_indexes) == rec.summary.statistics.chunk_count
    for i, chunk in enumerate(chunks):
        n = sum(isinstance(r, Message) for r in breakup_chunk(chunk, validate_crc=True))
        assert n >= 1, f"chunk {i} of {len(chunks)} holds no message"
    for i, index in enumerate(rec.summary.chunk_indexes):
        assert index.message_index_offsets, f"the index of chunk {i} lists no channel"


def test_each_channel_numbers_its_messages_from_one(rec: Recording) -> None:
    topics: dict[int, str] = {}
    sequences: defaultdict[str, list[int]] = defaultdict(list)
    with open(rec.path, "rb") as f:  # in file order: the order written
        for r in StreamReader(f).records:
            if isinstance(r, Channel):
                topics[r.id] = r.topic
            elif isinstance(r, Message):
                sequences[topics[r.channel_id]].append(r.sequence)
    assert {t: len(s) for t, s in sequences.items()} == _stat_counts(rec)
    for topic, seq in sequences.items():
        assert seq == list(range(1, len(seq) + 1)), topic


def test_statistics_match_the_run(rec: Recording) -> None:
    st = rec.summary.statistics
    counts = _stat_counts(rec)
    assert counts == {**{t: N_STATES for t in EXPECTED_TYPES if t != CMD_TOPIC}, CMD_TOPIC: 5}
    assert st.message_count == sum(counts.values()) == rec.final["messages"]
    assert st.message_start_time == 0
    assert st.message_end_time == 10_000_000_000


def test_both_readers_count_like_the_statistics(rec: Recording) -> None:
    stats = _stat_counts(rec)
    assert dict(rec.mcap.counts) == stats
    assert dict(rec.rosbags.counts) == stats
    assert rec.rosbags_counts == stats


def test_last_pose_is_the_printed_final_state(rec: Recording) -> None:
    p, q = rec.final["p"], rec.final["q"]  # q = [w, x, y, z]
    for name, d in (("mcap", rec.mcap), ("rosbags", rec.rosbags)):
        t, msg = d.last_pose
        assert t == 10_000_000_000, name
        assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (10, 0), name
        assert msg.header.frame_id == "world", name
        pos, ori = msg.pose.position, msg.pose.orientation
        assert [pos.x, pos.y, pos.z] == p.tolist(), name  # bit-exact
        assert [ori.w, ori.x, ori.y, ori.z] == q.tolist(), name
    # Sanity of what was printed: the default config still yaws by ~1 rad and climbs.
    _, _, yaw = ref.quaternion_to_euler(q)
    assert np.rad2deg(yaw) == pytest.approx(57.3, abs=0.5)
    assert p[2] > 2.0


def test_commands_decode_and_equal_the_scenario(rec: Recording) -> None:
    want = ref.YAW_COMMANDS  # the same schedule as config/scenarios/seed_yaw.yaml
    for name, d in (("mcap", rec.mcap), ("rosbags", rec.rosbags)):
        assert len(d.commands) == len(want), name
        for (log_time, msg), (t, u) in zip(d.commands, want):
            t_ns = round(t * 1e9)
            assert log_time == t_ns, name  # applied on that tick
            stamp = msg.header.stamp
            assert stamp.sec * 1_000_000_000 + stamp.nanosec == t_ns, name
            assert msg.mode == 1, name  # MODE_MIXER
            assert [float(x) for x in msg.u] == [float(x) for x in u], name
    # The constants of the .msg come through rosbags' generated type too.
    _, cmd = rec.rosbags.commands[0]
    assert (cmd.MODE_RATES, cmd.MODE_MIXER, cmd.MODE_MOTORS) == (0, 1, 2)


def test_metadata_holds_config_and_scenario(rec: Recording, tmp_path: Path) -> None:
    md = rec.metadata.get("quadsim")
    assert md is not None, f"no 'quadsim' metadata record (have {sorted(rec.metadata)})"
    assert md["scenario"] == SCENARIO.read_text()
    config = md["config"]
    assert "integrator: rk4" in config and "ros__parameters:" in config
    # The effective config is a valid config that reproduces the run bit for bit.
    _, again = run_sim(tmp_path, SCENARIO, config)
    for key in ("p", "q", "v", "w"):
        np.testing.assert_array_equal(again[key], rec.final[key], err_msg=key)
