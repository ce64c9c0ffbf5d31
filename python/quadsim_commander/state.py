"""The commander's view of the node's state topics and commands: small frozen dataclasses in SI
units, built from either backend's messages.

Vectors are plain tuples of floats (``Vec3``) and quaternions are ``(w, x, y, z)`` tuples
(``Quat``, body → world, the order docs/model.md and the core use; geometry_msgs orders
its fields ``x, y, z, w``). Nothing here needs numpy: ``numpy.asarray(pose.position)`` works when
you want an array. Stamps are integer nanoseconds on the node's clock (sim time from 0 in the
lockstep and fast clock modes, wall-clock epoch time in realtime); ``.t`` gives seconds.

Frames (docs/model.md and docs/recordings.md; REP-103/105/145): world ENU z-up, body FLU.

* :class:`Pose` — ``/<ns>/pose``: position (world), orientation.
* :class:`Twist` — ``/<ns>/twist``: linear velocity (world) and ω rotated into world.
* :class:`Odometry` — ``/<ns>/odom``: pose in world, twist in ``base_link`` (body).
* :class:`Imu` — ``/<ns>/imu``: orientation, ω (body, with noise), specific force (body, with
  noise; +9.81 m/s² along +z at rest or in hover).
* :class:`State` — the controller's state ``p, q, v (world), ω (body)``, from one odometry
  message (so every field is of the same tick).

The ``*_from_msg`` functions read messages by attribute name only (``msg.header.stamp.sec``,
``msg.pose.position.x``, ...), which the Cyclone DDS mirrors
(:mod:`quadsim_commander.dds_types`) and the rclpy message classes share, so both backends use
them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum
from typing import Any

Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]  # (w, x, y, z)


class Mode(IntEnum):
    """``quadsim_msgs/msg/Command`` modes (``msg/msg/Command.msg``)."""

    RATES = 0  # u = [collective thrust m/s², roll rate, pitch rate, yaw rate rad/s (body)]
    MIXER = 1  # u = [u_c m/s², u_p N·m, u_q N·m, u_r N·m·k²]: the seed's mixer inputs
    MOTORS = 2  # u = [F1, F2, F3, F4] N (front, left, back, right)


def _stamp(msg: Any) -> int:
    s = msg.header.stamp
    return int(s.sec) * 1_000_000_000 + int(s.nanosec)


def _v3(v: Any) -> Vec3:
    return (float(v.x), float(v.y), float(v.z))


def _q(q: Any) -> Quat:
    return (float(q.w), float(q.x), float(q.y), float(q.z))


def rotate(q: Quat, v: Vec3) -> Vec3:
    """``R(q) v``: a body vector in world coordinates (q = (w, x, y, z), body → world)."""
    w, x, y, z = q
    vx, vy, vz = v
    # t = 2 q_vec × v;  v' = v + w t + q_vec × t
    tx = 2.0 * (y * vz - z * vy)
    ty = 2.0 * (z * vx - x * vz)
    tz = 2.0 * (x * vy - y * vx)
    return (
        vx + w * tx + (y * tz - z * ty),
        vy + w * ty + (z * tx - x * tz),
        vz + w * tz + (x * ty - y * tx),
    )


def rotate_inverse(q: Quat, v: Vec3) -> Vec3:
    """``R(q)ᵀ v``: a world vector in body coordinates."""
    w, x, y, z = q
    return rotate((w, -x, -y, -z), v)


def euler(q: Quat) -> Vec3:
    """(roll, pitch, yaw) in rad, ZYX convention (as ``quadsim plot`` draws them)."""
    w, x, y, z = q
    roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2.0 * (w * y - z * x))))
    yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return (roll, pitch, yaw)


@dataclass(frozen=True, slots=True)
class _Stamped:
    """A message's ``header.stamp`` [ns] (the node's clock: sim time from 0 in lockstep and fast
    modes, wall-clock epoch time in realtime)."""

    stamp_ns: int

    @property
    def t(self) -> float:
        """The stamp in seconds."""
        return self.stamp_ns * 1e-9


@dataclass(frozen=True, slots=True)
class Pose(_Stamped):
    """``geometry_msgs/PoseStamped`` in frame ``world``."""

    position: Vec3
    orientation: Quat


@dataclass(frozen=True, slots=True)
class Twist(_Stamped):
    """``geometry_msgs/TwistStamped`` in frame ``world``: v and ω, both in world coordinates."""

    linear: Vec3
    angular: Vec3


@dataclass(frozen=True, slots=True)
class Imu(_Stamped):
    """``sensor_msgs/Imu`` in frame ``base_link``: ω [rad/s] and specific force [m/s²], body."""

    orientation: Quat
    angular_velocity: Vec3
    linear_acceleration: Vec3


@dataclass(frozen=True, slots=True)
class State(_Stamped):
    """What a controller needs, all of one tick: p [m] and v [m/s] in world, q (w, x, y, z)
    body → world, ω [rad/s] in body."""

    position: Vec3
    orientation: Quat
    velocity: Vec3
    body_rates: Vec3


@dataclass(frozen=True, slots=True)
class Odometry(_Stamped):
    """``nav_msgs/Odometry``: pose in ``world``, twist in ``base_link`` (REP-105: linear and
    angular velocity in body coordinates)."""

    position: Vec3
    orientation: Quat
    linear: Vec3
    angular: Vec3

    def state(self) -> State:
        """The :class:`State` of this message (v rotated into world)."""
        return State(
            self.stamp_ns,
            self.position,
            self.orientation,
            rotate(self.orientation, self.linear),
            self.angular,
        )


@dataclass(frozen=True, slots=True)
class SentCommand:
    """A command as the commander sent it (``stamp_ns`` is its header stamp)."""

    stamp_ns: int
    mode: int
    u: tuple[float, float, float, float]
    frame_id: str = ""


def pose_from_msg(m: Any) -> Pose:
    return Pose(_stamp(m), _v3(m.pose.position), _q(m.pose.orientation))


def twist_from_msg(m: Any) -> Twist:
    return Twist(_stamp(m), _v3(m.twist.linear), _v3(m.twist.angular))


def odom_from_msg(m: Any) -> Odometry:
    return Odometry(
        _stamp(m),
        _v3(m.pose.pose.position),
        _q(m.pose.pose.orientation),
        _v3(m.twist.twist.linear),
        _v3(m.twist.twist.angular),
    )


def imu_from_msg(m: Any) -> Imu:
    return Imu(_stamp(m), _q(m.orientation), _v3(m.angular_velocity), _v3(m.linear_acceleration))


def diagnostics_from_msg(m: Any) -> dict[str, str]:
    """The key/value pairs of the node's DiagnosticStatus (the first one whose hardware_id is
    ``quadsim``, else the first), plus ``level``, ``name`` and ``message``."""
    if not m.status:
        return {}
    st = next((s for s in m.status if s.hardware_id == "quadsim"), m.status[0])
    level = st.level
    if isinstance(level, (bytes, bytearray)):  # rclpy maps `byte` to a 1-byte bytes object
        level = level[0]
    out = {kv.key: kv.value for kv in st.values}
    out.update(level=str(int(level)), name=st.name, message=st.message)
    return out


CONVERT = {
    "pose": pose_from_msg,
    "twist": twist_from_msg,
    "odom": odom_from_msg,
    "imu": imu_from_msg,
}
"""State topic (relative name) → converter."""
