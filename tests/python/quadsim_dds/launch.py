"""Starting and stopping a ``quadsim run`` node as a subprocess, and reading its exit summary.

The node opens a DDS participant on ``ROS_DOMAIN_ID``: start it only where that traffic may go
(the test suite runs inside ``tests/isolated``).
"""

import os
import re
import signal as _signal
import subprocess
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

READY = re.compile(r"INFO\s+quadsim\] node (?P<node>\S+) up on domain (?P<domain>\d+)")


@dataclass
class RunSummary:
    """The exit summary of ``quadsim run`` (stdout)."""

    ticks: int
    accepted: int
    rejected: int
    failsafe_engaged: int
    resets: int
    recorded: int | None
    record_path: str | None
    per_topic: dict[str, int]
    text: str


_TICKS = re.compile(r"^quadsim run: (\d+) ticks", re.MULTILINE)
_CMDS = re.compile(
    r"commands: (\d+) accepted, (\d+) rejected; failsafe engaged (\d+) times; (\d+) resets"
)
_REC = re.compile(r"recorded (\d+) messages to (.+?): (.*)$", re.MULTILINE)


def parse_run_summary(stdout: str) -> RunSummary:
    """Parses the exit summary; asserts (with the text) when a line is missing."""
    t, c = _TICKS.search(stdout), _CMDS.search(stdout)
    assert t and c, f"no `quadsim run` exit summary in stdout:\n{stdout}"
    r = _REC.search(stdout)
    per_topic: dict[str, int] = {}
    if r:
        for item in r.group(3).split(", "):
            topic, n = item.rsplit(" ", 1)
            per_topic[topic] = int(n)
    return RunSummary(
        ticks=int(t.group(1)),
        accepted=int(c.group(1)),
        rejected=int(c.group(2)),
        failsafe_engaged=int(c.group(3)),
        resets=int(c.group(4)),
        recorded=int(r.group(1)) if r else None,
        record_path=r.group(2) if r else None,
        per_topic=per_topic,
        text=stdout,
    )


def params_args(params: Mapping[str, object]) -> list[str]:
    """``{"clock": "lockstep", "initial_state.position": [0, 0, 2]}`` -> ``-p key:=value`` args
    (values in YAML flow form)."""
    out: list[str] = []
    for k, v in params.items():
        if isinstance(v, bool):
            text = "true" if v else "false"
        elif isinstance(v, (list, tuple)):
            text = (
                "["
                + ",".join(repr(float(x)) if isinstance(x, (int, float)) else str(x) for x in v)
                + "]"
            )
        else:
            text = str(v)
        out += ["-p", f"{k}:={text}"]
    return out


class NodeProcess:
    """One ``quadsim run`` subprocess. stdout/stderr go to files in ``workdir``."""

    def __init__(
        self,
        binary: Path,
        domain_id: int,
        workdir: Path,
        params: Mapping[str, object] = {},
        record: Path | None = None,
        extra_args: Sequence[str] = (),
        ros_args: Sequence[str] = (),
        name: str = "node",
        prefix: Sequence[str] = (),
    ):
        """``prefix`` goes before the binary (e.g. ``ip netns exec NS``: it must exec the node,
        so that signals reach it)."""
        self.domain_id = domain_id
        self.record = record
        args = [*prefix, str(binary), "run", *extra_args]
        args += ["--output", str(record)] if record is not None else ["--no-record"]
        ros = [*ros_args, *params_args(params)]
        if ros:
            args += ["--ros-args", *ros]
        self.args = args
        workdir.mkdir(parents=True, exist_ok=True)
        self.stdout_path = workdir / f"{name}.stdout"
        self.stderr_path = workdir / f"{name}.stderr"
        self.proc: subprocess.Popen | None = None
        self.workdir = workdir

    def start(self, timeout: float = 15.0) -> "NodeProcess":
        """Starts the node and waits for its "up on domain" line (DDS ready)."""
        env = dict(os.environ, ROS_DOMAIN_ID=str(self.domain_id))
        with open(self.stdout_path, "wb") as out, open(self.stderr_path, "wb") as err:
            self.proc = subprocess.Popen(
                self.args, stdout=out, stderr=err, env=env, cwd=self.workdir
            )
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if READY.search(self.stderr()):
                return self
            if self.proc.poll() is not None:
                rc = self.proc.returncode
                raise AssertionError(f"quadsim run exited {rc} early\n{self.describe()}")
            time.sleep(0.01)
        raise AssertionError(
            f"quadsim run: no 'up on domain' line in {timeout} s\n{self.describe()}"
        )

    def stdout(self) -> str:
        return self.stdout_path.read_text(errors="replace") if self.stdout_path.exists() else ""

    def stderr(self) -> str:
        return self.stderr_path.read_text(errors="replace") if self.stderr_path.exists() else ""

    def describe(self) -> str:
        """Command line and output, for assertion messages."""
        return (
            f"$ ROS_DOMAIN_ID={self.domain_id} {' '.join(self.args)}\n"
            f"--- stdout\n{self.stdout()}\n--- stderr (tail)\n{self.stderr()[-4000:]}"
        )

    def running(self) -> bool:
        return self.proc is not None and self.proc.poll() is None

    def send_signal(self, sig: int) -> None:
        assert self.proc is not None
        self.proc.send_signal(sig)

    def stop(self, sig: int = _signal.SIGINT, timeout: float = 2.0) -> RunSummary:
        """Sends ``sig`` and asserts a clean exit (code 0) within ``timeout`` s; returns the
        parsed exit summary."""
        assert self.proc is not None, "node not started"
        t0 = time.monotonic()
        self.proc.send_signal(sig)
        try:
            rc = self.proc.wait(timeout)
        except subprocess.TimeoutExpired:
            self.kill()
            raise AssertionError(
                f"quadsim run did not exit within {timeout} s of signal {sig}\n{self.describe()}"
            )
        self.exit_seconds = time.monotonic() - t0
        assert rc == 0, f"quadsim run exited {rc} after signal {sig}\n{self.describe()}"
        return parse_run_summary(self.stdout())

    def wait(self, timeout: float) -> RunSummary:
        """Waits for the node to end by itself (``--duration``) with exit code 0."""
        assert self.proc is not None
        rc = self.proc.wait(timeout)
        assert rc == 0, f"quadsim run exited {rc}\n{self.describe()}"
        return parse_run_summary(self.stdout())

    def kill(self) -> None:
        """SIGKILL (no cleanup), then reap."""
        if self.running():
            self.proc.kill()  # type: ignore[union-attr]
            self.proc.wait(5)  # type: ignore[union-attr]
