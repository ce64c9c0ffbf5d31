"""quadsim's RK4 integrator against a high-accuracy independent solution of the full model
(docs/model.md: the seed's equations plus body-frame linear drag and first-order motor lag): scipy's
DOP853 at rtol = atol = 3e-14 (near its floor of 100 eps), integrated piecewise between command
switches so that no step straddles a discontinuity.

The maneuver tumbles at several rad/s on all axes with commands on all four mixer channels that
change at multiples of 1 ms (tick boundaries at both 1 kHz and 2 kHz), so the RK4 truncation error
(~1e-8 at 1 kHz) is far above float round-off and the 1 ms / 0.5 ms error ratio shows 4th order.
"""

from __future__ import annotations

from dataclasses import dataclass
from math import sqrt
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from conftest import STATE_TOPICS, read_mcap, run_sim, state_array

# --- the configuration under test --------------------------------------------------------------
G = 9.81
MASS = 0.8
ARM = 0.5
K = 100.0
INERTIA = (0.001, 0.001, 0.002)
DRAG = (0.3, 0.2, 0.5)  # [N s/m] body frame; larger than the default so that it matters
TAU_M = 0.02  # [s] motor lag


def config_yaml(rate_hz: float) -> str:
    return f"""\
quadsim:
  ros__parameters:
    rate_hz: {rate_hz!r}
    integrator: rk4
    gravity: {G!r}
    seed: 0
    airframe:
      mass: {MASS!r}
      arm_length: {ARM!r}
      drag_ratio: {K!r}
      inertia: {list(INERTIA)!r}
      linear_drag: {list(DRAG)!r}
    motors:
      saturation: false
      thrust_min: 0.0
      thrust_max: 4.0
      time_constant: {TAU_M!r}
    ground:
      enabled: false
    rate_controller:
      gains: [20.0, 20.0, 10.0]
    imu:
      gyro_noise_density: 0.0
      gyro_bias_random_walk: 0.0
      accel_noise_density: 0.0
      accel_bias_random_walk: 0.0
"""


# --- the maneuver -------------------------------------------------------------------------------
DURATION = 10.0
_Q0 = np.array([0.8, 0.4, -0.3, 0.3])
INITIAL = {
    "position": [0.0, 0.0, 50.0],
    "orientation": [float(x) for x in _Q0 / np.linalg.norm(_Q0)],
    "velocity": [2.0, -1.0, 0.5],
    "body_rates": [3.0, -2.0, 4.0],
}
# (t [s], [u_c, u_p, u_q, u_r]) in mixer mode; u_p, u_q are torques [N m] (1e-3 -> 1 rad/s^2),
# u_r / k^2 is the yaw torque (20 -> 1 rad/s^2).
COMMANDS: list[tuple[float, list[float]]] = [
    (0.0, [12.0, 0.004, -0.003, 40.0]),
    (0.5, [6.0, -0.006, 0.005, -60.0]),
    (1.25, [14.0, 0.002, 0.004, 20.0]),
    (2.0, [9.0, -0.003, -0.004, 80.0]),
    (3.137, [11.0, 0.005, 0.0, -40.0]),
    (4.2, [7.5, 0.0, -0.005, 0.0]),
    (5.001, [13.0, -0.004, 0.003, -80.0]),
    (6.5, [10.0, 0.003, 0.002, 30.0]),
    (7.75, [8.0, -0.002, -0.006, 60.0]),
    (8.999, [12.5, 0.006, 0.001, -20.0]),
]


def _yaml_list(xs: list[float]) -> str:
    return "[" + ", ".join(repr(float(x)) for x in xs) + "]"


SCENARIO = (
    f"duration: {DURATION!r}\ninitial_state:\n"
    + "".join(f"  {k}: {_yaml_list(v)}\n" for k, v in INITIAL.items())
    + "commands:\n"
    + "".join(f"  - {{t: {t!r}, mode: mixer, u: {_yaml_list(u)}}}\n" for t, u in COMMANDS)
)


# --- the independent reference -------------------------------------------------------------------
def mixer(u: list[float]) -> list[float]:
    """The seed's mixer."""
    u_c, u_p, u_q, u_r = u
    ft = u_c * MASS / 4
    return [
        ft - u_q / (2 * ARM) + u_r / (4 * K),
        ft + u_p / (2 * ARM) - u_r / (4 * K),
        ft + u_q / (2 * ARM) + u_r / (4 * K),
        ft - u_p / (2 * ARM) - u_r / (4 * K),
    ]


def rhs(_t: float, y: np.ndarray, f_cmd: list[float]) -> list[float]:
    """ẏ of y = [p(3), q(4, w x y z), v(3, world), ω(3, body), F(4, actual thrusts)]."""
    _, _, _, qw, qx, qy, qz, vx, vy, vz, wx, wy, wz, f1, f2, f3, f4 = y
    # Body -> world rotation matrix of the (unit) quaternion.
    r00, r01, r02 = 1 - 2 * (qy * qy + qz * qz), 2 * (qx * qy - qw * qz), 2 * (qx * qz + qw * qy)
    r10, r11, r12 = 2 * (qx * qy + qw * qz), 1 - 2 * (qx * qx + qz * qz), 2 * (qy * qz - qw * qx)
    r20, r21, r22 = 2 * (qx * qz - qw * qy), 2 * (qy * qz + qw * qx), 1 - 2 * (qx * qx + qy * qy)
    # Body-frame velocity, drag and specific force.
    bx = r00 * vx + r10 * vy + r20 * vz
    by = r01 * vx + r11 * vy + r21 * vz
    bz = r02 * vx + r12 * vy + r22 * vz
    ax = -DRAG[0] * bx / MASS
    ay = -DRAG[1] * by / MASS
    az = (f1 + f2 + f3 + f4 - DRAG[2] * bz) / MASS
    ix, iy, iz = INERTIA
    tx = ARM * (f2 - f4)
    ty = ARM * (f3 - f1)
    tz = (f1 - f2 + f3 - f4) / K
    return [
        vx,
        vy,
        vz,
        0.5 * (-qx * wx - qy * wy - qz * wz),
        0.5 * (qw * wx + qy * wz - qz * wy),
        0.5 * (qw * wy - qx * wz + qz * wx),
        0.5 * (qw * wz + qx * wy - qy * wx),
        r00 * ax + r01 * ay + r02 * az,
        r10 * ax + r11 * ay + r12 * az,
        r20 * ax + r21 * ay + r22 * az - G,
        (tx - (wy * iz * wz - wz * iy * wy)) / ix,
        (ty - (wz * ix * wx - wx * iz * wz)) / iy,
        (tz - (wx * iy * wy - wy * ix * wx)) / iz,
        (f_cmd[0] - f1) / TAU_M,
        (f_cmd[1] - f2) / TAU_M,
        (f_cmd[2] - f3) / TAU_M,
        (f_cmd[3] - f4) / TAU_M,
    ]


def reference(t_eval: np.ndarray, tol: float = 3e-14) -> np.ndarray:
    """The 13-state at each time of ``t_eval`` (sorted, within [0, DURATION], containing every
    command time), integrated piece by piece between command switches. The first command is at
    t = 0, so the motors start at its thrusts (quadsim's spin-up)."""
    y = np.array(
        INITIAL["position"]
        + INITIAL["orientation"]
        + INITIAL["velocity"]
        + INITIAL["body_rates"]
        + mixer(COMMANDS[0][1])
    )
    out = np.empty((len(t_eval), 13))
    bounds = [t for t, _ in COMMANDS] + [DURATION]
    for (t0, u), t1 in zip(COMMANDS, bounds[1:]):
        sel = np.flatnonzero((t_eval >= t0) & (t_eval <= t1))
        te = np.unique(np.concatenate([t_eval[sel], [t1]]))
        sol = solve_ivp(
            rhs, (t0, t1), y, method="DOP853", t_eval=te, rtol=tol, atol=tol, args=(mixer(u),)
        )
        assert sol.success, sol.message
        out[sel] = sol.y[:13, np.searchsorted(te, t_eval[sel])].T
        y = sol.y[:, -1]
    return out


# --- runs -----------------------------------------------------------------------------------------
@dataclass
class Rk4Run:
    rate_hz: float
    times: np.ndarray  # [s], every recorded tick
    state: np.ndarray  # (N, 13) recorded
    ref: np.ndarray  # (N, 13) reference at the same times
    final: dict

    @property
    def err_final(self) -> float:
        return float(np.abs(self.state[-1] - self.ref[-1]).max())

    @property
    def err_trajectory(self) -> float:
        return float(np.abs(self.state - self.ref).max())


_RUNS: dict[float, Rk4Run] = {}


def get_run(rate_hz: float, tmp: pytest.TempPathFactory) -> Rk4Run:
    if rate_hz not in _RUNS:
        d: Path = tmp.mktemp(f"rk4_{int(rate_hz)}")
        mcap, final = run_sim(d, SCENARIO, config_yaml(rate_hz))
        data = read_mcap(mcap)
        period_ns = round(1e9 / rate_hz)
        n = round(DURATION * rate_hz)
        for topic in STATE_TOPICS:
            np.testing.assert_array_equal(
                data[topic].log_time, np.arange(n + 1, dtype=np.int64) * period_ns, err_msg=topic
            )
        times = data["/quad/pose"].log_time * 1e-9
        _RUNS[rate_hz] = Rk4Run(rate_hz, times, state_array(data), reference(times), final)
    return _RUNS[rate_hz]


@pytest.fixture
def run_1k(tmp_path_factory: pytest.TempPathFactory) -> Rk4Run:
    return get_run(1000.0, tmp_path_factory)


@pytest.fixture
def run_2k(tmp_path_factory: pytest.TempPathFactory) -> Rk4Run:
    return get_run(2000.0, tmp_path_factory)


# --- tests ----------------------------------------------------------------------------------------
def test_maneuver_is_aggressive(run_1k: Rk4Run) -> None:
    """The maneuver really tumbles and the extras really act (else the test below is weak)."""
    w = run_1k.ref[:, 10:13]
    assert np.linalg.norm(w, axis=1).max() > 4.0
    assert np.abs(w).max(axis=0).min() > 2.0, "several rad/s on every axis"
    # The attitude goes far from level: body z points below the horizon at some point.
    q = run_1k.ref[:, 3:7]
    body_z_up = 1 - 2 * (q[:, 1] ** 2 + q[:, 2] ** 2)
    assert body_z_up.min() < -0.5
    assert run_1k.final["saturated_ticks"] == 0


def test_final_error_at_1khz(run_1k: Rk4Run) -> None:
    err = run_1k.err_final
    print(f"RK4 1 kHz: max |x(10 s) - ref| = {err:.3e}")
    assert err <= 1e-6
    # The final line printed by `sim` is that same last state.
    np.testing.assert_array_equal(run_1k.final["p"], run_1k.state[-1, 0:3])
    np.testing.assert_array_equal(run_1k.final["q"], run_1k.state[-1, 3:7])


def test_fourth_order_convergence(run_1k: Rk4Run, run_2k: Rk4Run) -> None:
    e1, e2 = run_1k.err_final, run_2k.err_final
    ratio = e1 / e2
    print(f"RK4 err(1 ms) = {e1:.3e}, err(0.5 ms) = {e2:.3e}, ratio = {ratio:.2f}")
    # The truncation error must dwarf round-off, or the ratio is noise.
    assert e2 > 1e-11, f"err(0.5 ms) = {e2:.3e} too close to round-off for a meaningful ratio"
    assert 13.0 <= ratio <= 19.0, f"err ratio {ratio:.2f} (1 ms: {e1:.3e}, 0.5 ms: {e2:.3e})"


def test_whole_trajectory(run_1k: Rk4Run, run_2k: Rk4Run) -> None:
    e1, e2 = run_1k.err_trajectory, run_2k.err_trajectory
    print(f"RK4 trajectory max error: 1 kHz {e1:.3e}, 2 kHz {e2:.3e}")
    assert len(run_1k.times) == 10_001 and len(run_2k.times) == 20_001
    assert e1 <= 5e-6
    assert e2 <= e1 / 8, "halving dt must shrink the error everywhere, by ~16"
    # At shared times, the two rates agree to within the 1 kHz bound.
    np.testing.assert_allclose(run_2k.state[::2], run_1k.state, rtol=0, atol=5e-6)


def test_reference_is_converged() -> None:
    """The reference itself: loosening DOP853's tolerance ~3x (3e-14 -> 1e-13) moves the final
    state by ~3e-12, a few percent of the 2 kHz RK4 error (~2e-10), so the ratio measures quadsim,
    not scipy."""
    t = np.array([t for t, _ in COMMANDS] + [DURATION])
    a = reference(t, tol=1e-13)[-1]
    b = reference(t)[-1]
    diff = float(np.abs(a - b).max())
    print(f"DOP853 tol 1e-13 vs 3e-14: {diff:.3e}")
    assert diff < 1e-11
    assert abs(sqrt(float(np.sum(b[3:7] ** 2))) - 1.0) < 1e-11
