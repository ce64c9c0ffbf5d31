"""A peer whose SPDP announcements are rarer than its lease stays matched while it talks.

DDS renews a remote participant's lease on any message from it (Cyclone DDS and Fast DDS do):
SPDP is one of them, not the only one. RustDDS 0.15 renewed it on SPDP alone, so a peer whose
announcements were lost (a lossy link; Cyclone sends one every 0.8 lease, 8 s by default) was
dropped while it streamed acknowledgements and commands: every match went, in both directions,
until its next SPDP (measured: a 2 s-lease peer lost every pose and command 5 s in). The
vendored RustDDS renews on any message (vendor/rustdds/QUADSIM_PATCH.md).

Here the Cyclone DDS peer (``netlab_peer.py``, same private namespace as the node) has a 2 s
lease and announces itself every 30 s, so only its other traffic can keep it alive: over 8 s
the node must keep delivering poses and taking its commands, and the failsafe never engages.
"""

from __future__ import annotations

import os
import time

import numpy as np

from conftest import require_isolated_dds
from netlab_peer import PeerProcess
from node_util import NOISE_OFF, NS_PER_MS, read_recording
from quadsim_dds.launch import NodeProcess

LEASE_S, SPDP_S, RUN_S = 2, 30, 8.0


def test_peer_with_rare_spdp_stays_matched_while_it_talks(quadsim_bin, dds_domain, tmp_path):
    require_isolated_dds()
    node = NodeProcess(
        quadsim_bin,
        dds_domain,
        tmp_path,
        params={**NOISE_OFF, "command.initial": "hover", "command.timeout": 0.5},
        record=tmp_path / "node.mcap",
    )
    peer = PeerProcess(
        dds_domain,
        tmp_path,
        env=dict(
            os.environ,
            CYCLONEDDS_URI=(
                "<CycloneDDS><Domain id='any'><Discovery>"
                f"<LeaseDuration>{LEASE_S} s</LeaseDuration>"
                f"<SPDPInterval>{SPDP_S} s</SPDPInterval>"
                "</Discovery></Domain></CycloneDDS>"
            ),
        ),
    )
    try:
        node.start(timeout=20)
        peer.start()
        t_ready = time.time_ns()
        time.sleep(RUN_S)
        t_end = time.time_ns()
        summary = node.stop(timeout=5.0)
        res = peer.stop()
    finally:
        peer.kill()
        node.kill()
    rec = read_recording(node.record)

    arrivals = np.array([a for a, _ in res["pose"]], dtype=np.int64)
    windows = [
        int(((arrivals >= t) & (arrivals < t + 500 * NS_PER_MS)).sum())
        for t in range(t_ready, t_end - 500 * NS_PER_MS, 500 * NS_PER_MS)
    ]
    sent = [s for s, t in res["cmd"] if t_ready <= t < t_end - 100 * NS_PER_MS]
    got = {int(m.header.frame_id) for _, m in rec.topic("/quad/cmd")}
    delivered = sum(s in got for s in sent)
    print(
        f"\npeer lease {LEASE_S} s, SPDP every {SPDP_S} s: poses per 0.5 s {windows}; commands "
        f"{delivered}/{len(sent)}; failsafe changes {rec.stats['failsafe_changes'] or '-'}"
    )
    # Every half second carries poses (a dropped peer gets none until its next SPDP, 30 s on).
    assert min(windows) > 0, windows
    assert delivered >= 0.95 * len(sent), (delivered, len(sent))
    assert rec.stats["failsafe_changes"] == "", rec.stats["failsafe_changes"]
    assert summary.rejected == 0, summary.text
