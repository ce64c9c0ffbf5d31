"""quadsim_commander.control without DDS: the cascade's pieces (attitude from a thrust vector,
quaternion-error rates, tilt and thrust limits), reference trajectories, and the closed loop on
a small independent model of what the node does in MODE_RATES (first-order body-rate loop with
the node's default gains, collective thrust along body z, gravity, linear drag), integrated at
1 ms with the controller at 100 Hz."""

from __future__ import annotations

import math

import numpy as np
import pytest
from quadsim_commander.control import (
    Gains,
    PositionController,
    Segment,
    Setpoint,
    Trajectory,
    attitude_rates,
    desired_attitude,
    hover_trajectory,
    min_jerk,
    position_control,
    quat_conj,
    quat_from_axes,
    quat_from_yaw,
    quat_mul,
    specific_force,
    square_corners,
    square_trajectory,
)
from quadsim_commander.state import Odometry, State, euler, rotate, rotate_inverse

G = 9.81
RNG = np.random.default_rng(7)


def _random_quat() -> tuple[float, float, float, float]:
    q = RNG.normal(size=4)
    q /= np.linalg.norm(q)
    return tuple(float(x) for x in q)  # type: ignore[return-value]


def _matrix(q) -> np.ndarray:
    return np.column_stack([rotate(q, e) for e in ((1, 0, 0), (0, 1, 0), (0, 0, 1))])


def _state(p=(0.0, 0.0, 1.0), q=(1.0, 0.0, 0.0, 0.0), v=(0.0, 0.0, 0.0), w=(0.0, 0.0, 0.0)):
    return State(0, tuple(p), tuple(q), tuple(v), tuple(w))


# ---- geometry ------------------------------------------------------------------------------------


def test_rotations_agree_with_the_matrix_and_invert():
    for _ in range(50):
        q = _random_quat()
        R = _matrix(q)
        np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-12)
        assert np.linalg.det(R) == pytest.approx(1.0)
        v = tuple(RNG.normal(size=3))
        np.testing.assert_allclose(rotate_inverse(q, rotate(q, v)), v, atol=1e-12)
        # from_axes(R) gives q back (up to sign).
        q2 = quat_from_axes(*(tuple(R[:, i]) for i in range(3)))
        assert abs(abs(np.dot(q, q2)) - 1.0) < 1e-12
        # ⊗ composes rotations.
        p = _random_quat()
        np.testing.assert_allclose(_matrix(quat_mul(p, q)), _matrix(p) @ R, atol=1e-12)
        np.testing.assert_allclose(quat_mul(q, quat_conj(q)), (1, 0, 0, 0), atol=1e-12)


def test_euler_and_odometry_state():
    q = quat_mul(quat_from_yaw(0.7), (math.cos(0.05), math.sin(0.05), 0.0, 0.0))  # yaw, then roll
    roll, pitch, yaw = euler(q)
    assert (roll, pitch, yaw) == pytest.approx((0.1, 0.0, 0.7), abs=1e-12)
    o = Odometry(5, (1.0, 2.0, 3.0), q, (1.0, 0.0, 0.0), (0.1, 0.2, 0.3))
    s = o.state()
    assert s.velocity == pytest.approx(rotate(q, (1.0, 0.0, 0.0)))  # body → world
    assert s.body_rates == (0.1, 0.2, 0.3) and s.position == (1.0, 2.0, 3.0) and s.t == 5e-9


def test_desired_attitude_points_body_z_along_the_thrust_with_the_heading():
    for _ in range(50):
        f = (RNG.normal(), RNG.normal(), 5.0 + abs(RNG.normal()))
        yaw = float(RNG.uniform(-math.pi, math.pi))
        q = desired_attitude(f, yaw)
        z = rotate(q, (0.0, 0.0, 1.0))
        np.testing.assert_allclose(z, np.asarray(f) / np.linalg.norm(f), atol=1e-12)
        # Heading as Mellinger & Kumar define it: body y ⊥ (cos ψ, sin ψ, 0), body x forward.
        x_c = (math.cos(yaw), math.sin(yaw), 0.0)
        assert abs(np.dot(rotate(q, (0.0, 1.0, 0.0)), x_c)) < 1e-12
        assert np.dot(rotate(q, (1.0, 0.0, 0.0)), x_c) > 0.0
    # Level: exactly the yaw.
    assert euler(desired_attitude((0.0, 0.0, G), 0.4))[2] == pytest.approx(0.4, abs=1e-12)


def test_attitude_rates_turn_towards_the_target_the_short_way():
    g = Gains()
    level = (1.0, 0.0, 0.0, 0.0)
    small_roll = (math.cos(0.05), math.sin(0.05), 0.0, 0.0)  # +0.1 rad about x
    wx, wy, wz = attitude_rates(level, small_roll, g)
    assert wx == pytest.approx(2 * g.k_att * math.sin(0.05)) and wy == wz == 0.0
    assert attitude_rates(small_roll, level, g)[0] == pytest.approx(-wx)
    # q and -q are the same attitude: no 360° turn.
    neg = tuple(-x for x in small_roll)
    assert attitude_rates(level, neg, g) == pytest.approx((wx, 0.0, 0.0))
    # Saturation.
    big = quat_from_yaw(3.0)
    assert all(abs(r) <= g.max_rate for r in attitude_rates(level, big, g))


def test_hover_is_an_equilibrium_and_limits_hold():
    g = Gains()
    cmd = position_control(_state(), Setpoint((0.0, 0.0, 1.0)))
    assert cmd.as_tuple() == (pytest.approx(G), 0.0, 0.0, 0.0)
    # Far away sideways: tilt limited, altitude kept (vertical force ≈ g).
    f = specific_force(_state(), Setpoint((100.0, -50.0, 1.0)), g)
    tilt = math.atan2(math.hypot(f[0], f[1]), f[2])
    assert tilt == pytest.approx(g.max_tilt) and f[2] == pytest.approx(G)
    # Far below: thrust clamped, never negative or beyond the motors.
    assert position_control(_state(), Setpoint((0, 0, -100.0))).thrust == g.min_vertical
    assert position_control(_state(), Setpoint((0, 0, 100.0))).thrust == g.thrust_max
    # Upside down: thrust at its minimum, rates saturated.
    flipped = (0.0, 1.0, 0.0, 0.0)
    c = position_control(_state(q=flipped), Setpoint((0, 0, 1.0)))
    assert c.thrust == g.thrust_min and max(abs(c.wx), abs(c.wy)) == g.max_rate


# ---- trajectories -------------------------------------------------------------------------------


def test_min_jerk_boundary_conditions():
    p0, p1, T = (0.0, 1.0, 2.0), (2.0, -1.0, 2.5), 3.0
    for t, want in ((0.0, p0), (T, p1), (-1.0, p0), (T + 1.0, p1)):
        p, v, a = min_jerk(p0, p1, T, t)
        assert p == pytest.approx(want) and v == pytest.approx((0, 0, 0))
        assert a == pytest.approx((0, 0, 0), abs=1e-12)
    p, v, _ = min_jerk(p0, p1, T, T / 2)
    assert p == pytest.approx(tuple((a + b) / 2 for a, b in zip(p0, p1)))
    assert np.linalg.norm(v) == pytest.approx(1.875 * np.linalg.norm(np.subtract(p1, p0)) / T)
    # v and a are the derivatives of p.
    h = 1e-6
    for t in (0.3, 1.1, 2.7):
        pa, va, aa = min_jerk(p0, p1, T, t)
        pb, vb, _ = min_jerk(p0, p1, T, t + h)
        np.testing.assert_allclose(np.subtract(pb, pa) / h, va, atol=1e-5)
        np.testing.assert_allclose(np.subtract(vb, va) / h, aa, atol=1e-4)
    with pytest.raises(ValueError):
        min_jerk(p0, p1, 0.0, 0.0)


def test_trajectories_shape():
    h = hover_trajectory(height=1.5)
    assert [s.label for s in h.segments] == ["climb", "settle", "hold", "descend", "touchdown"]
    assert h.duration == pytest.approx(14.0)
    assert h.sample(2.9).position[2] < 1.5 and h.sample(5.0).position == (0.0, 0.0, 1.5)
    assert h.label_at(4.5) == "hold" and h.label_at(100.0) == "touchdown"
    td = h.sample(h.duration)  # 10 cm, then 2 s at -0.25 m/s: below the ground
    assert td.position[2] == pytest.approx(-0.4) and td.velocity == (0.0, 0.0, -0.25)
    corners = square_corners(altitude=2.0, side=2.0)
    assert corners == ((2, 0, 2), (2, 2, 2), (0, 2, 2), (0, 0, 2))
    sq = square_trajectory(altitude=2.0, side=2.0, climb=3.0, leg=3.0, dwell=1.0)
    assert sq.duration == pytest.approx(3 + 1 + 4 * (3 + 1))
    for i, c in enumerate(corners):
        t_corner = 4.0 + 4.0 * i + 3.0  # end of leg i + 1
        assert sq.sample(t_corner).position == pytest.approx(c)
        assert sq.label_at(t_corner + 0.5) == f"corner {i + 1}"
    assert Trajectory((Segment((0, 0, 0), (0, 0, 0), 1.0),)).sample(0.5).velocity == (0, 0, 0)


# ---- the closed loop on a small model ------------------------------------------------------------


def _simulate(traj: Trajectory, duration: float, start=(0.0, 0.0, 0.0), yaw0=0.0):
    """The node's MODE_RATES path, reduced: ω̇ = K (ω_cmd − ω) (the node's rate controller with
    its default gains, torque-free otherwise), v̇ = R ẑ c − g ẑ − D v / m (drag as in the
    default config, in world for simplicity), Euler at 1 ms, the controller at 100 Hz (ZOH)."""
    K = np.array([20.0, 20.0, 10.0])
    drag = np.array([0.05, 0.05, 0.1]) / 0.8
    dt, every = 1e-3, 10
    p = np.array(start, dtype=float)
    v = np.zeros(3)
    q = np.array(quat_from_yaw(yaw0))
    w = np.zeros(3)
    ctl = PositionController()
    cmd = None
    out = []
    for k in range(round(duration / dt)):
        t = k * dt
        if k % every == 0:
            s = State(k, tuple(p), tuple(q), tuple(v), tuple(w))
            cmd = ctl.update(s, traj.sample(t))
            out.append((t, p.copy(), q.copy()))
        wc = np.array([cmd.wx, cmd.wy, cmd.wz])
        acc = np.array(rotate(tuple(q), (0.0, 0.0, cmd.thrust))) - [0, 0, G] - drag * v
        w = w + dt * K * (wc - w)
        q = q + dt * 0.5 * np.array(quat_mul(tuple(q), (0.0, *w)))
        q /= np.linalg.norm(q)
        p, v = p + dt * v, v + dt * acc
    return out


def test_closed_loop_step_converges_without_much_overshoot():
    target = (1.0, -0.5, 1.0)
    out = _simulate(Trajectory((Segment(target, target, 6.0),)), 6.0, start=(0.0, 0.0, 1.0))
    p = np.array([x for _, x, _ in out])
    err = np.linalg.norm(p - target, axis=1)
    print(f"step response: error {err[0]:.3f} m -> {err[-1] * 1000:.3f} mm after 6 s")
    assert err[-1] < 0.01
    assert p[:, 0].max() < 1.0 + 0.15 and p[:, 1].min() > -0.5 - 0.1  # overshoot < 15 %
    assert np.abs(p[:, 2] - 1.0).max() < 0.1  # altitude kept while moving sideways


def test_closed_loop_tracks_the_hover_and_square_references():
    h = hover_trajectory(height=1.5)
    out = _simulate(h, 12.0)
    hold = [(t, x) for t, x, _ in out if h.label_at(t) == "hold"]
    ez = np.array([x[2] - 1.5 for _, x in hold])
    assert np.abs(ez).max() < 0.01, np.abs(ez).max()
    sq = square_trajectory(altitude=2.0, side=2.0)
    out = _simulate(sq, sq.duration)
    p = np.array([x for _, x, _ in out])
    for c in square_corners(altitude=2.0, side=2.0):
        assert np.linalg.norm(p - c, axis=1).min() < 0.05, c
    track = max(np.linalg.norm(x - np.asarray(sq.sample(t).position)) for t, x, _ in out if t > 4.0)
    print(f"square: max tracking error {track * 100:.2f} cm")
    assert track < 0.15


def test_closed_loop_holds_the_heading():
    target = (0.0, 0.0, 1.0)
    out = _simulate(
        Trajectory((Segment(target, target, 4.0, yaw=1.0),)), 4.0, start=target, yaw0=0.0
    )
    _, _, q = out[-1]
    assert euler(tuple(q))[2] == pytest.approx(1.0, abs=0.01)
