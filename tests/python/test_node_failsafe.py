"""End to end, lockstep (the timeout is in sim time): the failsafe engages exactly
``command.timeout`` after the last valid command, shows in /diagnostics and in the recording's
closing statistics, and the next command clears it."""

from __future__ import annotations

import time

from quadsim_commander.dds_types import DiagnosticArray_

from node_util import NOISE_OFF, diag_values, read_recording

HOVER = [9.81, 0.0, 0.0, 0.0]


def test_node_failsafe_engages_after_the_timeout_and_clears(start_node, make_peer):
    node = start_node(
        params={**NOISE_OFF, "clock": "lockstep", "initial_state.position": [0.0, 0.0, 2.0]}
    )
    peer = make_peer()
    diags = peer.subscribe("/diagnostics", DiagnosticArray_)
    assert peer.wait_command_matched()
    time.sleep(0.2)  # and the node's subscription has matched our writer

    def diag_at(tick: int) -> dict[str, str]:
        """The /diagnostics published at ``tick`` (1 Hz = every 1000 ticks)."""
        found: dict[str, dict[str, str]] = {}

        def seen() -> bool:
            for d in diags.values():
                v = diag_values(d)
                found[v["ticks"]] = v
            return str(tick) in found

        assert peer.wait_for(seen, 2), f"no /diagnostics at tick {tick}: got {sorted(found)}"
        return found[str(tick)]

    # 1 s of commands: one before each 10-tick step.
    sent = 0
    for _ in range(100):
        peer.send_rates(HOVER)
        sent += 1
        time.sleep(0.002)
        assert peer.step(10).success
    d = diag_at(1000)
    assert (d["failsafe"], d["failsafe engagements"]) == ("ok", "0"), d
    # Then silence: 0.5 s of sim time later it engages.
    assert peer.step(1000).tick == 2000
    d = diag_at(2000)
    assert (d["failsafe"], d["failsafe engagements"]) == ("engaged", "1"), d
    # The next command clears it (and commands keep coming).
    for _ in range(100):
        peer.send_rates(HOVER)
        sent += 1
        time.sleep(0.002)
        assert peer.step(10).success
    d = diag_at(3000)
    assert (d["failsafe"], d["failsafe engagements"]) == ("ok", "1"), d
    summary = node.stop()
    assert summary.failsafe_engaged == 1, summary.text

    rec = read_recording(node.record)
    cmd_ticks = [rec.tick_of(t) for t, _ in rec.topic("/quad/cmd")]
    assert len(cmd_ticks) == sent == summary.accepted, (len(cmd_ticks), sent, summary.text)
    last_before = max(t for t in cmd_ticks if t < 2000)
    resumed = min(t for t in cmd_ticks if t >= 2000)
    assert last_before < 1000 and resumed < 2010, (last_before, resumed)
    want = f"{last_before + 500}:Engaged,{resumed}:Cleared"
    print(
        f"last command at tick {last_before}, resumed at {resumed}; failsafe_changes "
        f"{rec.stats['failsafe_changes']}"
    )
    assert rec.stats["failsafe_changes"] == want, rec.stats
    assert rec.stats["failsafe_engaged"] == "1", rec.stats


def test_node_failsafe_in_real_time_engages_half_a_second_after_the_last_command(
    start_node, make_peer
):
    node = start_node(params={**NOISE_OFF, "initial_state.position": [0.0, 0.0, 2.0]})
    peer = make_peer()
    diags = peer.subscribe("/diagnostics", DiagnosticArray_)
    assert peer.wait_command_matched()
    t0 = time.monotonic()
    n = 0
    while time.monotonic() - t0 < 1.0:  # 1 s at ~100 Hz
        peer.send_rates(HOVER)
        last_sent_ns = time.time_ns()
        n += 1
        time.sleep(max(0.0, t0 + n * 0.01 - time.monotonic()))

    def engaged() -> bool:
        d = diags.latest()
        return d is not None and diag_values(d)["failsafe"] == "engaged"

    assert peer.wait_for(engaged, 2.5), "diagnostics never showed the failsafe engaged"
    summary = node.stop()
    assert summary.failsafe_engaged == 1, summary.text
    rec = read_recording(node.record)
    last_tick = rec.tick_of(rec.topic("/quad/cmd")[-1][0])
    changes = rec.stats["failsafe_changes"]
    assert changes == f"{last_tick + 500}:Engaged", (changes, last_tick)
    # On the wall clock (stamps are epoch times of the ticks): ~0.5 s after our last send.
    engaged_wall = rec.stamp_offset_ns + (last_tick + 500) * 1_000_000
    delay = (engaged_wall - last_sent_ns) * 1e-9
    print(f"real time: last command tick {last_tick}, engaged {delay:.3f} s after the last send")
    assert 0.45 <= delay <= 0.6, delay
