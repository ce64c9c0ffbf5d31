"""An independent numpy implementation of the seed document's simulation
(/work/shared/seed/000_17803513bc28cff6.txt), written from the document and not from quadsim.

Differences from the document's own script, all of them the ones quadsim's contract asks for:

* ``dt`` is exactly 1 ms (the document's ``np.linspace(0, 10, 10_000)`` gives 10/9999 s);
* inputs come from a command schedule ``[(t, u)]``: the command at time ``t`` takes effect at tick
  ``ceil(t / dt)`` (zero-order hold until the next), tick ``k`` being at ``k · dt``; before the first
  command every input is zero;
* ``n_ticks`` steps produce ``n_ticks + 1`` states (tick 0 included).

Everything else is the seed's: parameters, mixer, dynamics, explicit Euler, renormalizing q.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

# The seed's parameters.
g = 9.81  # [m/s^2] gravity
m = 0.8  # [kg] mass
L = 0.5  # [m] arm length
k = 100.0  # [] thrust / drag ratio
I = np.diag([0.001, 0.001, 0.002])  # inertia matrix
I_inv = np.linalg.inv(I)

DT_NS = 1_000_000  # 1 ms, exactly
DT = DT_NS * 1e-9


def rot_vec_by_quat(q: NDArray, v: NDArray) -> NDArray:
    w = q[0]
    q_vec = q[1:4]
    t = 2.0 * np.cross(q_vec, v)
    return v + w * t + np.cross(q_vec, t)


def quat_mul(p: NDArray, q: NDArray) -> NDArray:
    pw, px, py, pz = p
    qw, qx, qy, qz = q
    return np.array(
        [
            pw * qw - px * qx - py * qy - pz * qz,
            pw * qx + px * qw + py * qz - pz * qy,
            pw * qy - px * qz + py * qw + pz * qx,
            pw * qz + px * qy - py * qx + pz * qw,
        ]
    )


def mixer(u: NDArray) -> NDArray:
    u_c, u_p, u_q, u_r = u
    F_t = u_c * m / 4
    F1 = F_t - u_q / (2 * L) + u_r / (4 * k)
    F2 = F_t + u_p / (2 * L) - u_r / (4 * k)
    F3 = F_t + u_q / (2 * L) + u_r / (4 * k)
    F4 = F_t - u_p / (2 * L) - u_r / (4 * k)
    return np.array([F1, F2, F3, F4])


def dynamics(x: NDArray, u: NDArray) -> NDArray:
    F1, F2, F3, F4 = mixer(u)
    q, v, omega = x[3:7], x[7:10], x[10:13]
    c = np.array([0, 0, (F1 + F2 + F3 + F4) / m])
    tau1, tau2, tau3, tau4 = F1 / k, F2 / k, F3 / k, F4 / k
    Tau = np.array([L * (F2 - F4), L * (F3 - F1), tau1 - tau2 + tau3 - tau4])
    return np.concatenate(
        [
            v,
            0.5 * quat_mul(q, np.array([0, *omega])),
            np.array([0, 0, -g]) + rot_vec_by_quat(q, c),
            I_inv @ (Tau - np.cross(omega, I @ omega)),
        ]
    )


def command_tick(t: float, dt_ns: int = DT_NS) -> int:
    """The first tick at or after ``t`` seconds: ``ceil(t / dt)``, computed on whole nanoseconds
    so that e.g. t = 0.007 s lands on tick 7 and not on 8 (0.007 / 0.001 > 7 in binary floats)."""
    t_ns = round(t * 1e9)
    return -(-t_ns // dt_ns)


def input_schedule(commands: Sequence[tuple[float, Sequence[float]]], n_ticks: int) -> NDArray:
    """``u[k]`` (shape ``(n_ticks, 4)``): the input held over step ``k`` (tick k → k+1)."""
    u = np.zeros((n_ticks, 4))
    for t, cmd in commands:
        start = command_tick(t)
        if start < n_ticks:
            u[start:] = np.asarray(cmd, dtype=np.float64)
    return u


def quaternion_to_euler(q: NDArray) -> tuple[float, float, float]:
    """The seed's (roll φ, pitch θ, yaw ψ) of ``q = [w, x, y, z]`` [rad]."""
    w, qx, qy, qz = q
    phi = np.arctan2(2 * (w * qx + qy * qz), 1 - 2 * (qx**2 + qy**2))
    theta = np.arcsin(2 * (w * qy - qz * qx))
    psi = np.arctan2(2 * (w * qz + qx * qy), 1 - 2 * (qy**2 + qz**2))
    return float(phi), float(theta), float(psi)


def simulate(
    commands: Sequence[tuple[float, Sequence[float]]],
    duration: float = 10.0,
    position: Sequence[float] = (0.0, 0.0, 2.0),
    orientation: Sequence[float] = (1.0, 0.0, 0.0, 0.0),
    velocity: Sequence[float] = (0.0, 0.0, 0.0),
    body_rates: Sequence[float] = (0.0, 0.0, 0.0),
) -> NDArray:
    """The seed's Euler loop at dt = 1 ms from the given initial state (the seed's: 2 m up, level,
    at rest). Returns the states ``x[k]`` at ticks 0..n, shape ``(n + 1, 13)``, layout
    ``[p, q(w,x,y,z), v(world), ω(body)]``."""
    n_ticks = command_tick(duration)
    u = input_schedule(commands, n_ticks)
    x = np.zeros((n_ticks + 1, 13))
    q0 = np.asarray(orientation, dtype=np.float64)
    x[0] = np.concatenate([position, q0 / np.linalg.norm(q0), velocity, body_rates])
    for i in range(n_ticks):
        x[i + 1, :] = x[i, :] + dynamics(x[i], u[i]) * DT
        # Quaternion drifts under Euler integration, so we renormalize it.
        q = x[i + 1, 3:7]
        x[i + 1, 3:7] = q / np.linalg.norm(q)
    return x


# The seed's two published runs, as command schedules (u = [u_c, u_p, u_q, u_r]).
YAW_COMMANDS: list[tuple[float, list[float]]] = [
    (0.0, [9.86, 0, 0, 0]),
    (1.0, [9.86, 0, 0, 10]),
    (2.0, [9.86, 0, 0, 0]),
    (3.0, [9.86, 0, 0, -10]),
    (4.0, [9.86, 0, 0, 0]),
]
ROLL_PITCH_COMMANDS: list[tuple[float, list[float]]] = [
    (0.0, [9.86, 0, 0, 0]),
    (1.0, [9.86, 1e-3, 1e-3, 0]),
    (1.2, [9.86, 0, 0, 0]),
    (1.4, [9.86, -1e-3, -1e-3, 0]),
    (1.6, [9.86, 0, 0, 0]),
]
