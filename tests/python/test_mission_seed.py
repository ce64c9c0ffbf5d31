"""The seed's two runs flown through DDS: the node in lockstep under config/seed.yaml (Euler, 1 ms,
no ground, no limits), the commander sending the scenario's MODE_MIXER commands at their ticks
(resent every 10 ticks, as a 100 Hz controller would: the node's 0.5 s command timeout runs in
sim time). The final state must equal `quadsim sim` of the same scenario bit for bit: the same
code steps the same commands on the same ticks, so any difference means a command landed on
another tick (or the session differs from the offline runner)."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
from quadsim_commander import Commander

import seed_reference as ref
from commander_testing import require_backend, with_backends
from conftest import SCENARIO_DIR, SEED_CONFIG, read_mcap, run_sim

NS_PER_TICK = 1_000_000
N_TICKS = 10_000
CHUNK = 10  # ticks per command (100 Hz)

RUNS = {
    "yaw": (SCENARIO_DIR / "seed_yaw.yaml", ref.YAW_COMMANDS),
    "roll_pitch": (SCENARIO_DIR / "seed_roll_pitch.yaml", ref.ROLL_PITCH_COMMANDS),
}


def _schedule(commands) -> list[tuple[int, list[float]]]:
    """(tick, u): the command at t applies from tick ceil(t / 1 ms)."""
    return [(math.ceil(round(t * 1e9) / NS_PER_TICK), [float(x) for x in u]) for t, u in commands]


@pytest.mark.parametrize("run", sorted(RUNS))
@with_backends
def test_mission_seed_run_through_dds_matches_offline(
    run, start_node, dds_domain, backend, tmp_path
):
    require_backend(backend)
    wall0 = time.monotonic()
    scenario, commands = RUNS[run]
    schedule = _schedule(commands)
    assert all(tick % CHUNK == 0 for tick, _ in schedule), "a command between chunk boundaries"

    # Offline: the reference, and what its recording says was applied when.
    offline_mcap, offline = run_sim(tmp_path / "offline", scenario, SEED_CONFIG)
    topics = ("/quad/pose", "/quad/twist", "/quad/cmd")
    off = read_mcap(offline_mcap, topics=topics)  # read_mcap's decoding, fewer topics
    off_cmd = off["/quad/cmd"]
    assert [int(x) // NS_PER_TICK for x in off_cmd.log_time] == [k for k, _ in schedule]
    np.testing.assert_array_equal(off_cmd["u"], [u for _, u in schedule])
    t_offline = time.monotonic() - wall0

    node = start_node(
        params={"clock": "lockstep", "initial_state.position": [0.0, 0.0, 2.0]},
        extra_args=("--config", str(SEED_CONFIG)),
    )
    with Commander.connect("/quad", domain=dds_domain, backend=backend) as c:
        t_fly = time.monotonic()
        assert c.step(0) == 0  # tick 0: nothing stepped yet; commands are now stamped in sim time
        u = schedule[0][1]
        pending = list(schedule)
        for tick in range(0, N_TICKS, CHUNK):
            while pending and pending[0][0] <= tick:
                u = pending.pop(0)[1]
            c.mixer(*u)
            c.step(CHUNK, wait_state=tick + CHUNK == N_TICKS)
        t_fly = time.monotonic() - t_fly
        assert c.tick == N_TICKS
        pose, odom, twist = c.pose(), c.odom(), c.twist()
        sent = c.sent
    summary = node.stop()
    assert summary.ticks == N_TICKS and summary.rejected == 0, summary.text
    assert summary.failsafe_engaged == 0, summary.text

    # The final state, as DDS delivered it, against the offline summary (exact floats).
    dds = {
        "p": np.array(pose.position),
        "q": np.array(pose.orientation),
        "v": np.array(twist.linear),
        "w": np.array(odom.angular),
    }
    diffs = {k: float(np.abs(dds[k] - offline[k]).max()) for k in dds}
    roll, pitch, yaw = np.rad2deg(ref.quaternion_to_euler(dds["q"]))
    off_roll, off_pitch, off_yaw = np.rad2deg(ref.quaternion_to_euler(offline["q"]))
    print(
        f"[{backend}] {run}: DDS yaw {yaw:.6f}° roll {roll:.6f}° pitch {pitch:.6f}° | offline "
        f"yaw {off_yaw:.6f}° roll {off_roll:.6f}° pitch {off_pitch:.6f}° | max |DDS - offline| "
        f"{diffs} | {sent} commands, {N_TICKS // CHUNK} steps in {t_fly:.2f} s wall"
    )
    for k, got in dds.items():
        np.testing.assert_array_equal(got, offline[k], err_msg=f"final {k}: DDS vs offline")
    if run == "yaw":
        assert yaw == pytest.approx(57.3, abs=0.5)
        assert abs(roll) < 1e-9 and abs(pitch) < 1e-9
        assert dds["p"][2] > 4.0  # z rises (9.86 > g)
    else:
        assert roll == pytest.approx(4.6, abs=0.1) and pitch == pytest.approx(4.6, abs=0.1)
        assert dds["p"][0] > 0.5 and dds["p"][1] < -0.5  # x drifts +, y drifts −

    # The node's recording: every tick's state equal to the offline one, and every command
    # applied on the tick it was stamped for.
    rec = read_mcap(node.record, topics=topics)
    for topic, fld in (("/quad/pose", "p"), ("/quad/pose", "q"), ("/quad/twist", "linear")):
        np.testing.assert_array_equal(rec[topic].stamp, off[topic].stamp)
        np.testing.assert_array_equal(rec[topic][fld], off[topic][fld], err_msg=f"{topic} {fld}")
    cmd = rec["/quad/cmd"]
    assert len(cmd) == sent == N_TICKS // CHUNK == summary.accepted, (len(cmd), sent)
    np.testing.assert_array_equal(cmd.log_time, cmd.stamp)
    np.testing.assert_array_equal(cmd.stamp, np.arange(0, N_TICKS, CHUNK) * NS_PER_TICK)
    print(
        f"[{backend}] {run}: every tick of the node's recording equals the offline run; "
        f"offline sim + read {t_offline:.2f} s; test wall time {time.monotonic() - wall0:.2f} s"
    )
