"""quadsim_commander: fly a ``quadsim run`` node from Python.

>>> from quadsim_commander import Commander                       # doctest: +SKIP
>>> with Commander.connect("/quad", domain=0, backend="cyclonedds") as c:
...     c.step(10)                          # lockstep: advance 10 ticks (node: -p clock:=lockstep)
...     print(c.state())                    # p, q (w,x,y,z), v (world), ω (body) of that tick
...     c.rates(9.81, 0.0, 0.0, 0.0)        # MODE_RATES: collective m/s², body rates rad/s

Modules:

* :mod:`~quadsim_commander.commander` — :class:`Commander` (connect, send in each mode with
  checks, latest pose/twist/odom/imu/diagnostics, ``wait_for``, ``reset``, lockstep ``step``).
* :mod:`~quadsim_commander.state` — the frozen dataclasses the getters return (SI units, tuples,
  quaternions (w, x, y, z)) and :class:`Mode`.
* :mod:`~quadsim_commander.backend` — the :class:`Backend` interface and its two
  implementations, imported only when used: ``backend_cyclonedds`` (Cyclone DDS Python, no ROS:
  ``pip install 'quadsim-commander[cyclonedds]'``) and ``backend_rclpy`` (rclpy on ROS 2 Jazzy:
  ``[rclpy]``, plus ``quadsim_msgs`` built from the repo's ``msg/``; any RMW).
  ``backend_cyclonedds`` also offers its parts to raw Cyclone DDS peers: the QoS the node
  matches, service clients in the rmw_cyclonedds form, node discovery.
* :mod:`~quadsim_commander.dds_types` — the Cyclone DDS (IDL) mirrors of the messages and
  services the node speaks (``[cyclonedds]``).
* :mod:`~quadsim_commander.control` — a pure cascaded position → attitude → body-rate
  controller for MODE_RATES and reference trajectories (no I/O).
* :mod:`~quadsim_commander.mission` — :func:`fly`: the closed loop, lockstep or real time.
* :mod:`~quadsim_commander.fleet` — :class:`Fleet`: every vehicle found in the graph (one node
  or several, on any hosts), a commander each, and distributed lockstep over their nodes.

Everything that connects opens a DDS participant: run it where that traffic may go.
"""

from .backend import Backend, BackendUnavailable, rclpy_available
from .commander import Commander, CommandLimits, connect, validate_command
from .control import (
    Gains,
    PositionController,
    RatesCommand,
    Segment,
    Setpoint,
    Trajectory,
    hover_trajectory,
    position_control,
    square_corners,
    square_trajectory,
)
from .fleet import Fleet, VehicleInfo, discover
from .mission import FlightLog, Sample, fly, is_landed
from .state import Imu, Mode, Odometry, Pose, SentCommand, State, Twist, euler

__all__ = [
    "Backend",
    "BackendUnavailable",
    "CommandLimits",
    "Commander",
    "Fleet",
    "FlightLog",
    "Gains",
    "Imu",
    "Mode",
    "Odometry",
    "Pose",
    "PositionController",
    "RatesCommand",
    "Sample",
    "Segment",
    "SentCommand",
    "Setpoint",
    "State",
    "Trajectory",
    "Twist",
    "VehicleInfo",
    "connect",
    "discover",
    "euler",
    "fly",
    "hover_trajectory",
    "is_landed",
    "position_control",
    "rclpy_available",
    "square_corners",
    "square_trajectory",
    "validate_command",
]
