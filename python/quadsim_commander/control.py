"""A cascaded position controller for MODE_RATES, and reference trajectories. Pure: no I/O, no
clock, no numpy; every function takes the state and returns a command.

Cascade (world ENU z-up, body FLU, q = (w, x, y, z) body → world, as in docs/model.md):

1. **Position PD** with acceleration feed-forward:
   ``a = a_ref + Kp (p_ref − p) + Kd (v_ref − v)``; the wanted specific force is
   ``f = a + g ẑ``, its vertical part kept ≥ ``min_vertical`` and its tilt limited to
   ``max_tilt`` (the horizontal part is scaled down, altitude has priority).
2. **Thrust and attitude**: collective ``c = f · z_b`` (the projection on the current body z
   axis, m/s²) clamped to ``[thrust_min, thrust_max]``; desired attitude: body z along ``f``,
   heading ``yaw_ref`` in Mellinger & Kumar's sense (body y ⊥ ``(cos ψ, sin ψ, 0)``; equal to
   the ZYX yaw when level).
3. **Attitude P → body rates**: ``q_e = q⁻¹ ⊗ q_des`` (shortest way), ``ω_cmd = 2 K ∘ q_e.xyz``
   with ``K = (k_att, k_att, k_yaw)``, each rate clamped to ``max_rate``.

The node closes the innermost loop: its rate controller ``τ = I K_r (ω_cmd − ω) + ω × Iω``
(``rate_controller.gains``, 20/20/10 1/s by default) and the mixer. The defaults below are for
the seed's airframe and the default config (motor limits 0–4 N: at most 20 m/s² collective);
the attitude loop (8 1/s) sits well inside the rate loop, the position loops (≈ 2–3 rad/s) well
inside the attitude loop. Run it at 100–200 Hz of sim time.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

from .state import Quat, State, Vec3, rotate

# ---- small vector / quaternion helpers (tuples) ---------------------------------------------


def add(a: Vec3, b: Vec3) -> Vec3:
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2])


def sub(a: Vec3, b: Vec3) -> Vec3:
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


def scale(a: Vec3, k: float) -> Vec3:
    return (a[0] * k, a[1] * k, a[2] * k)


def dot(a: Vec3, b: Vec3) -> float:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def cross(a: Vec3, b: Vec3) -> Vec3:
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def norm(a: Sequence[float]) -> float:
    return math.sqrt(sum(x * x for x in a))


def normalize(a: Vec3) -> Vec3:
    n = norm(a)
    if n == 0.0:
        raise ValueError("cannot normalize a zero vector")
    return scale(a, 1.0 / n)


def distance(a: Vec3, b: Vec3) -> float:
    return norm(sub(a, b))


def quat_mul(a: Quat, b: Quat) -> Quat:
    """Hamilton product ``a ⊗ b`` of (w, x, y, z) quaternions."""
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return (
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    )


def quat_conj(q: Quat) -> Quat:
    return (q[0], -q[1], -q[2], -q[3])


def quat_from_axes(x: Vec3, y: Vec3, z: Vec3) -> Quat:
    """The rotation whose matrix has columns ``x, y, z`` (orthonormal, right-handed)."""
    m00, m10, m20 = x
    m01, m11, m21 = y
    m02, m12, m22 = z
    tr = m00 + m11 + m22
    if tr > 0.0:
        s = 2.0 * math.sqrt(tr + 1.0)
        q = (0.25 * s, (m21 - m12) / s, (m02 - m20) / s, (m10 - m01) / s)
    elif m00 > m11 and m00 > m22:
        s = 2.0 * math.sqrt(1.0 + m00 - m11 - m22)
        q = ((m21 - m12) / s, 0.25 * s, (m01 + m10) / s, (m02 + m20) / s)
    elif m11 > m22:
        s = 2.0 * math.sqrt(1.0 + m11 - m00 - m22)
        q = ((m02 - m20) / s, (m01 + m10) / s, 0.25 * s, (m12 + m21) / s)
    else:
        s = 2.0 * math.sqrt(1.0 + m22 - m00 - m11)
        q = ((m10 - m01) / s, (m02 + m20) / s, (m12 + m21) / s, 0.25 * s)
    n = norm(q)
    return (q[0] / n, q[1] / n, q[2] / n, q[3] / n)


def quat_from_yaw(yaw: float) -> Quat:
    return (math.cos(yaw / 2.0), 0.0, 0.0, math.sin(yaw / 2.0))


def _clamp(x: float, lo: float, hi: float) -> float:
    return lo if x < lo else min(x, hi)


# ---- the controller --------------------------------------------------------------------------


@dataclass(frozen=True)
class Setpoint:
    """Where to be: position [m], velocity [m/s] and acceleration [m/s²] (world), yaw [rad]."""

    position: Vec3
    velocity: Vec3 = (0.0, 0.0, 0.0)
    acceleration: Vec3 = (0.0, 0.0, 0.0)
    yaw: float = 0.0


@dataclass(frozen=True)
class Gains:
    """Gains and limits of :func:`position_control` (see the module docstring)."""

    kp_xy: float = 4.0  # 1/s²
    kd_xy: float = 3.5  # 1/s
    kp_z: float = 8.0  # 1/s²
    kd_z: float = 5.0  # 1/s
    k_att: float = 8.0  # 1/s, roll/pitch
    k_yaw: float = 3.0  # 1/s
    max_tilt: float = math.radians(35.0)  # rad
    max_rate: float = 6.0  # rad/s, each axis
    min_vertical: float = 2.0  # m/s², least vertical specific force asked for
    thrust_min: float = 0.5  # m/s², collective
    thrust_max: float = 18.0  # m/s², collective (the default motors give at most 20)
    gravity: float = 9.81  # m/s²


@dataclass(frozen=True)
class RatesCommand:
    """A MODE_RATES command: collective thrust [m/s²] and body rates [rad/s]."""

    thrust: float
    wx: float
    wy: float
    wz: float

    def as_tuple(self) -> tuple[float, float, float, float]:
        return (self.thrust, self.wx, self.wy, self.wz)


def desired_attitude(f: Vec3, yaw: float) -> Quat:
    """The attitude whose body z axis is along ``f`` and whose heading is ``yaw``."""
    z = normalize(f)
    x_c = (math.cos(yaw), math.sin(yaw), 0.0)
    y = cross(z, x_c)
    if norm(y) < 1e-6:  # f horizontal along the heading (never with the tilt limit)
        y = (-math.sin(yaw), math.cos(yaw), 0.0)
    y = normalize(y)
    x = cross(y, z)
    return quat_from_axes(x, y, z)


def attitude_rates(q: Quat, q_des: Quat, gains: Gains) -> Vec3:
    """Body rates [rad/s] that turn ``q`` towards ``q_des`` (P on the quaternion error)."""
    e = quat_mul(quat_conj(q), q_des)
    if e[0] < 0.0:
        e = (-e[0], -e[1], -e[2], -e[3])
    r = gains.max_rate
    return (
        _clamp(2.0 * gains.k_att * e[1], -r, r),
        _clamp(2.0 * gains.k_att * e[2], -r, r),
        _clamp(2.0 * gains.k_yaw * e[3], -r, r),
    )


def specific_force(state: State, sp: Setpoint, gains: Gains) -> Vec3:
    """The world-frame specific force the position loop asks for, after the tilt limit."""
    ep = sub(sp.position, state.position)
    ev = sub(sp.velocity, state.velocity)
    a = (
        sp.acceleration[0] + gains.kp_xy * ep[0] + gains.kd_xy * ev[0],
        sp.acceleration[1] + gains.kp_xy * ep[1] + gains.kd_xy * ev[1],
        sp.acceleration[2] + gains.kp_z * ep[2] + gains.kd_z * ev[2],
    )
    fz = max(a[2] + gains.gravity, gains.min_vertical)
    h = math.hypot(a[0], a[1])
    h_max = fz * math.tan(gains.max_tilt)
    k = h_max / h if h > h_max else 1.0
    return (a[0] * k, a[1] * k, fz)


def position_control(state: State, sp: Setpoint, gains: Gains = Gains()) -> RatesCommand:
    """One step of the cascade: state and setpoint in, a MODE_RATES command out."""
    f = specific_force(state, sp, gains)
    q_des = desired_attitude(f, sp.yaw)
    z_b = rotate(state.orientation, (0.0, 0.0, 1.0))
    thrust = _clamp(dot(f, z_b), gains.thrust_min, gains.thrust_max)
    wx, wy, wz = attitude_rates(state.orientation, q_des, gains)
    return RatesCommand(thrust, wx, wy, wz)


@dataclass
class PositionController:
    """:func:`position_control` with its gains, counting its updates."""

    gains: Gains = field(default_factory=Gains)
    updates: int = 0

    def update(self, state: State, sp: Setpoint) -> RatesCommand:
        self.updates += 1
        return position_control(state, sp, self.gains)


# ---- reference trajectories --------------------------------------------------------------------


def min_jerk(p0: Vec3, p1: Vec3, duration: float, t: float) -> tuple[Vec3, Vec3, Vec3]:
    """Minimum-jerk move from rest at ``p0`` to rest at ``p1`` in ``duration`` s: (p, v, a) at
    ``t`` (clamped to the move)."""
    if duration <= 0.0:
        raise ValueError(f"duration must be > 0 (got {duration})")
    s = _clamp(t / duration, 0.0, 1.0)
    pos = 10 * s**3 - 15 * s**4 + 6 * s**5
    vel = (30 * s**2 - 60 * s**3 + 30 * s**4) / duration
    acc = (60 * s - 180 * s**2 + 120 * s**3) / duration**2
    d = sub(p1, p0)
    return add(p0, scale(d, pos)), scale(d, vel), scale(d, acc)


@dataclass(frozen=True)
class Segment:
    """One piece of a :class:`Trajectory`: a minimum-jerk move ``start → end`` (a hold when
    they are equal), or with ``velocity`` a constant-velocity ramp from ``start``."""

    start: Vec3
    end: Vec3
    duration: float
    yaw: float = 0.0
    label: str = ""
    velocity: Vec3 | None = None

    def sample(self, t: float) -> Setpoint:
        if self.velocity is not None:
            tt = _clamp(t, 0.0, self.duration)
            return Setpoint(add(self.start, scale(self.velocity, tt)), self.velocity, yaw=self.yaw)
        if self.start == self.end:
            return Setpoint(self.start, yaw=self.yaw)
        p, v, a = min_jerk(self.start, self.end, self.duration, t)
        return Setpoint(p, v, a, self.yaw)


@dataclass(frozen=True)
class Trajectory:
    """Segments flown one after the other; :meth:`sample` at time ``t`` from its start (past
    the end: the last segment's end)."""

    segments: tuple[Segment, ...]

    @property
    def duration(self) -> float:
        return sum(s.duration for s in self.segments)

    def segment_at(self, t: float) -> tuple[int, float]:
        """(index of the segment flown at ``t``, time into it)."""
        for i, s in enumerate(self.segments):
            if t < s.duration or i == len(self.segments) - 1:
                return i, t
            t -= s.duration
        raise ValueError("empty trajectory")

    def sample(self, t: float) -> Setpoint:
        i, tt = self.segment_at(max(0.0, t))
        return self.segments[i].sample(tt)

    def label_at(self, t: float) -> str:
        return self.segments[self.segment_at(max(0.0, t))[0]].label


def hover_trajectory(
    start: Vec3 = (0.0, 0.0, 0.0),
    height: float = 1.5,
    climb: float = 3.0,
    settle: float = 1.0,
    hold: float = 5.0,
    descend: float = 3.0,
    touchdown_speed: float = 0.25,
    touchdown: float = 2.0,
) -> Trajectory:
    """Take off from ``start`` to ``height`` above it, settle, hold, descend to 10 cm and sink
    at ``touchdown_speed`` until below the ground (the mission cuts the motors once landed)."""
    x, y, z0 = start
    top = (x, y, z0 + height)
    low = (x, y, z0 + 0.1)
    return Trajectory(
        (
            Segment(start, top, climb, label="climb"),
            Segment(top, top, settle, label="settle"),
            Segment(top, top, hold, label="hold"),
            Segment(top, low, descend, label="descend"),
            Segment(low, low, touchdown, label="touchdown", velocity=(0.0, 0.0, -touchdown_speed)),
        )
    )


def square_corners(
    origin: Vec3 = (0.0, 0.0, 0.0), altitude: float = 2.0, side: float = 2.0
) -> tuple[Vec3, Vec3, Vec3, Vec3]:
    """The square's corners in flying order, counter-clockwise seen from above, starting one
    side along +x from above ``origin`` and ending back above it."""
    x, y, _ = origin
    return (
        (x + side, y, altitude),
        (x + side, y + side, altitude),
        (x, y + side, altitude),
        (x, y, altitude),
    )


def square_trajectory(
    origin: Vec3 = (0.0, 0.0, 0.0),
    altitude: float = 2.0,
    side: float = 2.0,
    climb: float = 3.0,
    leg: float = 3.0,
    dwell: float = 1.0,
) -> Trajectory:
    """Take off above ``origin`` to ``altitude``, then fly the four corners of
    :func:`square_corners` (a minimum-jerk leg of ``leg`` s each, ``dwell`` s at each corner)."""
    x, y, _ = origin
    above = (x, y, altitude)
    segs = [Segment(origin, above, climb, label="climb"), Segment(above, above, dwell, label="up")]
    prev = above
    for i, c in enumerate(square_corners(origin, altitude, side)):
        segs.append(Segment(prev, c, leg, label=f"leg {i + 1}"))
        segs.append(Segment(c, c, dwell, label=f"corner {i + 1}"))
        prev = c
    return Trajectory(tuple(segs))
