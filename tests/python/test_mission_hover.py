"""Mission, lockstep: the Python cascade controller (quadsim_commander.control) at 100 Hz of sim
time over MODE_RATES takes off from the ground (default config: RK4, motor lag, drag, ground,
IMU noise; `command.initial: idle`), holds 1.5 m ± 5 cm for 5 s, lands and cuts the motors. Checked
from the samples the commander read and from the node's recording."""

from __future__ import annotations

import math
import time

import numpy as np
from quadsim_commander import Commander, fly, hover_trajectory, is_landed

from commander_testing import require_backend, with_backends
from conftest import read_mcap

HEIGHT = 1.5
HOLD_TOL = 0.05
CONTROL_HZ = 100.0
NS = 1_000_000_000


@with_backends
def test_mission_hover_takeoff_hold_land(start_node, dds_domain, backend):
    require_backend(backend)
    wall0 = time.monotonic()
    node = start_node(params={"clock": "lockstep"})
    traj = hover_trajectory(height=HEIGHT)
    t_node = time.monotonic()
    with Commander.connect("/quad", domain=dds_domain, backend=backend) as c:
        t_conn = time.monotonic()
        c.step(1)
        s0 = c.state()
        assert s0 is not None and is_landed(s0), f"not resting on the ground at start: {s0}"

        def touched_down(s, t, label):
            return label == "touchdown" and is_landed(s)

        log = fly(c, traj, control_hz=CONTROL_HZ, until=touched_down)
        assert log.stopped_by == "until", (
            f"never touched down: last state {log.samples[-1].state} ({log.samples[-1].label})"
        )
        c.idle()  # motors off on the ground
        landed_tick = c.tick
        c.step(200)
        s_end = c.state()
        assert s_end is not None and is_landed(s_end), s_end
        sent = c.sent
    t_stop = time.monotonic()
    summary = node.stop()
    fly_wall = log.wall_s
    t_stopped = time.monotonic()

    # ---- what the commander saw (100 Hz) ----
    hold = log.labelled("hold")
    assert len(hold) == round(5.0 * CONTROL_HZ), len(hold)
    z_err = np.array([s.state.position[2] - HEIGHT for s in hold])
    xy = np.array([s.state.position[:2] for s in hold])
    print(
        f"[{backend}] hold (DDS, {len(hold)} samples): z error max {np.abs(z_err).max() * 100:.3f}"
        f" cm, RMS {np.sqrt(np.mean(z_err**2)) * 100:.3f} cm; xy drift max "
        f"{np.abs(xy).max() * 100:.3f} cm; flight {log.sim_s:.2f} s sim in {fly_wall:.2f} s wall "
        f"({len(log.samples)} updates, {len(log.samples) / fly_wall:.0f} updates/s wall)"
    )
    assert np.abs(z_err).max() <= HOLD_TOL

    # ---- the recording (1 kHz) ----
    rec = read_mcap(node.record, topics=("/quad/pose", "/quad/twist", "/quad/cmd"))
    print(
        f"[{backend}] wall: node start {t_node - wall0:.2f} s, connect {t_conn - t_node:.2f} s, "
        f"flight {fly_wall:.2f} s, stop {t_stopped - t_stop:.2f} s, "
        f"read MCAP {time.monotonic() - t_stopped:.2f} s"
    )
    pose = rec["/quad/pose"]
    t = pose.stamp / NS
    z = pose["p"][:, 2]
    # Every tick recorded, lockstep from 0.
    assert np.array_equal(pose.stamp, np.arange(len(pose)) * 1_000_000), "pose ticks missing"
    assert len(pose) == summary.ticks + 1, (len(pose), summary.text)
    t_hold0 = log.start_stamp_ns / NS + hold[0].t
    in_hold = (t >= t_hold0) & (t <= t_hold0 + 5.0)
    assert in_hold.sum() == 5001, in_hold.sum()
    ez = z[in_hold] - HEIGHT
    max_cm, rms_cm = np.abs(ez).max() * 100, np.sqrt(np.mean(ez**2)) * 100
    print(f"[{backend}] hold (MCAP, 5 s, 1 kHz): z error max {max_cm:.3f} cm, RMS {rms_cm:.3f} cm")
    assert np.abs(ez).max() <= HOLD_TOL, f"left {HEIGHT} ± {HOLD_TOL} m: max error {max_cm} cm"
    # It climbed from the ground and came back to it, at rest.
    assert z[0] == 0.0 and z.max() < HEIGHT + 0.1, (z[0], z.max())
    assert z[-1] == 0.0 and np.all(rec["/quad/twist"]["linear"][-1] == 0.0)
    landed_idx = int(np.argmax((t > t_hold0 + 5.0) & (z == 0.0)))
    assert landed_idx > 0 and np.all(z[landed_idx:] == 0.0), "bounced after touching down"
    touchdown_speed = -rec["/quad/twist"]["linear"][landed_idx - 1, 2]
    print(
        f"[{backend}] touched down at t = {t[landed_idx]:.3f} s at {touchdown_speed:.3f} m/s; "
        f"motors cut at tick {landed_tick}"
    )
    assert 0.0 < touchdown_speed < 0.5
    # Every command arrived and was applied on the tick it was computed for (stamp = tick).
    cmd = rec["/quad/cmd"]
    assert len(cmd) == sent == summary.accepted, (len(cmd), sent, summary.text)
    late = cmd.log_time != cmd.stamp
    assert not late.any(), (
        f"{late.sum()} of {len(cmd)} commands applied after the tick they were sent at: "
        f"first (stamp, applied) {list(zip(cmd.stamp[late][:5], cmd.log_time[late][:5]))}"
    )
    assert summary.rejected == 0 and summary.failsafe_engaged == 0, summary.text
    assert math.isclose(cmd["u"][0, 0], log.samples[0].command.thrust)
    print(f"[{backend}] test wall time {time.monotonic() - wall0:.2f} s")
