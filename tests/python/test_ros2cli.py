"""Jazzy's own ``ros2`` command (ros2cli) against the node: every ``ros2`` line of the ```sh
blocks of README.md and docs/*.md, run verbatim, and the commands a person types at any ROS
node (node, topic, service, param, interface, action).

The doc lines are data, read from the files (doc_text.py): ``\\`` continuations joined as sh
joins them, a trailing ``# comment`` kept as what the line claims. Each block's lines run in
order against one node started as the block's own ``quadsim run`` line says (the default node
where the block has none), each exactly as written (through bash, the venv's ``bin`` first on PATH, the test's
ROS_DOMAIN_ID, AMENT_PREFIX_PATH the venv as ``source /opt/ros/jazzy/setup.bash`` would set it).
A line that runs until stopped (``hz``, ``pub``) gets SIGINT a bounded time after it started
working. What a line
shows is checked by the entry of CHECKS its shape matches, with the values the line itself gives
(the rate of ``-r``, the request's fields, the ``~N Hz`` of its comment):
test_every_doc_ros2_line_has_a_check fails for a line no entry matches (and test_docs.py's
test_every_doc_command_is_known too).

The docs' lines use no daemon (hz, pub and service call make their own node); the other
commands here pass ``--no-daemon`` and a ``--spin-time`` long enough for discovery.

Needs Jazzy's ros2cli (ros2cli, ros2node, ros2topic, ros2service, ros2param, ros2action,
ros2interface and rosidl_runtime_py, release jazzy) installed in the venv beside rclpy; without
it these tests skip, loudly, with the reason."""

from __future__ import annotations

import concurrent.futures
import itertools
import json
import os
import re
import shlex
import signal
import struct
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import pytest
import yaml

from commander_testing import rclpy_missing
from conftest import REPO
from doc_text import Line, doc_sh_lines, sh_lines

if TYPE_CHECKING:
    from quadsim_dds.launch import RunSummary

VENV_BIN = Path(sys.executable).parent
ROS2 = VENV_BIN / "ros2"
# How long a command that runs until stopped runs, from the line that shows it started (ros2
# itself starts in a second or more).
HZ_SECONDS = 3.0  # after its first rate report
PUB_SECONDS = 2.5  # after "publisher: beginning loop"
# Discovery time for the commands that are not doc lines (--spin-time; the default 0.5 s
# can miss the node's endpoints).
SPIN = "--no-daemon --spin-time 2"
RESULT_OK = 1  # simulation_interfaces/msg/Result.RESULT_OK
STATE_PLAYING, STATE_PAUSED = 1, 2  # simulation_interfaces/msg/SimulationState


def _ros2_missing() -> str | None:
    why = rclpy_missing()
    if why is not None:
        return why
    if not ROS2.is_file():
        return f"no {ROS2}: Jazzy's ros2cli is not installed in this venv"
    return None


WHY = _ros2_missing()
needs_ros2 = pytest.mark.skipif(WHY is not None, reason=f"Jazzy's ros2 command not here: {WHY}")


# --------------------------------------------------------------------------------------------
# The docs' lines
# --------------------------------------------------------------------------------------------


def doc_ros2_lines() -> list[Line]:
    """The ``ros2`` lines of the sh blocks of README.md and docs/*.md."""
    return [ln for ln in doc_sh_lines() if ln.command.startswith("ros2 ")]


def node_args_of_block(doc: str, block: int) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """(args before ``--ros-args``, args after it) of the block's ``quadsim run`` line (without a
    trailing ``&``); ((), ()) where the block has none."""
    for ln in doc_sh_lines():
        if (ln.doc, ln.block) == (doc, block) and ln.command.startswith("quadsim run"):
            args = shlex.split(ln.command)[2:]
            if args and args[-1] == "&":
                args = args[:-1]
            if "--ros-args" in args:
                i = args.index("--ros-args")
                return tuple(args[:i]), tuple(args[i + 1 :])
            return tuple(args), ()
    return (), ()


def service_call_parts(command: str) -> tuple[str, str, dict[str, Any]]:
    """``ros2 service call SERVICE TYPE VALUES`` -> (SERVICE, TYPE, VALUES as YAML)."""
    argv = shlex.split(command)
    assert argv[:3] == ["ros2", "service", "call"] and len(argv) == 6, command
    values = yaml.safe_load(argv[5])
    assert isinstance(values, dict), command
    return argv[3], argv[4], values


# --------------------------------------------------------------------------------------------
# Running ros2
# --------------------------------------------------------------------------------------------


@dataclass
class Run:
    command: str
    rc: int | None
    out: str
    err: str
    seconds: float
    ran: float | None = None  # with sh(until=...): seconds from the mark to the SIGINT

    def describe(self) -> str:
        return (
            f"$ {self.command}\n(exit {self.rc}, {self.seconds:.1f} s)\n--- stdout\n"
            f"{self.out[-3000:]}\n--- stderr\n{self.err[-3000:]}"
        )


def ros2_env(domain: int) -> dict[str, str]:
    env = dict(os.environ)
    env["ROS_DOMAIN_ID"] = str(domain)
    env["PATH"] = f"{VENV_BIN}{os.pathsep}{env.get('PATH', '')}"
    env["AMENT_PREFIX_PATH"] = sys.prefix
    env["PYTHONUNBUFFERED"] = "1"
    return env


def sh(
    command: str, domain: int, timeout: float = 30.0, until: tuple[str, float] | None = None
) -> Run:
    """Runs ``command`` through bash, in its own process group. With ``until=(MARK, S)`` (a
    command that runs until stopped) the group gets SIGINT S seconds after MARK first appears
    in its stdout (``run.ran`` is that time); otherwise it must end within ``timeout``."""
    t0 = time.monotonic()
    p = subprocess.Popen(
        ["bash", "-c", command],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=ros2_env(domain),
        start_new_session=True,
    )
    out: list[str] = []
    err: list[str] = []
    readers = [
        threading.Thread(target=lambda f=f, acc=acc: acc.extend(iter(f.readline, "")))
        for f, acc in ((p.stdout, out), (p.stderr, err))
    ]
    for r in readers:
        r.start()
    ran = None
    deadline = t0 + timeout
    if until is not None:
        mark, seconds = until
        while p.poll() is None and time.monotonic() < deadline and mark not in "".join(out):
            time.sleep(0.02)
        if p.poll() is None and mark in "".join(out):
            t1 = time.monotonic()
            try:
                p.wait(seconds)
            except subprocess.TimeoutExpired:
                ran = time.monotonic() - t1
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGINT)
        deadline = time.monotonic() + 10.0
    try:
        p.wait(max(0.0, deadline - time.monotonic()))
    except subprocess.TimeoutExpired:
        os.killpg(p.pid, signal.SIGKILL)
        p.wait()
    for r in readers:
        r.join(5.0)
    run = Run(command, p.returncode, "".join(out), "".join(err), time.monotonic() - t0, ran)
    if until is not None and ran is None:
        raise AssertionError(
            f"no {until[0]!r} in its output, or it ended by itself\n{run.describe()}"
        )
    if run.rc is not None and run.rc == -signal.SIGKILL:
        raise AssertionError(f"did not end in time: killed\n{run.describe()}")
    return run


def ok(run: Run) -> Run:
    assert run.rc == 0, run.describe()
    return run


def response_result(run: Run) -> tuple[int, str]:
    """(result, error_message) of a simulation_interfaces response that ros2 service call
    printed."""
    assert "response:" in run.out, run.describe()
    resp = run.out.split("response:", 1)[1]
    m = re.search(
        r"simulation_interfaces\.msg\.Result\(result=(\d+), error_message='([^']*)'", resp
    )
    assert m, run.describe()
    return int(m[1]), m[2]


def jazzy_hash(ty: str) -> str:
    """The RIHS01 hash Jazzy's rosidl wrote for ``pkg/msg/Type`` (share/<pkg>/msg/<Type>.json)."""
    pkg, kind, name = ty.split("/")
    path = Path(sys.prefix) / "share" / pkg / kind / f"{name}.json"
    return json.loads(path.read_text())["type_hashes"][0]["hash_string"]


# --------------------------------------------------------------------------------------------
# A pose probe (rclpy, serialized messages) for what the node publishes while a line runs
# --------------------------------------------------------------------------------------------


def pose_of(m: bytes) -> tuple[int, tuple[float, float, float]]:
    """(header stamp ns, position) of a serialized geometry_msgs/PoseStamped (little-endian CDR
    after its 4-byte encapsulation header)."""
    sec, nsec = struct.unpack_from("<iI", m, 4)
    (flen,) = struct.unpack_from("<I", m, 12)
    off = 16 + flen
    off += (-off + 4) % 8  # the doubles are 8-aligned, counted after the encapsulation header
    x, y, z = struct.unpack_from("<3d", m, off)
    return sec * 1_000_000_000 + nsec, (x, y, z)


class PoseProbe:
    """rclpy subscriptions (reliable, depth 1000, raw) to PoseStamped topics on its own
    context: per topic (receive time, stamp ns, position) of every message."""

    def __init__(self, domain: int, topics: set[str]):
        from geometry_msgs.msg import PoseStamped
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.node import Node

        self.ctx = Context()
        self.ctx.init(args=[], domain_id=domain)
        self.node = Node("ros2cli_test_probe", context=self.ctx, start_parameter_services=False)
        self.lock = threading.Lock()
        self.got: dict[str, list[tuple[float, int, tuple[float, float, float]]]] = {
            t: [] for t in topics
        }
        for t in topics:
            self.node.create_subscription(PoseStamped, t, self._cb(t), 1000, raw=True)
        self.ex = SingleThreadedExecutor(context=self.ctx)
        self.ex.add_node(self.node)
        self.thread = threading.Thread(target=self.ex.spin, daemon=True)
        self.thread.start()

    def _cb(self, topic: str) -> Callable[[bytes], None]:
        def cb(m: bytes) -> None:
            now = time.monotonic()
            stamp, xyz = pose_of(m)
            with self.lock:
                self.got[topic].append((now, stamp, xyz))

        return cb

    def poses(self, topic: str) -> list[tuple[float, int, tuple[float, float, float]]]:
        with self.lock:
            return list(self.got[topic])

    def count(self, topic: str) -> int:
        with self.lock:
            return len(self.got[topic])

    def wait(self, cond: Callable[[], bool], timeout: float) -> bool:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if cond():
                return True
            time.sleep(0.02)
        return cond()

    def close(self) -> None:
        self.ex.shutdown(timeout_sec=2.0)
        self.thread.join(timeout=2.0)
        self.node.destroy_node()
        self.ctx.try_shutdown()


class Snapshot:
    """The newest pose on each of some PoseStamped topics, when asked: keep-last-1 subscriptions
    on their own context that are spun only then (the DDS reader keeps the newest sample between
    takes), so ten 1 kHz vehicles cost nothing while a line runs."""

    def __init__(self, domain: int):
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.node import Node

        self.ctx = Context()
        self.ctx.init(args=[], domain_id=domain)
        self.node = Node("ros2cli_test_snapshot", context=self.ctx, start_parameter_services=False)
        self.ex = SingleThreadedExecutor(context=self.ctx)
        self.ex.add_node(self.node)
        self.subs: set[str] = set()
        self.newest: dict[str, tuple[int, tuple[float, float, float]]] = {}

    def take(self, topics: list[str], timeout: float = 10.0) -> dict[str, tuple[float, ...]]:
        """The position of the newest pose on each of ``topics``."""
        from geometry_msgs.msg import PoseStamped
        from rclpy.qos import QoSProfile, ReliabilityPolicy

        qos = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)
        for t in topics:
            if t not in self.subs:
                self.subs.add(t)

                def cb(m: bytes, t: str = t) -> None:
                    self.newest[t] = pose_of(m)

                self.node.create_subscription(PoseStamped, t, cb, qos, raw=True)
        # A reader holds the newest sample it received (keep last 1): under a tick old.
        self.newest.clear()
        end = time.monotonic() + timeout
        while not all(t in self.newest for t in topics) and time.monotonic() < end:
            self.ex.spin_once(timeout_sec=0.05)
        missing = [t for t in topics if t not in self.newest]
        assert not missing, f"no pose on {missing} in {timeout} s"
        return {t: self.newest[t][1] for t in topics}

    def close(self) -> None:
        self.ex.shutdown(timeout_sec=2.0)
        self.node.destroy_node()
        self.ctx.try_shutdown()


# --------------------------------------------------------------------------------------------
# The checks: a doc line's shape -> how it runs and what its output must show
# --------------------------------------------------------------------------------------------


@dataclass
class Block:
    """What the lines of one doc block share: the node, its domain, the probe, what a line
    leaves for the next (pause state), checks of the exit summary, and the report."""

    domain: int
    rate_hz: float
    vehicles: list[str]
    snapshot: Snapshot
    probe: PoseProbe | None = None
    paused: bool = False
    # Checks of the node's exit summary, run once it stopped.
    after_stop: list[Callable[[RunSummary], None]] = field(default_factory=list)
    report: list[str] = field(default_factory=list)

    def say(self, text: str) -> None:
        self.report.append(f"    {text}")


def pose_topic_of_service(service: str) -> str:
    """``/quad/quadsim/set_simulation_state`` -> ``/quad/pose`` (a one-vehicle node)."""
    ns = service.rsplit("/", 2)[0]
    assert ns, f"{service}: the node's namespace names its vehicle only for a one-vehicle node"
    return f"{ns}/pose"


def check_topic_hz(b: Block, ln: Line, m: re.Match) -> None:
    """``ros2 topic hz TOPIC  # ~N Hz``: runs HZ_SECONDS past its first report; the last rate it
    printed is within -20 %/+5 % of N (of the node's rate_hz where the comment gives none) and
    averages a window of at least half a second of messages: a rate, not one interval."""
    run = sh(ln.command, b.domain, until=("average rate:", HZ_SECONDS))
    reports = re.findall(
        r"average rate: ([0-9.]+)\n\s*min: ([0-9.]+)s max: ([0-9.]+)s std dev: ([0-9.]+)s "
        r"window: (\d+)",
        run.out,
    )
    assert len(reports) >= 2, f"under two rate reports in {run.ran:.1f} s\n{run.describe()}"
    rate_s, mn, mx, _sd, window_s = reports[-1]
    rate, window = float(rate_s), int(window_s)
    want = re.search(r"~\s*([0-9.]+)\s*Hz", ln.comment)
    expect = float(want[1]) if want else b.rate_hz
    b.say(
        f"average rate {rate} Hz over a window of {window} messages (min {mn} s, max {mx} s); "
        f"expected ~{expect:g} Hz ({'its comment' if want else 'the node rate_hz'})"
    )
    assert window >= expect / 2, run.describe()
    # hz counts what its Python subscriber received (best effort): on a busy 2-core machine it
    # misses some of 1 kHz, so a few % to 20 % low; never high.
    assert 0.8 * expect <= rate <= 1.05 * expect, f"{rate} Hz, not ~{expect}\n{run.describe()}"


def check_topic_pub(b: Block, ln: Line, m: re.Match) -> None:
    """``ros2 topic pub -r R /NS/cmd quadsim_msgs/msg/Command VALUES``: publishes PUB_SECONDS
    and prints what it publishes, at R Hz; vehicle NS climbs meanwhile (its pose before and after);
    with "only" in the comment every other vehicle stays where it was; the node accepted every
    command printed (its exit summary)."""
    rate, topic = float(m["rate"]), m["topic"]
    pose = topic.rsplit("/", 1)[0] + "/pose"
    others = []
    if re.search(r"\bonly\b", ln.comment):
        others = [f"/{v}/pose" for v in b.vehicles if f"/{v}/pose" != pose]
        assert others, f"{ln}: 'only', but the node has one vehicle"
    before = b.snapshot.take([pose, *others])
    run = sh(ln.command, b.domain, until=("publisher: beginning loop", PUB_SECONDS))
    after = b.snapshot.take([pose, *others])
    sent = re.findall(r"^publishing #(\d+): quadsim_msgs\.msg\.Command\(", run.out, re.MULTILINE)
    assert "publisher: beginning loop" in run.out and sent, run.describe()
    n = int(sent[-1])
    z0, z1 = before[pose][2], after[pose][2]
    assert run.ran is not None
    b.say(
        f"ros2 printed {n} 'publishing #' lines in {run.ran:.2f} s ({n / run.ran:.1f} Hz); "
        f"{pose} z {z0:.3f} -> {z1:.3f} m"
    )
    assert 0.7 * rate * run.ran <= n <= 1.1 * rate * run.ran + 2, run.describe()
    assert z1 > z0 + 0.1, f"{pose} did not climb: z {z0} -> {z1}"
    if others:
        moved = {t: max(abs(a - c) for a, c in zip(before[t], after[t])) for t in others}
        b.say(f"the other {len(others)} vehicles moved at most {max(moved.values())} m")
        assert all(v < 1e-6 for v in moved.values()), moved

    def accepted(summary: RunSummary) -> None:
        b.say(f"{ln.where()}: the node accepted {summary.accepted} commands (sent {n})")
        assert n - 2 <= summary.accepted <= n, summary.text

    b.after_stop.append(accepted)


def check_set_simulation_state(b: Block, ln: Line, m: re.Match) -> None:
    """``... set_simulation_state ... "{state: {state: S}}"  # pause|play``: answered OK; paused,
    the node publishes nothing; playing, its stamps advance in real time again."""
    service, _ty, req = service_call_parts(ln.command)
    state = req["state"]["state"]
    if "pause" in ln.comment:
        assert state == STATE_PAUSED, ln
    if "play" in ln.comment:
        assert state == STATE_PLAYING, ln
    assert b.probe is not None
    topic = pose_topic_of_service(service)
    run = ok(sh(ln.command, b.domain))
    result = response_result(run)
    assert result[0] == RESULT_OK, run.describe()
    if state == STATE_PAUSED:
        time.sleep(0.2)
        n0 = b.probe.count(topic)
        time.sleep(0.5)
        n1 = b.probe.count(topic)
        b.say(f"result {result}; {n1 - n0} poses on {topic} in 0.5 s after it")
        assert n1 == n0, f"paused, yet {n1 - n0} poses on {topic} in 0.5 s"
        b.paused = True
    elif state == STATE_PLAYING:
        n0 = b.probe.count(topic)
        time.sleep(1.0)
        new = b.probe.poses(topic)[n0:]
        sim = (new[-1][1] - new[0][1]) / 1e9 if new else 0.0
        wall = new[-1][0] - new[0][0] if new else 0.0
        b.say(
            f"result {result}; {len(new)} poses on {topic} in 1 s after it, their stamps "
            f"{sim:.3f} s apart, received {wall:.3f} s apart"
        )
        # Paced in real time again (a Python reader on a busy machine may miss some poses).
        assert len(new) >= 0.1 * b.rate_hz and sim >= 0.5, "not playing"
        b.paused = False


def check_step_simulation(b: Block, ln: Line, m: re.Match) -> None:
    """``... step_simulation ... "{steps: N}"`` (paused): answered OK once done, and the pose
    the node published last is N ticks after the one it held (the steps go out as fast as the
    writer takes them: a keep-last-10 reader gets the newest 10, one tick apart)."""
    service, _ty, req = service_call_parts(ln.command)
    steps = int(req["steps"])
    assert b.paused, f"{ln}: the doc steps a paused simulation (a line before pauses it)"
    probe = b.probe
    assert probe is not None
    topic = pose_topic_of_service(service)
    held = probe.poses(topic)
    assert held, f"no pose on {topic} before the steps"
    n0, held_stamp = len(held), held[-1][1]
    tick = round(1e9 / b.rate_hz)
    run = ok(sh(ln.command, b.domain))
    result = response_result(run)
    assert result[0] == RESULT_OK, run.describe()
    probe.wait(lambda: probe.poses(topic)[-1][1] >= held_stamp + steps * tick, 2.0)
    time.sleep(0.3)
    new = probe.poses(topic)[n0:]
    advanced = (new[-1][1] - held_stamp) / tick if new else 0
    b.say(
        f"result {result}; {len(new)} poses received on {topic}, the last {advanced:g} ticks "
        "after the held one"
    )
    assert advanced == steps, f"{steps} steps advanced the published stamps {advanced} ticks"
    assert all(q[1] - p[1] == tick for p, q in itertools.pairwise(new)), "not one tick apart"


def check_send_goal(b: Block, ln: Line, m: re.Match) -> None:
    """``ros2 action send_goal --feedback ACTION SimulateSteps "{steps: N}"`` (paused): the
    goal is accepted, feedback is printed, it finishes SUCCEEDED, and the pose the node
    published last is N ticks after the one it held."""
    steps = int(yaml.safe_load(m.group("goal"))["steps"])
    assert b.paused, f"{ln}: the doc steps a paused simulation (a line before pauses it)"
    probe = b.probe
    assert probe is not None
    topic = pose_topic_of_service(m.group("action"))
    held = probe.poses(topic)
    assert held, f"no pose on {topic} before the goal"
    held_stamp = held[-1][1]
    tick = round(1e9 / b.rate_hz)
    run = ok(sh(ln.command, b.domain))
    assert "Goal accepted" in run.out, run.describe()
    feedback = re.findall(r"completed_steps: (\d+)", run.out)
    assert feedback, f"no feedback printed\n{run.describe()}"
    assert "Goal finished with status: SUCCEEDED" in run.out, run.describe()
    probe.wait(lambda: probe.poses(topic)[-1][1] >= held_stamp + steps * tick, 2.0)
    time.sleep(0.3)
    advanced = (probe.poses(topic)[-1][1] - held_stamp) / tick
    b.say(
        f"accepted, {len(feedback)} feedbacks printed (last completed_steps {feedback[-1]}), "
        f"SUCCEEDED; the last pose {advanced:g} ticks after the held one"
    )
    assert advanced == steps, f"{steps} steps advanced the published stamps {advanced} ticks"


def check_set_entity_state(b: Block, ln: Line, m: re.Match) -> None:
    """``... set_entity_state ... "{entity: E, ... state: {pose: {position: P}}}"``: answered OK,
    and the next pose of E the node publishes (after play, when paused) is at P."""
    _service, _ty, req = service_call_parts(ln.command)
    entity = req["entity"]
    pos = req["state"]["pose"]["position"]
    want = tuple(float(pos.get(k, 0.0)) for k in "xyz")
    probe = b.probe
    assert probe is not None
    topic = f"/{entity}/pose"
    n0 = probe.count(topic)
    run = ok(sh(ln.command, b.domain))
    result = response_result(run)
    assert result[0] == RESULT_OK, run.describe()
    b.say(f"result {result}")

    def after(_summary: RunSummary) -> None:
        new = probe.poses(topic)[n0:]
        assert new, f"no pose of {entity} after the teleport"
        got = new[0][2]
        b.say(f"{ln.where()}: the next {topic} position is {got} (asked {want})")
        # One tick of free fall from rest moves it by g dt^2/2 (5 um at 1 kHz).
        assert all(abs(g - w) < 1e-3 for g, w in zip(got, want)), (got, want)

    b.after_stop.append(after)


def check_spawn_entity(b: Block, ln: Line, m: re.Match) -> None:
    """``... spawn_entity ... "{name: N, initial_pose: {... position: P}}"``: answered OK with
    the entity's name, and the node publishes N's pose, at P."""
    _service, _ty, req = service_call_parts(ln.command)
    name = req["name"]
    pos = req["initial_pose"]["pose"]["position"]
    want = tuple(float(pos.get(k, 0.0)) for k in "xyz")
    run = ok(sh(ln.command, b.domain))
    result = response_result(run)
    assert result[0] == RESULT_OK, run.describe()
    assert f"entity_name='{name}'" in run.out, run.describe()
    topic = f"/{name}/pose"
    got = b.snapshot.take([topic])[topic]
    b.say(f"result {result}, entity_name '{name}'; {topic} position {got} (asked {want})")
    # On the ground at rest where it was put.
    assert all(abs(g - w) < 1e-6 for g, w in zip(got, want)), (got, want)


SRV = r"^ros2 service call (?P<service>\S+)/"
CHECKS: list[tuple[str, Callable[[Block, Line, re.Match], None]]] = [
    (r"^ros2 topic hz (?P<topic>\S+)$", check_topic_hz),
    (
        r"^ros2 topic pub -r (?P<rate>[0-9.]+) (?P<topic>/\S+/cmd) quadsim_msgs/msg/Command ",
        check_topic_pub,
    ),
    (
        SRV + r"set_simulation_state simulation_interfaces/srv/SetSimulationState ",
        check_set_simulation_state,
    ),
    (SRV + r"step_simulation simulation_interfaces/srv/StepSimulation ", check_step_simulation),
    (SRV + r"set_entity_state simulation_interfaces/srv/SetEntityState ", check_set_entity_state),
    (
        (
            r"^ros2 action send_goal --feedback (?P<action>\S+) "
            r"simulation_interfaces/action/SimulateSteps \"(?P<goal>[^\"]+)\""
        ),
        check_send_goal,
    ),
    (SRV + r"spawn_entity simulation_interfaces/srv/SpawnEntity ", check_spawn_entity),
]


def check_of(ln: Line) -> tuple[Callable[[Block, Line, re.Match], None], re.Match] | None:
    hits = [(fn, m) for pat, fn in CHECKS if (m := re.search(pat, ln.command))]
    assert len(hits) <= 1, f"{ln.where()} matches {len(hits)} checks: {ln.command}"
    return hits[0] if hits else None


# --------------------------------------------------------------------------------------------
# The tests
# --------------------------------------------------------------------------------------------


def test_every_doc_ros2_line_has_a_check() -> None:
    """Every ``ros2`` line of the docs' sh blocks is run and checked by an entry of CHECKS (a
    new line needs one), and the docs have the lines these tests were written for."""
    lines = doc_ros2_lines()
    missing = [f"{ln.where()}: {ln.command}" for ln in lines if check_of(ln) is None]
    assert not missing, "doc ros2 lines no check covers:\n" + "\n".join(missing)
    used = {fn.__name__ for ln in lines if (c := check_of(ln)) for fn in [c[0]]}
    assert used == {fn.__name__ for _, fn in CHECKS}, f"checks no doc line uses: {used}"


def test_sh_line_parsing() -> None:
    """Continuations, comments and the block's ``quadsim run`` line are read as sh reads them."""
    text = """```sh
quadsim run --ros-args -p fleet.count:=3 &   # three
ros2 service call /a/b x/srv/Y \\
  "{q: '#not', r: 1}"   # a comment
echo x # y
```
ros2 outside a block
```python
ros2 in python
```"""
    lines = sh_lines(text)
    assert [(ln.lineno, ln.command, ln.comment) for ln in lines] == [
        (2, "quadsim run --ros-args -p fleet.count:=3 &", "three"),
        (3, "ros2 service call /a/b x/srv/Y   \"{q: '#not', r: 1}\"", "a comment"),
        (5, "echo x", "y"),
    ]
    assert service_call_parts(lines[1].command) == ("/a/b", "x/srv/Y", {"q": "#not", "r": 1})


def doc_blocks() -> list[pytest.param]:
    blocks: dict[tuple[str, int], list[Line]] = {}
    for ln in doc_ros2_lines():
        blocks.setdefault((ln.doc, ln.block), []).append(ln)
    return [
        pytest.param(lines, id=f"{lines[0].doc}:{lines[0].lineno}-{lines[-1].lineno}")
        for lines in blocks.values()
    ]


@needs_ros2
@pytest.mark.parametrize("lines", doc_blocks())
def test_doc_ros2_lines(lines: list[Line], start_node, dds_domain: int, capsys) -> None:
    """One doc block's ``ros2`` lines, in order, verbatim, against the node its ``quadsim
    run`` line starts."""
    extra, ros_args = node_args_of_block(lines[0].doc, lines[0].block)
    params = dict(
        a.split(":=", 1) for p, a in itertools.pairwise(ros_args) if p == "-p" and ":=" in a
    )
    rate = float(params.get("rate_hz", 1000.0))
    count = int(params.get("fleet.count", 1))
    # The default config's names: one vehicle under the node's namespace, a fleet quad0...
    vehicles = ["quad"] if count == 1 else [f"quad{i}" for i in range(count)]
    node = start_node(extra_args=extra, ros_args=ros_args, record=False)
    block = Block(dds_domain, rate, vehicles, Snapshot(dds_domain))
    topics = set()
    for ln in lines:
        c = check_of(ln)
        assert c is not None, ln
        if c[0] in (check_set_simulation_state, check_step_simulation):
            topics.add(pose_topic_of_service(service_call_parts(ln.command)[0]))
        if c[0] is check_set_entity_state:
            topics.add(f"/{service_call_parts(ln.command)[2]['entity']}/pose")
    if topics:
        block.probe = PoseProbe(dds_domain, topics)
        assert block.probe.wait(
            lambda: all(block.probe.count(t) for t in topics),  # type: ignore[union-attr]
            15,
        ), f"probe got no poses on {topics}"
    t0 = time.monotonic()
    try:
        for ln in lines:
            fn, m = check_of(ln)  # type: ignore[misc]
            block.report.append(f"  {ln.where()} {ln.command}")
            t1 = time.monotonic()
            fn(block, ln, m)
            block.say(f"({time.monotonic() - t1:.1f} s)")
        summary = node.stop(timeout=5.0)
        for after in block.after_stop:
            after(summary)
    finally:
        block.snapshot.close()
        if block.probe is not None:
            block.probe.close()
        with capsys.disabled():
            print(f"\n[quadsim {shlex.join(node.args[1:])}: {time.monotonic() - t0:.1f} s]")
            for r in block.report:
                print(r)


def _parse_echo(out: str) -> dict[str, Any]:
    """The first message ``ros2 topic echo`` printed (its "A message was lost" notes dropped:
    a Python subscriber behind a 1 kHz writer, expected)."""
    kept = [ln for ln in out.splitlines() if not re.match(r"A message was lost|\ttotal count", ln)]
    docs = [d for d in yaml.safe_load_all("\n".join(kept)) if d]
    assert docs, out
    return docs[0]


@needs_ros2
def test_ros2_commands_at_the_node(start_node, dds_domain: int, capsys) -> None:
    """The commands a person types at a ROS node, against the default node, as independent
    chains run side by side: the read-only commands, param set then get, a refused set, the reset
    service, and a daemon's chain. Every failure is listed."""
    start_node(record=False)
    d = dds_domain

    def chain(*steps: tuple[str, str]) -> Callable[[], dict[str, Run]]:
        return lambda: {k: sh(c, d) for k, c in steps}

    def daemon_chain() -> dict[str, Run]:
        # `ros2 action list` takes no --no-daemon (Jazzy): a daemon of this domain, started and
        # stopped here, inside the namespace; its graph must have the node before its (empty)
        # list of actions says anything.
        r = {"daemon start": sh("ros2 daemon start", d)}
        try:
            deadline = time.monotonic() + 10
            while True:
                r["daemon node list"] = sh("ros2 node list", d)
                if "/quad/quadsim" in r["daemon node list"].out or time.monotonic() > deadline:
                    break
                time.sleep(0.5)
            r["action list"] = sh("ros2 action list -t", d)
        finally:
            r["daemon stop"] = sh("ros2 daemon stop", d)
        r["daemon status"] = sh("ros2 daemon status", d)
        return r

    chains = [
        chain(("node list", f"ros2 node list {SPIN}")),
        chain(("topic list", f"ros2 topic list -t {SPIN}")),
        chain(("topic info", f"ros2 topic info -v /quad/pose {SPIN}")),
        chain(("echo", f"ros2 topic echo --once /quad/pose {SPIN}")),
        chain(("service list", f"ros2 service list -t {SPIN}")),
        chain(("node info", f"ros2 node info /quad/quadsim {SPIN}")),
        chain(("param list", f"ros2 param list /quad/quadsim {SPIN}")),
        chain(("param get", f"ros2 param get /quad/quadsim rate_hz {SPIN}")),
        chain(("interface", "ros2 interface show quadsim_msgs/msg/Command")),
        chain(
            ("param set", f"ros2 param set /quad/quadsim command.timeout 0.25 {SPIN}"),
            ("param get after set", f"ros2 param get /quad/quadsim command.timeout {SPIN}"),
        ),
        chain(("param set read-only", f"ros2 param set /quad/quadsim rate_hz 500.0 {SPIN}")),
        chain(("reset", "ros2 service call /quad/quadsim/reset std_srvs/srv/Trigger")),
        daemon_chain,
    ]
    t0 = time.monotonic()
    r: dict[str, Run] = {}
    with concurrent.futures.ThreadPoolExecutor(len(chains)) as pool:
        for f in [pool.submit(c) for c in chains]:
            r.update(f.result())
    elapsed = time.monotonic() - t0
    failures: list[str] = []
    checks: list[tuple[str, str, Callable[[str], bool]]] = [
        ("node list", "lists /quad/quadsim", lambda o: "/quad/quadsim" in o.split()),
        (
            "topic list",
            "lists the topics with their types",
            lambda o: all(
                f"{t} [{ty}]" in o
                for t, ty in [
                    ("/quad/pose", "geometry_msgs/msg/PoseStamped"),
                    ("/quad/twist", "geometry_msgs/msg/TwistStamped"),
                    ("/quad/odom", "nav_msgs/msg/Odometry"),
                    ("/quad/imu", "sensor_msgs/msg/Imu"),
                    ("/quad/cmd", "quadsim_msgs/msg/Command"),
                    ("/tf", "tf2_msgs/msg/TFMessage"),
                    ("/diagnostics", "diagnostic_msgs/msg/DiagnosticArray"),
                ]
            ),
        ),
        (
            "topic info",
            "one publisher, node quadsim in /quad, reliable, Jazzy's PoseStamped type hash",
            lambda o: (
                "Publisher count: 1" in o
                and "Node name: quadsim" in o
                and "Node namespace: /quad" in o
                and "Reliability: RELIABLE" in o
                and f"Topic type hash: {jazzy_hash('geometry_msgs/msg/PoseStamped')}" in o
            ),
        ),
        (
            "echo",
            "one PoseStamped in frame world, on the ground",
            lambda o: (
                _parse_echo(o)["header"]["frame_id"] == "world"
                and _parse_echo(o)["pose"]["position"]["z"] == 0.0
                and _parse_echo(o)["pose"]["orientation"]["w"] == 1.0
            ),
        ),
        (
            "service list",
            "lists reset, step, the parameter and Simulation Interfaces services with types",
            lambda o: all(f"{s} [{ty}]" in o for s, ty in SERVICES.items()),
        ),
        (
            "node info",
            "lists /quad/quadsim's subscribers and publishers",
            lambda o: (
                re.search(r"Subscribers:\n\s+/quad/cmd: quadsim_msgs/msg/Command", o) is not None
                and "/quad/pose: geometry_msgs/msg/PoseStamped" in o.split("Publishers:")[1]
            ),
        ),
        (
            "param list",
            "lists the config keys and use_sim_time",
            lambda o: all(
                p in o.split()
                for p in ["rate_hz", "airframe.mass", "command.timeout", "use_sim_time"]
            ),
        ),
        ("param get", "rate_hz is 1000.0", lambda o: "Double value is: 1000.0" in o),
        (
            "interface",
            "shows msg/Command.msg",
            lambda o: (
                [ln for ln in o.strip().splitlines() if not ln.startswith("\t")]
                == (REPO / "msg" / "msg" / "Command.msg").read_text().strip().splitlines()
            ),
        ),
        ("param set", "accepted", lambda o: "Set parameter successful" in o),
        ("param get after set", "reads back 0.25", lambda o: "Double value is: 0.25" in o),
        (
            "param set read-only",
            "refused with the reason",
            lambda o: "Setting parameter failed" in o and "rate_hz" in o,
        ),
        ("reset", "answers success=True", lambda o: "success=True" in o),
        ("daemon start", "starts a daemon", lambda o: "The daemon has been started" in o),
        ("daemon node list", "the daemon's graph has the node", lambda o: "/quad/quadsim" in o),
        (
            "action list",
            "SimulateSteps under the node, no other action",
            lambda o: set(o.split("\n")) == {"", f"{NODE}/simulate_steps [{SIMULATE_STEPS}]"},
        ),
        ("daemon stop", "stops it", lambda o: "The daemon has been stopped" in o),
        ("daemon status", "none left running", lambda o: "The daemon is not running" in o),
    ]
    with capsys.disabled():
        print(f"\n[{len(r)} ros2 commands in {elapsed:.1f} s]")
        for k, what, pred in checks:
            run = r[k]
            try:
                # ros2 param set prints a refusal on stderr (and exits 0).
                text = run.err if k == "param set read-only" else run.out
                good = run.rc == 0 and pred(text)
            except Exception as e:  # noqa: BLE001 - a parse error fails that command
                good = False
                what += f" ({type(e).__name__}: {e})"
            print(f"  {'ok  ' if good else 'FAIL'} {run.command} ({run.seconds:.1f} s): {what}")
            if not good:
                failures.append(f"{k}: expected it {what}\n{run.describe()}")
    assert not failures, "\n\n".join(failures)


NODE = "/quad/quadsim"
SIMULATE_STEPS = "simulation_interfaces/action/SimulateSteps"
# The node's services and types (docs/node.md, Services): what `ros2 service list -t` shows and what
# `ros2 node info` should list as the node's service servers.
SERVICES = {
    "/quad/quadsim/reset": "std_srvs/srv/Trigger",
    "/quad/quadsim/step": "quadsim_msgs/srv/Step",
    **{
        f"/quad/quadsim/{s}": f"rcl_interfaces/srv/{t}"
        for s, t in [
            ("describe_parameters", "DescribeParameters"),
            ("get_parameter_types", "GetParameterTypes"),
            ("get_parameters", "GetParameters"),
            ("list_parameters", "ListParameters"),
            ("set_parameters", "SetParameters"),
            ("set_parameters_atomically", "SetParametersAtomically"),
        ]
    },
    **{
        f"/quad/quadsim/{s}": f"simulation_interfaces/srv/{t}"
        for s, t in [
            ("get_simulator_features", "GetSimulatorFeatures"),
            ("reset_simulation", "ResetSimulation"),
            ("step_simulation", "StepSimulation"),
            ("get_simulation_state", "GetSimulationState"),
            ("set_simulation_state", "SetSimulationState"),
            ("get_entities", "GetEntities"),
            ("get_entities_states", "GetEntitiesStates"),
            ("get_entity_state", "GetEntityState"),
            ("set_entity_state", "SetEntityState"),
            ("spawn_entity", "SpawnEntity"),
            ("delete_entity", "DeleteEntity"),
        ]
    },
}


@needs_ros2
def test_ros2_node_info_lists_the_service_servers(start_node, dds_domain: int) -> None:
    start_node(record=False)
    run = ok(sh(f"ros2 node info /quad/quadsim {SPIN}", dds_domain))
    servers = run.out.split("Service Servers:", 1)[1].split("Service Clients:", 1)[0]
    found = re.findall(r"^\s+(/\S+): (\S+)$", servers, re.MULTILINE)
    listed = {s.strip(): ty.strip() for s, ty in found}
    missing = {s: ty for s, ty in SERVICES.items() if listed.get(s) != ty}
    assert not missing, f"not listed as service servers: {missing}\n{run.describe()}"
    actions = run.out.split("Action Servers:", 1)[1].split("Action Clients:", 1)[0]
    found = re.findall(r"^\s+(/\S+): (\S+)$", actions, re.MULTILINE)
    assert found == [(f"{NODE}/simulate_steps", SIMULATE_STEPS)], run.describe()
