"""End to end, real time: the node's four state topics reach a Cyclone DDS peer at 1 kHz, through
reliable and best-effort readers alike, and what arrives is exactly what the node recorded."""

from __future__ import annotations

import itertools
import time

from quadsim_commander.dds_types import Imu_, Odometry_, PoseStamped_, TwistStamped_

from node_util import (
    NOISE_OFF,
    NS_PER_MS,
    delivery,
    plain,
    plain_like,
    read_recording,
    skipped_publications,
    stamp_ns,
)

STATE = {"pose": PoseStamped_, "twist": TwistStamped_, "odom": Odometry_, "imu": Imu_}
RUN_S = 5.0


def test_node_realtime_state_topics_reach_reliable_and_best_effort_readers(start_node, make_peer):
    node = start_node(params={**NOISE_OFF, "initial_state.position": [0.0, 0.0, 2.0]})
    peer = make_peer()
    readers = {
        (topic, rel): peer.subscribe(topic, ty, reliable=rel, depth=20000)
        for topic, ty in STATE.items()
        for rel in (True, False)
    }
    assert peer.wait_for(lambda: all(len(c) > 0 for c in readers.values()), timeout=10), (
        "not every reader received a sample within 10 s: "
        + str({k: len(c) for k, c in readers.items()})
    )
    time.sleep(RUN_S)
    summary = node.stop()
    time.sleep(0.3)  # the last samples in flight
    # Ticks the node could not publish because the machine stalled it (stepped, recorded, not
    # published: counted) are not the link's losses; a stall of more than 10 % still fails.
    skipped = skipped_publications(summary.text)
    assert skipped <= 0.1 * RUN_S * 1000, f"the loop stalled: {skipped} skipped\n{summary.text}"

    rec = read_recording(node.record)
    report = {}
    for (topic, rel), c in readers.items():
        samples = c.values()
        stamps = [stamp_ns(s) for s in samples]
        got, span, _ = delivery(stamps)
        ratio = got / max(1, span - skipped)
        kind = "reliable" if rel else "best-effort"
        report[f"{topic} {kind}"] = f"{got}/{span} ({ratio:.4f}; {skipped} skipped by the node)"
        assert span >= (RUN_S - 0.5) * 1000, f"{topic} {kind}: stamps span only {span} ticks"
        assert ratio >= 0.99, (
            f"{topic} {kind}: received {got} of {span} ticks, {skipped} of them not published "
            f"(the loop catching up) ({ratio:.2%})"
        )
        assert all((b - a) % NS_PER_MS == 0 for a, b in itertools.pairwise(stamps)), (
            f"{topic} {kind}: stamps not on the 1 ms grid"
        )

        # Each received sample equals the recorded message at the same stamp, field by field.
        recorded = {t: m for t, m in rec.topic(f"/quad/{topic}")}
        assert recorded, f"/quad/{topic} missing from the recording"
        missing = [t for t in stamps if t not in recorded]
        assert not missing, f"{topic} {kind}: {len(missing)} received stamps not in the MCAP"
        for s in samples:
            m = recorded[stamp_ns(s)]
            assert plain_like(m, s) == plain(s), f"{topic} {kind} differs from the MCAP:\n{s}\n{m}"
    print("delivery:", report)

    # Frames (docs/recordings.md: the frame column).
    pose = readers[("pose", True)].values()
    assert {p.header.frame_id for p in pose} == {"world"}
    odom = readers[("odom", True)].latest()
    assert (odom.header.frame_id, odom.child_frame_id) == ("world", "base_link")
    assert readers[("imu", True)].latest().header.frame_id == "base_link"
    # Stamps are wall-clock epoch times of the ticks: recorded offset + k ms.
    assert (stamp_ns(pose[0]) - rec.stamp_offset_ns) % NS_PER_MS == 0
