"""The doc check: README.md and docs/*.md against the code, so that the docs cannot drift.

* Tables parse: a header row, a ``|---|`` separator row, every row of the header's width, no
  table broken in two by a blank line.
* Every relative link (and image) points to a file of the repository, and its ``#anchor`` to a
  heading of that page.
* Every line of every ```sh block is known (test_every_doc_command_is_known): a ``quadsim ...``
  line is run here; a ``ros2 ...`` line is run by test_ros2cli.py (one of its CHECKS must match
  it); an ``export`` line sets the environment of the lines after it; any other line is either
  a small shell helper run as written (SHELL) or listed in NOT_RUN with the reason it is not run
  here. A line that no rule knows fails, naming its file and line. ``quadsim`` and ``ros2``
  lines belong in sh blocks: in any other block they fail too, except the synopses of ```text
  blocks (``quadsim sim SCENARIO [--config FILE] ...``), whose every option must be in that
  command's ``--help``.
* test_doc_commands[FILE] runs a file's ``quadsim`` lines in order, as written (through bash,
  ``quadsim`` on PATH the binary under test, ``$QUADSIM_BIN``), in one temporary directory that
  holds the repository's ``config/`` and ``tests/data/`` and is ``$HOME`` (so ``~/sros2`` lands
  there), so a line can read what an earlier line of its file wrote. A command that ends by
  itself must exit 0 within its time; one that runs until stopped (``quadsim run`` without
  ``--duration``, ``replay --loop``, ``--live``, or a line ending in ``&``, stopped at the end of
  its block) must come up (the node's ``node ... up on domain`` line, the live view's
  ``live view on ws://`` line, a replay still running after 2 s), then exit 0 on SIGINT. A node
  session that records must leave a finalized MCAP; a ``sim``, ``salvage`` or ``plot`` output
  must exist (an MCAP finalized).

The node and replay open DDS participants: the module runs them only where test isolation
allows it (tests/isolated; conftest.require_isolated_dds)."""

from __future__ import annotations

import itertools
import os
import re
import shlex
import signal
import subprocess
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import pytest
from mcap.reader import make_reader

import doc_text
from conftest import REPO, find_quadsim_bin, parse_summary, take_dds_domain
from doc_text import Line
from quadsim_dds.launch import READY, parse_run_summary

SUBCOMMANDS = ("run", "sim", "info", "plot", "replay", "resim", "salvage", "security")
LIVE_READY = re.compile(r"live view on ws://\S+")
REPLAYED = re.compile(r"^replay: (\d+) messages published \((\d+) errors\)", re.MULTILINE)
MCAP_MAGIC = b"\x89MCAP0\r\n"
FINITE_TIMEOUT = 120.0  # s, a command that ends by itself
READY_TIMEOUT = 20.0  # s, until a long-running command is up
STOP_TIMEOUT = 15.0  # s, from SIGINT to its exit
REPLAY_ALIVE = 2.0  # s a replay without a ready line must keep running

# Lines of sh blocks that this check does not run, and why (the first match wins).
NOT_RUN: list[tuple[str, str]] = [
    (
        r"^cargo (install|build|run)\b",
        (
            "builds quadsim with cargo (minutes); tests/run builds the same binary, which this "
            "check runs as `quadsim`"
        ),
    ),
    (r"^cargo bench\b", "a benchmark (minutes): run by hand, see docs/benchmarks.md"),
    (r"^\.venv/bin/python benches/", "a benchmark (minutes): run by hand, see docs/benchmarks.md"),
    (r"^tests/run$", "the whole suite, of which this check is a part"),
    (r"^tests/isolated ", "runs pytest, as tests/run does: this check runs inside it"),
    (r"^tests/jazzy/build-msgs ", "tests/run runs it (into .venv)"),
    (r"^pip install ", "installs the commander package; tests/run installs it into .venv"),
    (r"^fuzz/run\b", "tests/run runs fuzz/run (20 s a target); longer runs by hand"),
    (
        r"^docker ",
        (
            "no Docker engine on this project's machines: tests/containers builds the same "
            "Dockerfiles with podman and test_containers.py runs the images' files"
        ),
    ),
    (r"^tests/containers\b", "tests/run runs it (both images, minutes)"),
    (
        r"^(sudo )?podman ",
        "builds or mounts the images: tests/containers and test_containers.py do, in the suite",
    ),
    (
        r"^(mkdir -p ~/qs_ws/src|source /opt/ros/jazzy/setup\.bash)",
        (
            "needs a ROS 2 Jazzy install in /opt/ros/jazzy; test_ros2cli.py runs the block's "
            "ros2 lines with the venv's Jazzy"
        ),
    ),
]
# Shell helpers run as written (files the docs' later commands read).
SHELL = [r"^head -c \d+ \S+ > \S+$"]


# --------------------------------------------------------------------------------------------
# What each line is
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Plan:
    kind: str  # quadsim | background | ros2 | export | shell | not-run
    why: str = ""


def quadsim_argv(ln: Line) -> tuple[list[str], bool]:
    """(argv without a trailing ``&``, whether it had one)."""
    argv = shlex.split(ln.command)
    if argv and argv[-1] == "&":
        return argv[:-1], True
    return argv, False


def own_args(argv: list[str]) -> list[str]:
    """The arguments before ``--ros-args``."""
    return argv[: argv.index("--ros-args")] if "--ros-args" in argv else argv


def runs_until_stopped(argv: list[str]) -> bool:
    args = own_args(argv)
    sub = argv[1] if len(argv) > 1 else ""
    return (sub == "run" and "--duration" not in args) or (
        sub == "replay" and ("--loop" in args or "--live" in args)
    )


def ros2_check_of(ln: Line) -> object | None:
    from test_ros2cli import check_of

    return check_of(ln)


def plan_of(ln: Line) -> Plan | None:
    """How the doc check treats a line of a sh block, or None where no rule knows it."""
    try:
        argv, background = quadsim_argv(ln)
    except ValueError:
        return None
    if not argv:
        return None
    if argv[0] == "quadsim":
        if len(argv) < 2 or argv[1] not in SUBCOMMANDS:
            return None
        return Plan("background" if background else "quadsim")
    if argv[0] == "ros2":
        if ros2_check_of(ln) is None:
            return None
        return Plan("ros2", "run by test_ros2cli.py against the node of its block")
    if argv[0] == "export" and all(re.fullmatch(r"[A-Z_][A-Z0-9_]*=\S*", a) for a in argv[1:]):
        return Plan("export")
    for pat, why in NOT_RUN:
        if re.search(pat, ln.command):
            return Plan("not-run", why)
    if any(re.search(pat, ln.command) for pat in SHELL):
        return Plan("shell")
    return None


def misplaced_commands(path: Path) -> list[str]:
    """``quadsim``/``ros2`` lines in fenced blocks other than sh (where nothing runs them);
    a ```text block may hold ``quadsim`` synopses, a python block is Python."""
    out: list[str] = []
    for f in doc_text.fenced_blocks(path.read_text()):
        if f.lang in doc_text.SH_LANGS or f.lang == "python":
            continue
        for n, ln in f.lines:
            word = ln.split(maxsplit=1)[0] if ln.strip() else ""
            if word == "ros2" or (word == "quadsim" and f.lang != "text"):
                out.append(
                    f"{doc_text.rel(path)}:{n}: `{ln.strip()}` in a ```{f.lang or '(plain)'} "
                    "block: commands go in ```sh blocks (the doc check runs those), synopses "
                    "of quadsim in ```text blocks"
                )
    return out


def synopses(path: Path) -> list[tuple[int, str]]:
    """(line, text) of the ``quadsim`` synopses in the ```text blocks of a doc."""
    return [
        (n, ln.strip())
        for f in doc_text.fenced_blocks(path.read_text())
        if f.lang == "text"
        for n, ln in f.lines
        if ln.strip().startswith("quadsim ")
    ]


def synopsis_parts(text: str) -> tuple[list[str], list[str]]:
    """``quadsim security create-enclave DIR ENCLAVE [--allow-publish T...]`` ->
    (["security", "create-enclave"], ["--allow-publish"]): the subcommand path and the options
    it names before ``--ros-args`` (ROS arguments are not the command's own options)."""
    words = text.split()[1:]
    path = list(itertools.takewhile(lambda w: re.fullmatch(r"[a-z][a-z-]*", w), words))
    own = text.split("--ros-args")[0]
    opts = re.findall(r"(?<![\w-])(--?[A-Za-z][\w-]*)", own)
    return path, [o for o in dict.fromkeys(opts)]


# --------------------------------------------------------------------------------------------
# The binary: its help and whether it has the new vocabulary
# --------------------------------------------------------------------------------------------


def help_text(binary: Path, *path: str) -> str:
    r = subprocess.run(
        [str(binary), *path, "--help"], capture_output=True, text=True, timeout=30, cwd=REPO
    )
    assert r.returncode == 0, f"quadsim {' '.join(path)} --help exited {r.returncode}\n{r.stderr}"
    return r.stdout


# --------------------------------------------------------------------------------------------
# Running a doc's commands
# --------------------------------------------------------------------------------------------


@dataclass
class Proc:
    line: Line
    argv: list[str]
    popen: subprocess.Popen
    out: Path
    err: Path
    t0: float

    def stdout(self) -> str:
        return self.out.read_text(errors="replace")

    def stderr(self) -> str:
        return self.err.read_text(errors="replace")

    def describe(self) -> str:
        return (
            f"{self.line.where()}: $ {shlex.join(self.argv)}\n(exit {self.popen.returncode})\n"
            f"--- stdout\n{self.stdout()[-3000:]}\n--- stderr\n{self.stderr()[-3000:]}"
        )


@dataclass
class Session:
    """One doc file's commands, in one directory."""

    dir: Path
    binary: Path
    domain: int | None
    env: dict[str, str] = field(default_factory=dict)
    background: list[Proc] = field(default_factory=list)
    report: list[str] = field(default_factory=list)
    n: int = 0

    def __post_init__(self) -> None:
        (self.dir / "bin").mkdir(parents=True)
        (self.dir / "bin" / "quadsim").symlink_to(self.binary)
        (self.dir / "config").symlink_to(REPO / "config")
        (self.dir / "tests").mkdir()
        (self.dir / "tests" / "data").symlink_to(REPO / "tests" / "data")
        env = {k: v for k, v in os.environ.items() if not k.startswith("ROS_SECURITY_")}
        env["PATH"] = f"{self.dir / 'bin'}{os.pathsep}{env.get('PATH', '')}"
        env["HOME"] = str(self.dir)
        env.pop("ROS_DOMAIN_ID", None)
        if self.domain is not None:
            env["ROS_DOMAIN_ID"] = str(self.domain)
        self.env = env

    def say(self, ln: Line, status: str, detail: str = "") -> None:
        self.report.append(f"  {status:<12} {ln.where()} {ln.command}{detail and '  ' + detail}")

    def export(self, ln: Line) -> None:
        for a in shlex.split(ln.command)[1:]:
            k, _, v = a.partition("=")
            self.env[k] = re.sub(r"(^|:)~(?=/|$)", lambda m: m[1] + self.env["HOME"], v)
        self.say(ln, "set")

    def spawn(self, ln: Line, argv: list[str]) -> Proc:
        """Runs the line as written (a trailing ``&`` aside); ``argv`` is its quadsim command
        (``[]`` for a shell line)."""
        self.n += 1
        out, err = self.dir / f"cmd{self.n}.stdout", self.dir / f"cmd{self.n}.stderr"
        command = ln.command.rstrip().removesuffix("&").rstrip()
        with open(out, "wb") as o, open(err, "wb") as e:
            p = subprocess.Popen(
                ["bash", "-c", f"exec {command}" if argv else command],
                cwd=self.dir,
                env=self.env,
                stdout=o,
                stderr=e,
                start_new_session=True,
            )
        return Proc(ln, argv or [command], p, out, err, time.monotonic())

    def shell(self, ln: Line) -> None:
        proc = self.spawn(ln, [])
        self.wait(proc, FINITE_TIMEOUT)
        assert proc.popen.returncode == 0, proc.describe()
        self.say(ln, "ran")

    def wait(self, proc: Proc, timeout: float) -> None:
        try:
            proc.popen.wait(timeout)
        except subprocess.TimeoutExpired:
            os.killpg(proc.popen.pid, signal.SIGKILL)
            proc.popen.wait()
            raise AssertionError(f"did not end within {timeout:.0f} s\n{proc.describe()}")

    def quadsim(self, ln: Line, background: bool) -> None:
        argv, _ = quadsim_argv(ln)
        proc = self.spawn(ln, argv)
        if runs_until_stopped(argv):
            self.come_up(proc)
            if background:
                self.background.append(proc)
                self.say(ln, "up")
                return
            self.stop(proc)
        else:
            assert not background, f"{ln.where()}: a command that ends by itself, with &"
            self.wait(proc, FINITE_TIMEOUT)
            assert proc.popen.returncode == 0, proc.describe()
            self.check_outputs(proc)
        self.say(ln, "ok", f"({time.monotonic() - proc.t0:.1f} s)")

    def come_up(self, proc: Proc) -> None:
        sub, args = proc.argv[1], own_args(proc.argv)
        marks: list[re.Pattern] = []
        if sub == "run":
            marks.append(READY)
        if "--live" in args:
            marks.append(LIVE_READY)
        deadline = proc.t0 + (READY_TIMEOUT if marks else REPLAY_ALIVE)
        while time.monotonic() < deadline:
            if proc.popen.poll() is not None:
                raise AssertionError(f"ended before it was stopped\n{proc.describe()}")
            up = all(m.search(proc.stderr()) for m in marks)
            # A replay runs a while before it is stopped: it has published something by then.
            if marks and up and (sub != "replay" or time.monotonic() - proc.t0 >= REPLAY_ALIVE):
                return
            time.sleep(0.05)
        if marks:
            os.killpg(proc.popen.pid, signal.SIGKILL)
            proc.popen.wait()
            want = " and ".join(repr(m.pattern) for m in marks)
            raise AssertionError(f"not up in {READY_TIMEOUT:.0f} s (no {want})\n{proc.describe()}")

    def stop(self, proc: Proc) -> None:
        proc.popen.send_signal(signal.SIGINT)
        self.wait(proc, STOP_TIMEOUT)
        assert proc.popen.returncode == 0, f"exit {proc.popen.returncode} after SIGINT\n" + (
            proc.describe()
        )
        self.check_outputs(proc)

    def end_block(self) -> None:
        while self.background:
            proc = self.background.pop(0)
            self.stop(proc)
            self.say(proc.line, "stopped", "(SIGINT at the end of its block: exit 0)")

    def check_outputs(self, proc: Proc) -> None:
        """What a command must leave: a node session its finalized recording (when it records),
        a replay the messages it published, sim/plot/salvage their output files."""
        sub, args = proc.argv[1], own_args(proc.argv)
        out = proc.stdout()
        if sub == "run":
            summary = parse_run_summary(out)
            if summary.record_path is not None:
                assert_finalized(self.dir / summary.record_path, proc)
            else:
                assert "--no-record" in args, f"no recording reported\n{proc.describe()}"
        elif sub == "sim":
            path = parse_summary(out)["path"]
            if path is not None:
                assert_finalized(self.dir / path, proc)
        elif sub == "replay":
            m = REPLAYED.search(out)
            assert m and int(m[1]) > 0 and int(m[2]) == 0, f"published nothing\n{proc.describe()}"
        for flag in ("-o", "--output", "--out", "--record", "--csv"):
            if flag in args and sub in ("plot", "salvage", "sim"):
                f = self.dir / args[args.index(flag) + 1]
                assert f.is_file() and f.stat().st_size > 0, f"no {f.name}\n{proc.describe()}"
                if f.suffix == ".mcap":
                    assert_finalized(f, proc)
        if sub == "salvage" and "-o" not in args and "--output" not in args:
            assert_finalized(self.dir / args[-1], proc)


def assert_finalized(path: Path, proc: Proc) -> None:
    assert path.is_file(), f"{path} was not written\n{proc.describe()}"
    data = path.read_bytes()
    assert data.startswith(MCAP_MAGIC) and data.endswith(MCAP_MAGIC), (
        f"{path.name} is not a finalized MCAP (no closing magic)\n{proc.describe()}"
    )
    with open(path, "rb") as f:
        assert make_reader(f).get_summary() is not None, f"{path.name}: no summary"


# --------------------------------------------------------------------------------------------
# The tests
# --------------------------------------------------------------------------------------------

DOCS = doc_text.doc_files()
DOC_IDS = [doc_text.rel(p) for p in DOCS]


@pytest.mark.parametrize("path", DOCS, ids=DOC_IDS)
def test_tables_parse(path: Path) -> None:
    problems = doc_text.table_problems(path.read_text())
    assert not problems, "\n".join(f"{doc_text.rel(path)}:{n}: {p}" for n, p in problems)


@pytest.mark.parametrize("path", DOCS, ids=DOC_IDS)
def test_relative_links_resolve(path: Path) -> None:
    problems = doc_text.link_problems(path)
    assert not problems, "\n".join(f"{doc_text.rel(path)}:{n}: {p}" for n, p in problems)


def test_every_doc_command_is_known() -> None:
    """Every line of every sh block of the docs is run here, run by test_ros2cli.py, applied
    (export), or listed in NOT_RUN with its reason; no quadsim or ros2 line outside sh blocks
    (synopses in text blocks aside)."""
    unknown = [
        f"{ln.where()}: `{ln.command}`: no test knows how to run this line: make it a quadsim "
        "command this check runs, a ros2 command with a check in test_ros2cli.py (CHECKS), or "
        "add a rule with the reason to NOT_RUN in tests/python/test_docs.py"
        for ln in doc_text.doc_sh_lines()
        if plan_of(ln) is None
    ]
    unknown += [m for p in DOCS for m in misplaced_commands(p)]
    assert not unknown, "\n".join(unknown)


def test_docs_hold_the_commands_they_teach() -> None:
    """The README's quick starts and the pages that teach a command keep a runnable example of
    it (so test_doc_commands exercises each subcommand)."""
    subs = {
        argv[1]
        for ln in doc_text.doc_sh_lines()
        if (p := plan_of(ln)) and p.kind in ("quadsim", "background")
        for argv in [quadsim_argv(ln)[0]]
    }
    assert subs == set(SUBCOMMANDS), f"no runnable example of {set(SUBCOMMANDS) - subs}"


def test_synopses_name_real_options(quadsim_bin: Path) -> None:
    """Every option a ```text synopsis names is in that command's ``--help``."""
    bad: list[str] = []
    for path in DOCS:
        for n, text in synopses(path):
            sub, opts = synopsis_parts(text)
            assert sub and sub[0] in SUBCOMMANDS, f"{doc_text.rel(path)}:{n}: {text}"
            help_ = help_text(quadsim_bin, *sub)
            missing = [
                o for o in opts if not re.search(rf"(?<![\w-]){re.escape(o)}(?![\w-])", help_)
            ]
            if missing:
                bad.append(
                    f"{doc_text.rel(path)}:{n}: {missing} not in `quadsim {' '.join(sub)} --help`"
                )
    assert not bad, "\n".join(bad)


def doc_command_files() -> list[pytest.param]:
    return [
        pytest.param(p, id=doc_text.rel(p))
        for p in DOCS
        if any(
            (pl := plan_of(ln)) is not None and pl.kind in ("quadsim", "background")
            for ln in doc_text.sh_lines(p.read_text(), doc_text.rel(p))
        )
    ]


def opens_dds(lines: list[Line]) -> bool:
    return any(
        (pl := plan_of(ln)) is not None
        and pl.kind in ("quadsim", "background")
        and quadsim_argv(ln)[0][1] in ("run", "replay")
        for ln in lines
    )


@pytest.mark.parametrize("path", doc_command_files())
def test_doc_commands(path: Path, tmp_path: Path, capsys) -> None:
    """A doc's quadsim lines, in order, as written, in one directory (see the module's
    docstring)."""
    lines = doc_text.sh_lines(path.read_text(), doc_text.rel(path))
    binary = find_quadsim_bin()
    domain = take_dds_domain() if opens_dds(lines) else None
    s = Session(tmp_path / "session", binary, domain)
    t0 = time.monotonic()
    block = None
    handlers: dict[str, Callable[[Line], None]] = {
        "quadsim": lambda ln: s.quadsim(ln, background=False),
        "background": lambda ln: s.quadsim(ln, background=True),
        "export": s.export,
        "shell": s.shell,
        "ros2": lambda ln: s.say(ln, "ros2", "(test_ros2cli.py)"),
        "not-run": lambda ln: s.say(ln, "not run"),
    }
    try:
        for ln in lines:
            if ln.block != block:
                s.end_block()
                block = ln.block
            plan = plan_of(ln)
            assert plan is not None, f"{ln.where()}: no rule for `{ln.command}`"
            handlers[plan.kind](ln)
        s.end_block()
    finally:
        for proc in s.background:
            if proc.popen.poll() is None:
                os.killpg(proc.popen.pid, signal.SIGKILL)
                proc.popen.wait()
        with capsys.disabled():
            print(f"\n[doc check {doc_text.rel(path)}: {time.monotonic() - t0:.1f} s]")
            print("\n".join(s.report))


# --------------------------------------------------------------------------------------------
# The check's own parsing
# --------------------------------------------------------------------------------------------


def test_doc_text_parsing(tmp_path: Path) -> None:
    text = """# A page

| a | b |
|---|---|
| 1 | `x\\|y` |

| c | d |

- item
  ```sh
  quadsim sim s.yaml \\
      -o x.mcap   # a comment
  ```
See [b](b.md#the-node-quadsim-run), [gone](nope.md), [self](#a-page), [bad](#nope),
`[not a link](x.md)`, [web](https://example.org).
"""
    (tmp_path / "docs").mkdir()
    page = tmp_path / "docs" / "a.md"
    page.write_text(text)
    (tmp_path / "docs" / "b.md").write_text("## The node: `quadsim run`\n")
    assert [n for n, _ in doc_text.table_problems(text)] == [7]
    assert "breaks the table" in doc_text.table_problems(text)[0][1]
    lines = doc_text.sh_lines(text, "docs/a.md")
    assert [(ln.lineno, ln.command, ln.comment) for ln in lines] == [
        (11, "quadsim sim s.yaml     -o x.mcap", "a comment")
    ]
    assert [p for _, p in doc_text.link_problems(page, tmp_path)] == [
        "nope.md: no such file (docs/nope.md)",
        "#nope: no heading with the anchor #nope in a.md",
    ]
    assert synopsis_parts("quadsim run [-o|--output FILE | --no-record] [--ros-args -p k:=v]") == (
        ["run"],
        ["-o", "--output", "--no-record"],
    )
