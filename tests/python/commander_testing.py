"""pytest helpers for suites that fly the node with a Commander (imports pytest).

* :data:`BACKENDS` — the backends every commander test runs with.
* :func:`require_backend` — skips, loudly and with the reason, when a backend cannot run here.
* :data:`with_backends` — ``@with_backends`` parametrizes a test's ``backend`` argument over
  :data:`BACKENDS`; the test starts with ``require_backend(backend)``.
* :func:`recording_metadata` — the metadata records of a finalized recording.
"""

from __future__ import annotations

import importlib

import pytest

BACKENDS = ("cyclonedds", "rclpy")

RCLPY_SKIP = "rclpy backend not tested here: {why}; tests/run installs it"


def rclpy_missing() -> str | None:
    """Why the rclpy backend cannot run here, or None when it can (rclpy and quadsim_msgs
    importable: tests/run installs Jazzy from PyPI and builds msg/ into the venv). Any RMW
    serves: the node answers both the rmw_fastrtps and the rmw_cyclonedds service forms."""
    try:
        importlib.import_module("rclpy")
    except ImportError as e:
        return f"rclpy not importable ({e})"
    try:
        importlib.import_module("quadsim_msgs.msg")
    except ImportError as e:
        return f"quadsim_msgs not importable ({e}): run tests/jazzy/build-msgs"
    return None


def require_backend(name: str) -> str:
    """``name`` when that backend can run here, else :func:`pytest.skip` with the reason (only
    where rclpy or quadsim_msgs is not installed: tests/run installs both, so there every
    commander and mission test runs with both backends)."""
    if name == "rclpy":
        why = rclpy_missing()
        if why is not None:
            pytest.skip(RCLPY_SKIP.format(why=why))
    elif name == "cyclonedds":
        try:
            importlib.import_module("cyclonedds")
        except ImportError as e:  # pragma: no cover - in requirements.txt
            pytest.fail(f"cyclonedds not importable ({e}): pip install -r requirements.txt")
    else:
        raise ValueError(f"unknown backend {name!r}")
    return name


with_backends = pytest.mark.parametrize("backend", BACKENDS)
"""Runs a test once per backend (``backend`` argument); the test calls
:func:`require_backend` first, which skips where that backend cannot run."""


def recording_metadata(path) -> dict[str, dict[str, str]]:
    """The metadata records of a finalized recording (``quadsim``, ``quadsim.stats``, ...), read
    with ``mcap`` without decoding any message."""
    from mcap.reader import make_reader

    with open(path, "rb") as f:
        return {m.name: dict(m.metadata) for m in make_reader(f).iter_metadata()}
