"""Flying a :class:`~quadsim_commander.control.Trajectory` with a Commander: the closed loop.

:func:`fly` runs the controller at ``control_hz`` of the node's clock:

* **lockstep** (``lockstep=True``; the node runs with ``clock: lockstep``): read the state of
  the current tick, compute, send the command (stamped with that tick), ``step(n)`` with
  ``n = rate_hz / control_hz`` ticks, repeat. The command applies from the tick it was computed
  at, so the loop has no transport delay at all and the run is deterministic.
* **realtime**: the same, paced by the wall clock (``time.sleep`` to absolute deadlines), with
  whatever DDS latency there is (about a millisecond here).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

from .commander import Commander
from .control import PositionController, RatesCommand, Setpoint, Trajectory
from .state import State


@dataclass(frozen=True)
class Sample:
    """One control update: time since the mission started [s, node clock], the node tick
    (lockstep) or None, the state used, the setpoint and the command sent."""

    t: float
    tick: int | None
    state: State
    setpoint: Setpoint
    command: RatesCommand
    label: str


@dataclass
class FlightLog:
    """What :func:`fly` did."""

    samples: list[Sample] = field(default_factory=list)
    control_hz: float = 0.0
    ticks_per_update: int | None = None
    wall_s: float = 0.0
    stopped_by: str = ""  # "until" or "end"
    start_stamp_ns: int = 0

    def labelled(self, label: str) -> list[Sample]:
        return [s for s in self.samples if s.label == label]

    @property
    def sim_s(self) -> float:
        return self.samples[-1].t if self.samples else 0.0


def is_landed(s: State, ground_z: float = 0.0) -> bool:
    """On a ground plane at ``ground_z``, the node holds a landed vehicle at exactly that height
    with zero velocity and body rates (it has no ``landed`` topic; this is how it shows)."""
    return (
        s.position[2] <= ground_z
        and all(v == 0.0 for v in s.velocity)
        and all(w == 0.0 for w in s.body_rates)
    )


def fly(
    commander: Commander,
    trajectory: Trajectory,
    controller: PositionController | None = None,
    control_hz: float = 100.0,
    lockstep: bool = True,
    until: Callable[[State, float, str], bool] | None = None,
    extra: float = 0.0,
    on_sample: Callable[[Sample], None] | None = None,
) -> FlightLog:
    """Flies ``trajectory`` (its time 0 = the first state read) until its end + ``extra`` s,
    or until ``until(state, t, label)`` is true. Returns the log of every update."""
    controller = controller or PositionController()
    log = FlightLog(control_hz=control_hz)
    wall0 = time.monotonic()
    if lockstep:
        per = 1e9 / commander.period_ns / control_hz
        n = round(per)
        if n < 1 or abs(per - n) > 1e-9:
            raise ValueError(
                f"control_hz {control_hz} must divide the node's rate "
                f"{1e9 / commander.period_ns:g} Hz"
            )
        log.ticks_per_update = n
        if commander.tick is None or commander.state() is None:
            commander.step(1)  # a state to start from (one tick under the held command)
    else:
        commander.wait_for(commander.state, timeout=5.0, what="a first odometry message")
        n = 0
    s = commander.state()
    assert s is not None
    t0 = s.stamp_ns
    log.start_stamp_ns = t0
    k = 0
    while True:
        t = (s.stamp_ns - t0) * 1e-9
        label = trajectory.label_at(t)
        if until is not None and until(s, t, label):
            log.stopped_by = "until"
            break
        if t > trajectory.duration + extra + 1e-9:
            log.stopped_by = "end"
            break
        sp = trajectory.sample(t)
        cmd = controller.update(s, sp)
        commander.rates(*cmd.as_tuple())
        sample = Sample(t, commander.tick if lockstep else None, s, sp, cmd, label)
        log.samples.append(sample)
        if on_sample is not None:
            on_sample(sample)
        k += 1
        if lockstep:
            commander.step(n)
        else:
            time.sleep(max(0.0, wall0 + k / control_hz - time.monotonic()))
        s = commander.state()
        assert s is not None
    log.wall_s = time.monotonic() - wall0
    return log
