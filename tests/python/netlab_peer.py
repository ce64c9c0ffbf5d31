"""The Python DDS peer of test_node_netfaults, run on the peer host of a netlab link
(``ip netns exec``, own /dev/shm).

    netlab_peer.py --domain D --out RESULT.json [--rate 100] [--reliable-depth 5000]
                   [--best-effort-depth 1000]

It subscribes to ``/quad/pose`` with a reliable reader, ``/quad/imu`` with a best-effort reader
and ``/diagnostics`` (reliable), and streams MODE_RATES hover commands ([9.81, 0, 0, 0]) at
``--rate`` Hz through a best-effort writer, each tagged ``frame_id = str(seq)`` so that the
node's recording tells which arrived. It prints ``{"ready": ...}`` on stdout once both state
readers have data and the command writer is matched, runs until it reads ``stop`` (or EOF) on
stdin, then writes everything it saw to ``--out`` as JSON, all times wall-clock ns
(``time.time_ns()``, the clock the node stamps with in real time):
``pose``/``imu`` (and ``twist``/``odom`` with ``--twist-odom``, reliable): ``[arrival,
header.stamp]`` per sample in arrival order; ``cmd``:
``[seq, sent]``; ``polls``: when each poll of the readers began (a gap is the peer's own
delay); ``diag``: ``[arrival, stamp, failsafe, engagements]``.

Arrival is the time the peer's poll thread (every ``poll_interval``) took the sample: up to
1 ms late by construction.
"""

from __future__ import annotations

import argparse
import json
import os
import select
import subprocess
import sys
import threading
import time

from quadsim_commander.dds_types import (
    MODE_RATES,
    DiagnosticArray_,
    Imu_,
    Odometry_,
    PoseStamped_,
    TwistStamped_,
)

from quadsim_dds.peer import Peer

HOVER = [9.81, 0.0, 0.0, 0.0]


class PeerProcess:
    """This script as a child process of a test: ``start()`` waits for its ready line,
    ``stop()`` tells it to stop and returns what it saw (the ``--out`` JSON); ``kill()`` in a
    ``finally``. ``prefix`` runs it on a netlab host; ``env`` carries ROS_DOMAIN_ID and any
    CYCLONEDDS_URI."""

    def __init__(self, domain: int, workdir, env: dict, prefix=(), args=()):
        here = os.path.dirname(os.path.abspath(__file__))
        self.out = os.path.join(workdir, "peer.json")
        self.stderr_path = os.path.join(workdir, "peer.stderr")
        self.args = [*prefix, sys.executable, os.path.join(here, "netlab_peer.py")]
        self.args += ["--domain", str(domain), "--out", self.out, *args]
        self.env = dict(env, ROS_DOMAIN_ID=str(domain), PYTHONPATH=here)
        self.cwd = here
        self.proc = None

    def stderr(self) -> str:
        with open(self.stderr_path, errors="replace") as f:
            return f.read()

    def start(self) -> dict:
        with open(self.stderr_path, "wb") as err:
            self.proc = subprocess.Popen(
                self.args,
                stdin=subprocess.PIPE,
                stdout=subprocess.PIPE,
                stderr=err,
                env=self.env,
                cwd=self.cwd,
            )
        ready = json.loads(self.proc.stdout.readline() or b"{}")
        assert ready.get("ready"), f"peer not ready: {ready}\n{self.stderr()}"
        return ready

    def stop(self) -> dict:
        self.proc.stdin.write(b"stop\n")
        self.proc.stdin.flush()
        assert self.proc.wait(15) == 0, self.stderr()
        with open(self.out) as f:
            return json.load(f)

    def kill(self) -> None:
        if self.proc is not None and self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait(5)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--domain", type=int, required=True)
    ap.add_argument("--out", required=True)
    ap.add_argument("--rate", type=float, default=100.0)
    ap.add_argument("--reliable-depth", type=int, default=5000)
    ap.add_argument("--best-effort-depth", type=int, default=1000)
    ap.add_argument(
        "--twist-odom", action="store_true", help="also /quad/twist and /quad/odom (reliable)"
    )
    ap.add_argument("--ready-timeout", type=float, default=20.0)
    ap.add_argument("--max-seconds", type=float, default=120.0)
    a = ap.parse_args()
    if os.environ.get("QUADSIM_DDS_ISOLATED") != "1":
        sys.exit("netlab_peer: refusing to open a DDS participant outside tests/isolated")

    # Collector arrival times are time.monotonic(); the node stamps with the wall clock.
    offset_ns = time.time_ns() - time.monotonic_ns()
    peer = Peer(a.domain, poll_interval=0.001)
    pose = peer.subscribe("pose", PoseStamped_, reliable=True, depth=a.reliable_depth)
    imu = peer.subscribe("imu", Imu_, reliable=False, depth=a.best_effort_depth)
    diags = peer.subscribe("/diagnostics", DiagnosticArray_, reliable=True, depth=100)
    extra = {}
    if a.twist_odom:
        for name, ty in (("twist", TwistStamped_), ("odom", Odometry_)):
            extra[name] = peer.subscribe(name, ty, reliable=True, depth=a.reliable_depth)
    writer = peer.command_writer(reliable=False)

    stop = threading.Event()
    sent: list[tuple[int, int]] = []

    def commands() -> None:
        period, seq, t0 = 1.0 / a.rate, 0, time.monotonic()
        while not stop.is_set():
            peer.send(MODE_RATES, HOVER, reliable=False, frame_id=str(seq))
            sent.append((seq, time.time_ns()))
            seq += 1
            stop.wait(max(0.0, t0 + seq * period - time.monotonic()))

    cmd_thread = threading.Thread(target=commands, name="commands", daemon=True)
    cmd_thread.start()

    ok = peer.wait_for(
        lambda: len(pose) > 0 and len(imu) > 0 and len(writer.get_matched_subscriptions()) > 0,
        a.ready_timeout,
    )
    print(json.dumps({"ready": ok, "pose": len(pose), "imu": len(imu)}), flush=True)
    if ok:
        deadline = time.monotonic() + a.max_seconds
        while time.monotonic() < deadline:
            r, _, _ = select.select([sys.stdin], [], [], 0.5)
            if r:
                line = sys.stdin.readline()
                if not line or line.strip() == "stop":
                    break
    stop.set()
    cmd_thread.join(2.0)
    time.sleep(0.3)  # the last samples in flight

    def wall(t: float) -> int:
        return int(t * 1e9) + offset_ns

    def stamp(s) -> int:
        return s.header.stamp.sec * 1_000_000_000 + s.header.stamp.nanosec

    def diag_row(t: float, d) -> list:
        kv = {k.key: k.value for st in d.status for k in st.values}
        return [wall(t), stamp(d), kv.get("failsafe"), kv.get("failsafe engagements")]

    result = {
        "ready": ok,
        "rate": a.rate,
        "reliable_depth": a.reliable_depth,
        "best_effort_depth": a.best_effort_depth,
        "pose": [[wall(t), stamp(s)] for t, s in pose.timed()],
        "imu": [[wall(t), stamp(s)] for t, s in imu.timed()],
        "cmd": sent,
        "diag": [diag_row(t, d) for t, d in diags.timed()],
        "cmd_matched": len(writer.get_matched_subscriptions()),
    }
    result["polls"] = [wall(t) for t in list(peer.poll_starts)]
    for name, c in extra.items():
        result[name] = [[wall(t), stamp(s)] for t, s in c.timed()]
    peer.close()
    with open(a.out, "w") as f:
        json.dump(result, f)
    print(json.dumps({"done": True}), flush=True)


if __name__ == "__main__":
    main()
