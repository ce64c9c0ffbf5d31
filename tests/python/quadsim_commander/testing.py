"""pytest helpers for suites that fly the node with a Commander (imports pytest).

* :data:`BACKENDS` — the backends every commander test runs with.
* :func:`require_backend` — skips, loudly and with the reason, when a backend cannot run here.
* :data:`with_backends` — ``@with_backends`` parametrizes a test's ``backend`` argument over
  :data:`BACKENDS`; the test starts with ``require_backend(backend)``.
* :func:`recording_metadata` — the metadata records of a finalized recording.
"""

from __future__ import annotations

import importlib
import os

import pytest

BACKENDS = ("cyclonedds", "rclpy")

RCLPY_SKIP = "rclpy backend not tested here: {why}; run in docker/jazzy"


def rclpy_missing() -> str | None:
    """Why the rclpy backend cannot run here, or None when it can. Selects rmw_cyclonedds_cpp
    when ``RMW_IMPLEMENTATION`` is unset (the node's services use its wire form)."""
    try:
        importlib.import_module("rclpy")
    except ImportError as e:
        return f"rclpy not importable ({e})"
    try:
        importlib.import_module("quadsim_msgs.msg")
    except ImportError as e:
        return f"quadsim_msgs not importable ({e}): colcon build msg/ and source install/setup.bash"
    rmw = os.environ.get("RMW_IMPLEMENTATION")
    if rmw is None:
        try:
            from ament_index_python.packages import get_package_prefix

            get_package_prefix("rmw_cyclonedds_cpp")
        except Exception as e:  # PackageNotFoundError, or no ament_index_python
            return (
                f"rmw_cyclonedds_cpp not installed ({type(e).__name__}: {e}); the node's "
                "services use the rmw_cyclonedds wire form"
            )
        os.environ["RMW_IMPLEMENTATION"] = "rmw_cyclonedds_cpp"
    elif rmw != "rmw_cyclonedds_cpp":
        return (
            f"RMW_IMPLEMENTATION={rmw}: the node's ~/reset and ~/step use the rmw_cyclonedds "
            "wire form; run with RMW_IMPLEMENTATION=rmw_cyclonedds_cpp"
        )
    return None


def require_backend(name: str) -> str:
    """``name`` when that backend can run here, else :func:`pytest.skip` with the reason."""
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
