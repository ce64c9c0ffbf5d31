"""Mission, lockstep: a waypoint square at 2 m (2 m sides, minimum-jerk legs of 3 s, 1 s at each
corner) flown by the Python cascade controller at 200 Hz of sim time over MODE_RATES, from a
take-off on the ground (default config). Each corner is reached within 20 cm, in order: checked
on the node's 1 kHz recording and on what the commander read."""

from __future__ import annotations

import time

import numpy as np
from quadsim_commander import Commander, fly, square_corners, square_trajectory

from commander_testing import require_backend, with_backends
from conftest import read_mcap

ALTITUDE = 2.0
SIDE = 2.0
REACH = 0.2
CONTROL_HZ = 200.0
NS = 1_000_000_000


def corner_visits(t: np.ndarray, p: np.ndarray, corners) -> list[tuple[float, float]]:
    """For each corner in order: (closest distance, time of it), each searched after the previous
    corner's time, so that a corner counts only when reached after the one before it."""
    out, t_prev = [], -np.inf
    for c in corners:
        after = t > t_prev
        d = np.linalg.norm(p[after] - np.asarray(c), axis=1)
        i = int(np.argmin(d))
        out.append((float(d[i]), float(t[after][i])))
        t_prev = t[after][i]
    return out


@with_backends
def test_mission_square_reaches_every_corner_in_order(start_node, dds_domain, backend):
    require_backend(backend)
    wall0 = time.monotonic()
    node = start_node(params={"clock": "lockstep"})
    traj = square_trajectory(altitude=ALTITUDE, side=SIDE)
    corners = square_corners(altitude=ALTITUDE, side=SIDE)
    with Commander.connect("/quad", domain=dds_domain, backend=backend) as c:
        log = fly(c, traj, control_hz=CONTROL_HZ, extra=0.5)
        sent = c.sent
    summary = node.stop()
    assert log.stopped_by == "end"
    print(
        f"[{backend}] square: {log.sim_s:.2f} s sim in {log.wall_s:.2f} s wall "
        f"({len(log.samples)} updates at {CONTROL_HZ:g} Hz sim, "
        f"{len(log.samples) / log.wall_s:.0f} updates/s wall)"
    )

    # The commander's own samples (200 Hz).
    t_dds = np.array([s.t for s in log.samples])
    p_dds = np.array([s.state.position for s in log.samples])
    dds_visits = corner_visits(t_dds, p_dds, corners)

    # The recording (1 kHz), from the mission's start.
    rec = read_mcap(node.record, topics=("/quad/pose", "/quad/cmd"))
    pose = rec["/quad/pose"]
    t = (pose.stamp - log.start_stamp_ns) / NS
    p = pose["p"]
    visits = corner_visits(t, p, corners)
    for i, ((d, tc), (dd, _)) in enumerate(zip(visits, dds_visits)):
        print(
            f"[{backend}] corner {i + 1} {corners[i]}: closest {d * 100:.2f} cm at t = {tc:.3f} s "
            f"(DDS samples: {dd * 100:.2f} cm)"
        )
    times = [tc for _, tc in visits]
    assert times == sorted(times) and len(set(times)) == 4, f"corners out of order: {visits}"
    for i, (d, tc) in enumerate(visits):
        assert d <= REACH, f"corner {i + 1} {corners[i]}: closest {d:.3f} m at t = {tc:.2f} s"
        assert dds_visits[i][0] <= REACH, dds_visits[i]
    # Each corner is reached during its own dwell, not while passing by on another leg.
    for i, (_, tc) in enumerate(visits):
        label = traj.label_at(tc)
        assert label in (f"leg {i + 1}", f"corner {i + 1}"), (i, tc, label)
    # Altitude kept while flying the square.
    on_square = t >= traj.segments[0].duration + traj.segments[1].duration
    dz = p[on_square, 2] - ALTITUDE
    print(f"[{backend}] altitude on the square: {dz.min() * 100:+.2f}..{dz.max() * 100:+.2f} cm")
    assert np.abs(dz).max() < 0.1
    # Every command applied on the tick it was computed for.
    cmd = rec["/quad/cmd"]
    assert len(cmd) == sent == summary.accepted, (len(cmd), sent, summary.text)
    assert np.array_equal(cmd.log_time, cmd.stamp), "some command was applied late"
    assert summary.rejected == 0 and summary.failsafe_engaged == 0, summary.text
    print(f"[{backend}] test wall time {time.monotonic() - wall0:.2f} s")
