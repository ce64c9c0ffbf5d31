"""Shared helpers for quadsim's pytest suite.

* :func:`quadsim_bin` finds the binary (``$QUADSIM_BIN``, default ``<repo>/target/release/quadsim``).
* :func:`run_sim` flies a scenario with ``quadsim sim`` and parses the summary line it prints.
* :func:`read_mcap` decodes a recording (Python ``mcap`` + ``mcap-ros2-support``) into numpy
  arrays per topic.

The helpers are plain functions (importable as ``from conftest import ...``); the fixtures below
wrap them.
"""

from __future__ import annotations

import os
import re
import subprocess
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

REPO = Path(__file__).resolve().parents[2]
CONFIG_DIR = REPO / "config"
SCENARIO_DIR = CONFIG_DIR / "scenarios"
SEED_CONFIG = CONFIG_DIR / "seed.yaml"

STATE_TOPICS = ("/quad/pose", "/quad/twist", "/quad/odom", "/quad/imu")
CMD_TOPIC = "/quad/cmd"


# --------------------------------------------------------------------------------------------
# The binary and `quadsim sim`
# --------------------------------------------------------------------------------------------


def find_quadsim_bin() -> Path:
    """The quadsim binary: ``$QUADSIM_BIN`` or ``<repo>/target/release/quadsim``. Fails (never
    skips) with a clear message when it is missing."""
    env = os.environ.get("QUADSIM_BIN")
    path = Path(env) if env else REPO / "target" / "release" / "quadsim"
    if not (path.is_file() and os.access(path, os.X_OK)):
        how = "$QUADSIM_BIN" if env else "the default location (set QUADSIM_BIN to override)"
        pytest.fail(
            f"quadsim binary not found or not executable at {path} ({how}); "
            f"build it with `cargo build --release` in {REPO}",
            pytrace=False,
        )
    return path


_FLOATS = r"\[([^\]]*)\]"
_SUMMARY = re.compile(
    r"quadsim sim: (?P<ticks>\d+) ticks, (?P<sim_s>[0-9.]+) s sim in .*?; "
    rf"final p={_FLOATS} q={_FLOATS} v={_FLOATS} w={_FLOATS}; "
    r"saturated ticks (?P<saturated>\d+)"
    r"(?:; wrote (?P<path>.+) \((?P<messages>\d+) messages\))?\s*$"
)


def _vec(text: str) -> np.ndarray:
    return np.array([float(x) for x in text.split(",")], dtype=np.float64)


def parse_summary(stdout: str) -> dict[str, Any]:
    """Parses the last stdout line of ``quadsim sim`` into
    ``{ticks, sim_time, p, q (w,x,y,z), v, w, saturated_ticks, path, messages}``.
    Floats are parsed from Rust's shortest round-trip repr, so they are bit-exact."""
    lines = [ln for ln in stdout.splitlines() if ln.strip()]
    assert lines, "quadsim sim printed nothing"
    m = _SUMMARY.search(lines[-1])
    assert m, f"unexpected summary line from quadsim sim: {lines[-1]!r}"
    p, q, v, w = (_vec(m.group(i)) for i in (3, 4, 5, 6))
    return {
        "ticks": int(m["ticks"]),
        "sim_time": float(m["sim_s"]),
        "p": p,
        "q": q,
        "v": v,
        "w": w,
        "saturated_ticks": int(m["saturated"]),
        "path": m["path"],
        "messages": int(m["messages"]) if m["messages"] else None,
    }


def _as_file(directory: Path, name: str, text_or_path: str | Path) -> Path:
    """A ``Path`` (or a ``str`` naming an existing file) is used as is; any other ``str`` is YAML
    text, written to ``directory/name``."""
    if isinstance(text_or_path, Path):
        return text_or_path
    if "\n" not in text_or_path and Path(text_or_path).is_file():
        return Path(text_or_path)
    f = directory / name
    f.write_text(text_or_path)
    return f


def run_sim(
    tmp_path: Path,
    scenario: str | Path,
    config: str | Path | None = None,
    name: str = "run",
) -> tuple[Path, dict[str, Any]]:
    """Runs ``quadsim sim S [--config C] -o tmp_path/<name>.mcap``.

    ``scenario``/``config`` are paths or YAML text. Returns the MCAP path and the parsed final
    state (see :func:`parse_summary`)."""
    tmp_path.mkdir(parents=True, exist_ok=True)
    scen = _as_file(tmp_path, f"{name}.scenario.yaml", scenario)
    out = tmp_path / f"{name}.mcap"
    cmd = [str(find_quadsim_bin()), "sim", str(scen), "-o", str(out)]
    if config is not None:
        cmd += ["--config", str(_as_file(tmp_path, f"{name}.config.yaml", config))]
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=120, cwd=tmp_path)
    assert res.returncode == 0, (
        f"{' '.join(cmd)} exited {res.returncode}\nstdout:\n{res.stdout}\nstderr:\n{res.stderr}"
    )
    final = parse_summary(res.stdout)
    assert final["path"] == str(out), f"sim wrote {final['path']!r}, expected {out}"
    assert out.is_file(), f"{out} was not written"
    return out, final


# --------------------------------------------------------------------------------------------
# Reading recordings
# --------------------------------------------------------------------------------------------


@dataclass
class TopicData:
    """One topic of a recording: ``log_time``/``stamp`` in ns (int64) and named numeric fields,
    each an array with one row per message. ``messages`` keeps the decoded objects when asked."""

    log_time: np.ndarray
    stamp: np.ndarray
    fields: dict[str, np.ndarray]
    messages: list[Any] = field(default_factory=list)

    def __getitem__(self, key: str) -> np.ndarray:
        return self.fields[key]

    def __len__(self) -> int:
        return len(self.log_time)


def _xyz(v: Any) -> list[float]:
    return [v.x, v.y, v.z]


def _wxyz(q: Any) -> list[float]:
    return [q.w, q.x, q.y, q.z]


# Message type -> {field name: extractor}. Quaternions come out as [w, x, y, z].
_EXTRACT: dict[str, dict[str, Callable[[Any], list[float]]]] = {
    "geometry_msgs/msg/PoseStamped": {
        "p": lambda m: _xyz(m.pose.position),
        "q": lambda m: _wxyz(m.pose.orientation),
    },
    "geometry_msgs/msg/TwistStamped": {
        "linear": lambda m: _xyz(m.twist.linear),
        "angular": lambda m: _xyz(m.twist.angular),
    },
    "nav_msgs/msg/Odometry": {
        "p": lambda m: _xyz(m.pose.pose.position),
        "q": lambda m: _wxyz(m.pose.pose.orientation),
        "linear": lambda m: _xyz(m.twist.twist.linear),
        "angular": lambda m: _xyz(m.twist.twist.angular),
    },
    "sensor_msgs/msg/Imu": {
        "q": lambda m: _wxyz(m.orientation),
        "gyro": lambda m: _xyz(m.angular_velocity),
        "accel": lambda m: _xyz(m.linear_acceleration),
    },
    "quadsim_msgs/msg/Command": {
        "mode": lambda m: [m.mode],
        "u": lambda m: list(m.u),
    },
}


def read_mcap(
    path: Path, keep_messages: bool = False, topics: Sequence[str] | None = None
) -> dict[str, TopicData]:
    """Decodes the messages of ``path`` (all, or those on ``topics``) with ``mcap`` +
    ``mcap_ros2`` into per-topic arrays (in log-time order). ``stamp`` is ``header.stamp``, or
    the log time for a message without a header (/tf, /clock of node recordings)."""
    rows: dict[str, dict[str, list]] = {}
    kept: dict[str, list[Any]] = {}
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for schema, channel, message, decoded in reader.iter_decoded_messages(
            topics=list(topics) if topics is not None else None, log_time_order=True
        ):
            extract = _EXTRACT.get(schema.name, {})
            r = rows.setdefault(
                channel.topic, {"log_time": [], "stamp": [], **{k: [] for k in extract}}
            )
            r["log_time"].append(message.log_time)
            header = getattr(decoded, "header", None)
            if header is None:
                r["stamp"].append(message.log_time)
            else:
                r["stamp"].append(header.stamp.sec * 1_000_000_000 + header.stamp.nanosec)
            for k, fn in extract.items():
                r[k].append(fn(decoded))
            if keep_messages:
                kept.setdefault(channel.topic, []).append(decoded)
    out: dict[str, TopicData] = {}
    for topic, r in rows.items():
        out[topic] = TopicData(
            log_time=np.array(r.pop("log_time"), dtype=np.int64),
            stamp=np.array(r.pop("stamp"), dtype=np.int64),
            fields={k: np.array(v, dtype=np.float64) for k, v in r.items()},
            messages=kept.get(topic, []),
        )
    return out


def state_array(data: dict[str, TopicData]) -> np.ndarray:
    """The recorded 13-state ``[p, q(w,x,y,z), v(world), ω(body)]`` per tick, (N, 13): p and q from
    /quad/pose, v from /quad/twist linear, ω from /quad/odom twist angular."""
    return np.hstack(
        [
            data["/quad/pose"]["p"],
            data["/quad/pose"]["q"],
            data["/quad/twist"]["linear"],
            data["/quad/odom"]["angular"],
        ]
    )


# --------------------------------------------------------------------------------------------
# Fixtures
# --------------------------------------------------------------------------------------------


@pytest.fixture(scope="session")
def quadsim_bin() -> Path:
    return find_quadsim_bin()


# --------------------------------------------------------------------------------------------
# DDS: the node as a subprocess and a Cyclone DDS peer (tests/python/quadsim_dds)
# --------------------------------------------------------------------------------------------

DDS_OPT_IN = ("QUADSIM_DDS_ISOLATED", "QUADSIM_ALLOW_HOST_DDS")


def require_isolated_dds() -> None:
    """Fails (never skips) unless DDS traffic is allowed here: ``tests/isolated`` sets
    ``QUADSIM_DDS_ISOLATED=1`` (a private network namespace); ``QUADSIM_ALLOW_HOST_DDS=1`` is the
    explicit opt-in to the host network."""
    if not any(os.environ.get(k) == "1" for k in DDS_OPT_IN):
        pytest.fail(
            "refusing to open DDS participants outside a private network namespace: run pytest "
            "as `tests/isolated .venv/bin/python -m pytest tests/python` (sets "
            "QUADSIM_DDS_ISOLATED=1), or set QUADSIM_ALLOW_HOST_DDS=1 to put DDS traffic on "
            "this host's network on purpose",
            pytrace=False,
        )


# Each test gets its own domain, so a node left over from one test never talks to the next.
_next_domain = iter(range(int(os.environ.get("QUADSIM_TEST_DOMAIN_BASE", "40")), 233))


def take_dds_domain() -> int:
    """A ROS_DOMAIN_ID no other test of this session uses (checks the DDS isolation first): what
    :func:`dds_domain` gives, for a module-scoped fixture."""
    require_isolated_dds()
    try:
        return next(_next_domain)
    except StopIteration:
        pytest.fail("ran out of DDS domain ids (233 per session)", pytrace=False)


@pytest.fixture
def dds_domain() -> int:
    """A ROS_DOMAIN_ID no other test of this session uses (checks the DDS isolation first)."""
    return take_dds_domain()


@pytest.fixture
def start_node(quadsim_bin: Path, dds_domain: int, tmp_path: Path):
    """``start_node(params={...}, record=True, ros_args=(), extra_args=(), name="node")`` starts
    ``quadsim run`` on the test's domain (recording to ``tmp_path/<name>.mcap`` unless
    ``record=False``), waits until DDS is up and returns the :class:`NodeProcess`. Nodes still
    running at teardown are killed."""
    from quadsim_dds.launch import NodeProcess

    nodes: list[NodeProcess] = []

    def start(
        params: dict[str, Any] | None = None,
        record: bool = True,
        ros_args: tuple[str, ...] = (),
        extra_args: tuple[str, ...] = (),
        name: str = "node",
    ) -> NodeProcess:
        n = NodeProcess(
            quadsim_bin,
            dds_domain,
            tmp_path,
            params=params or {},
            record=tmp_path / f"{name}.mcap" if record else None,
            extra_args=extra_args,
            ros_args=ros_args,
            name=name,
        )
        nodes.append(n)
        return n.start()

    yield start
    for n in nodes:
        n.kill()


@pytest.fixture
def make_peer(dds_domain: int):
    """``make_peer(namespace="/quad", node="quadsim")``: a :class:`quadsim_dds.Peer` on the
    test's domain, closed at teardown."""
    from quadsim_dds.peer import Peer

    peers: list[Peer] = []

    def make(namespace: str = "/quad", node: str = "quadsim") -> Peer:
        p = Peer(dds_domain, namespace=namespace, node=node)
        peers.append(p)
        return p

    yield make
    for p in peers:
        p.close()
