"""The commander of the multi-host fleet test (``test_fleet_hosts.py``), run on its own host:
discovers the fleet with :class:`quadsim_commander.Fleet`, flies every vehicle to its own hover
point (its spawn point, ``1 + 0.1 i`` m up) in distributed lockstep, and prints one JSON line:
the vehicles, their nodes and every vehicle's final state (floats as ``repr`` strings, so that
two runs compare bit for bit)."""

from __future__ import annotations

import argparse
import json
import time

from quadsim_commander import Fleet, PositionController, Setpoint


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--expect", type=int, required=True)
    ap.add_argument("--ticks", type=int, default=3000)
    ap.add_argument(
        "--realtime",
        type=float,
        default=0.0,
        help="fly in real time for this many seconds (a command each 10 ms) instead of lockstep",
    )
    a = ap.parse_args()
    with Fleet.connect(expect=a.expect, timeout=30.0) as fleet:
        t0 = time.monotonic()
        if a.realtime:
            for _, c in fleet:
                c.wait_for(lambda c=c: c.state() is not None, 10.0, what="a first state")
        else:
            fleet.step(1)
        start = {n: c.state() for n, c in fleet}
        targets = {
            n: Setpoint(position=(s.position[0], s.position[1], 1.0 + 0.1 * i))
            for i, (n, s) in enumerate(sorted(start.items()))
        }
        ctrl = {n: PositionController() for n in fleet.vehicles}
        if a.realtime:
            end = time.monotonic() + a.realtime
            while time.monotonic() < end:
                for n, c in fleet:
                    c.rates(*ctrl[n].update(c.state(), targets[n]).as_tuple())
                time.sleep(0.01)
        for _ in range(0 if a.realtime else a.ticks):
            for n, c in fleet:
                cmd = ctrl[n].update(c.state(), targets[n])
                c.rates(*cmd.as_tuple())
            fleet.step(1)
        took = time.monotonic() - t0
        final = {n: c.state() for n, c in fleet}
        print(
            json.dumps(
                {
                    "vehicles": fleet.vehicles,
                    "nodes": {n: fleet.node_of[n] for n in fleet.vehicles},
                    "tick": fleet.tick,
                    "targets": {n: list(t.position) for n, t in targets.items()},
                    "final": {
                        n: [repr(x) for x in (*s.position, *s.orientation, *s.velocity)]
                        for n, s in final.items()
                    },
                    "seconds": took,
                }
            ),
            flush=True,
        )


if __name__ == "__main__":
    main()
