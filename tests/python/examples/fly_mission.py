#!/usr/bin/env python3
"""Fly a closed-loop hover and a waypoint square against a running quadsim node.

Needs the commander package: ``pip install './python[cyclonedds]'`` (or ``[rclpy]``) from the
repo root. The controller (quadsim_commander.control: position PD → attitude → body rates) runs
here, in Python, at ``--control-hz`` and commands the node in MODE_RATES. Missions:

* ``hover``: take off from where the vehicle is, hold 1.5 m for 5 s, land, cut the motors;
* ``square``: take off to 2 m and fly a 2 m square (minimum-jerk legs, 1 s at each corner),
  back above the start; then land.

Run it against a node, in two terminals (same ``ROS_DOMAIN_ID``, same namespace)::

    # terminal 1: the node, in lockstep (time advances only when the commander steps it)
    quadsim run --ros-args -p clock:=lockstep
    # terminal 2
    python3 tests/python/examples/fly_mission.py --lockstep

    # or in real time (the default clock): the loop is paced by the wall clock
    quadsim run
    python3 tests/python/examples/fly_mission.py

Options: ``--namespace /quad`` (the node's, ``-r __ns:=...``), ``--domain N`` (default
``ROS_DOMAIN_ID``), ``--backend auto|cyclonedds|rclpy`` (rclpy needs Jazzy's rclpy and
quadsim_msgs built from msg/; see docs/commander.md; default
``$QUADSIM_COMMANDER_BACKEND``),
``--mission hover|square|both``, ``--control-hz 100``.

With ``--spawn`` the script starts the node itself (``target/release/quadsim`` or
``$QUADSIM_BIN``; ``-p clock:=lockstep`` with ``--lockstep``) and stops it at the end. On this
project's machines DDS traffic must stay in a private network namespace, so run both there, in
one call::

    tests/isolated .venv/bin/python tests/python/examples/fly_mission.py --spawn --lockstep
"""

from __future__ import annotations

import argparse
import math
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from quadsim_commander import (
    Commander,
    FlightLog,
    fly,
    hover_trajectory,
    is_landed,
    square_corners,
    square_trajectory,
)
from quadsim_commander.control import Segment, Trajectory, distance

REPO = Path(__file__).resolve().parents[3]


def spawn_node(args: argparse.Namespace, domain: int) -> subprocess.Popen:
    """Starts ``quadsim run`` on ``domain``/``--namespace`` and waits for its ready line."""
    binary = os.environ.get("QUADSIM_BIN") or str(REPO / "target" / "release" / "quadsim")
    cmd = [binary, "run"]
    cmd += ["--record", args.record] if args.record else ["--no-record"]
    cmd += ["--ros-args", "-r", f"__ns:={args.namespace}"]
    if args.lockstep:
        cmd += ["-p", "clock:=lockstep"]
    # The node's stderr for its lifetime, read back by name (not a with block).
    err = tempfile.NamedTemporaryFile("w+", prefix="quadsim-", suffix=".stderr", delete=False)  # noqa: SIM115
    proc = subprocess.Popen(
        cmd,
        stdout=subprocess.PIPE,
        stderr=err,
        text=True,
        env=dict(os.environ, ROS_DOMAIN_ID=str(domain)),
    )
    deadline = time.monotonic() + 15.0
    while "up on domain" not in Path(err.name).read_text():
        if proc.poll() is not None or time.monotonic() > deadline:
            proc.kill()
            raise SystemExit(f"quadsim run did not come up:\n{Path(err.name).read_text()}")
        time.sleep(0.02)
    print(f"started: {' '.join(cmd)} (ROS_DOMAIN_ID={domain})")
    return proc


def land_and_disarm(c: Commander, lockstep: bool) -> None:
    """Motors off once landed, and let a few ticks pass."""
    c.idle()
    if lockstep:
        c.step(100)
    else:
        time.sleep(0.1)


def report_hover(log: FlightLog, height: float) -> None:
    hold = log.labelled("hold")
    ez = [s.state.position[2] - hold[0].setpoint.position[2] for s in hold]
    rms = math.sqrt(sum(e * e for e in ez) / len(ez))
    print(
        f"hover: held {height} m for {len(hold) / log.control_hz:.1f} s: |z error| max "
        f"{max(map(abs, ez)) * 100:.2f} cm, RMS {rms * 100:.2f} cm; landed: "
        f"{log.stopped_by == 'until'}"
    )


def report_square(log: FlightLog, corners) -> None:
    t_prev = -1.0
    for i, c in enumerate(corners):
        after = [s for s in log.samples if s.t > t_prev]
        best = min(after, key=lambda s: distance(s.state.position, c))
        t_prev = best.t
        d = distance(best.state.position, c)
        print(f"square: corner {i + 1} {c}: closest {d * 100:.2f} cm at t = {best.t:.2f} s")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--namespace", default="/quad", help="the node's namespace (default /quad)")
    ap.add_argument("--domain", type=int, default=None, help="DDS domain (default ROS_DOMAIN_ID)")
    ap.add_argument(
        "--backend",
        default=os.environ.get("QUADSIM_COMMANDER_BACKEND", "auto"),
        choices=("auto", "cyclonedds", "rclpy"),
        help="default $QUADSIM_COMMANDER_BACKEND, else auto (rclpy where importable)",
    )
    ap.add_argument(
        "--connect-timeout", type=float, default=30.0, help="seconds to wait for the node"
    )
    ap.add_argument(
        "--lockstep", action="store_true", help="the node runs with clock: lockstep; step it"
    )
    ap.add_argument("--mission", default="both", choices=("hover", "square", "both"))
    ap.add_argument("--control-hz", type=float, default=100.0, help="controller rate (sim time)")
    ap.add_argument("--spawn", action="store_true", help="start (and stop) the node here")
    ap.add_argument("--record", default=None, help="with --spawn: the node's --record PATH")
    args = ap.parse_args(argv)

    domain = args.domain
    if domain is None:
        domain = int(os.environ.get("ROS_DOMAIN_ID", "0") or 0)
    node = spawn_node(args, domain) if args.spawn else None
    failures = 0
    try:
        with Commander.connect(
            args.namespace, domain=domain, backend=args.backend, timeout=args.connect_timeout
        ) as c:
            print(f"connected: {c}")
            if args.lockstep:
                c.step(1)
            else:
                c.wait_for(c.state, 5.0, what="the first odometry message")
            s = c.state()
            start = (s.position[0], s.position[1], s.position[2])

            def touched_down(state, t, label):
                return label == "touchdown" and is_landed(state)

            if args.mission in ("hover", "both"):
                log = fly(
                    c,
                    hover_trajectory(start=start, height=1.5),
                    control_hz=args.control_hz,
                    lockstep=args.lockstep,
                    until=touched_down,
                )
                land_and_disarm(c, args.lockstep)
                report_hover(log, 1.5)
                failures += log.stopped_by != "until"
                print(f"hover: {log.sim_s:.1f} s flown in {log.wall_s:.1f} s wall")
                s = c.state()
                start = (s.position[0], s.position[1], s.position[2])
            if args.mission in ("square", "both"):
                sq = square_trajectory(origin=start, altitude=start[2] + 2.0, side=2.0)
                down = Trajectory(
                    (
                        Segment(sq.segments[-1].end, (start[0], start[1], start[2] + 0.1), 3.0),
                        Segment(
                            (start[0], start[1], start[2] + 0.1),
                            (start[0], start[1], start[2] + 0.1),
                            2.0,
                            label="touchdown",
                            velocity=(0.0, 0.0, -0.25),
                        ),
                    )
                )
                log = fly(c, sq, control_hz=args.control_hz, lockstep=args.lockstep)
                report_square(log, square_corners(start, start[2] + 2.0, 2.0))
                print(f"square: {log.sim_s:.1f} s flown in {log.wall_s:.1f} s wall")
                landing = fly(
                    c, down, control_hz=args.control_hz, lockstep=args.lockstep, until=touched_down
                )
                land_and_disarm(c, args.lockstep)
                failures += landing.stopped_by != "until"
                print(f"square: landed: {landing.stopped_by == 'until'}")
    finally:
        if node is not None:
            node.send_signal(signal.SIGINT)
            out, _ = node.communicate(timeout=10)
            print(out.strip())
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
