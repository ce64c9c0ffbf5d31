"""The environment that runs a Python subprocess with rclpy (the Jazzy wheels of this venv) on a
chosen RMW: ``rmw_fastrtps_cpp`` (the wheels' own) or ``rmw_cyclonedds_cpp`` (when a Jazzy build of
it is in the venv: ``<venv>/lib/librmw_cyclonedds_cpp.so``; PyPI has no wheel of it and the suite
does not build it, see docs/testing.md). rclpy in one process uses one RMW, so a test that wants
Cyclone DDS runs rclpy in a child process::

    from rmw import rmw_env
    subprocess.run([sys.executable, "client.py"], env=rmw_env("rmw_cyclonedds_cpp"))

How: the wheels' librcl and rclpy link ``librmw_fastrtps_cpp.so`` by name, so the Cyclone
environment puts ``<venv>/lib/rmw_cyclonedds_cpp/`` (where that name is a link to
``librmw_cyclonedds_cpp.so``) first on ``LD_LIBRARY_PATH`` and sets
``RMW_IMPLEMENTATION=rmw_cyclonedds_cpp`` (which rcl checks against the loaded RMW). The wheels'
bootstrapper (``ros_wheels_bootstrapper.pth``) re-executes Python with ``LD_LIBRARY_PATH`` rebuilt
from a set, in no fixed order, unless ``_ROS_WHEELS_BOOTSTRAP_COMPLETE=1``: the environment sets
that and lists the wheels' library directories (``<venv>/lib``, ``site-packages/ros_*.libs``)
itself, in a fixed order."""

from __future__ import annotations

import os
import re
import sys
import sysconfig
from collections.abc import Mapping
from pathlib import Path

RMWS = ("rmw_fastrtps_cpp", "rmw_cyclonedds_cpp")

WHERE = (
    "a Jazzy rmw_cyclonedds_cpp in <venv>/lib, with lib/rmw_cyclonedds_cpp/librmw_fastrtps_cpp.so "
    "a link to it (not on PyPI, not built by the suite: docs/testing.md)"
)

RMW_WARNING = re.compile(
    r"Failed to parse type hash|\[(?:WARN|ERROR|FATAL)\]|\b(?:warning|error)\b", re.IGNORECASE
)
"""What an rclpy process on either RMW prints (to stderr; Fast DDS's log to stdout) when the RMW (or rcl or the DDS under
it) warns: rcutils' ``[WARN]``/``[ERROR]`` log lines (rmw_cyclonedds_cpp's ``Failed to parse
type hash`` among them) and Fast DDS's and Cyclone DDS's own ``... Warning``/``Error`` lines."""


def cyclonedds_dir(prefix: str | Path | None = None) -> Path:
    """``<venv>/lib/rmw_cyclonedds_cpp``: the directory in which ``librmw_fastrtps_cpp.so`` is
    rmw_cyclonedds_cpp (``prefix``: the venv, default this Python's)."""
    return Path(prefix or sys.prefix) / "lib" / "rmw_cyclonedds_cpp"


def cyclonedds_missing(prefix: str | Path | None = None) -> str | None:
    """Why rclpy cannot run on rmw_cyclonedds_cpp here, or None when it can."""
    link = cyclonedds_dir(prefix) / "librmw_fastrtps_cpp.so"
    if not link.is_file():
        return f"{link} missing: needs {WHERE}"
    return None


def rmw_env(
    rmw: str, base: Mapping[str, str] | None = None, prefix: str | Path | None = None
) -> dict[str, str]:
    """The environment (``base``, default ``os.environ``, plus what :mod:`rmw` explains) for a
    subprocess of this venv's Python (or of ``prefix``'s) whose rclpy runs on ``rmw``.
    Raises ``ValueError`` for an unknown RMW and ``FileNotFoundError`` when rmw_cyclonedds_cpp
    is asked for and not built."""
    if rmw not in RMWS:
        raise ValueError(f"unknown RMW {rmw!r}: one of {RMWS}")
    prefix = Path(prefix or sys.prefix)
    env = dict(os.environ if base is None else base)
    site = Path(sysconfig.get_path("purelib", vars={"base": str(prefix), "platbase": str(prefix)}))
    dirs = [prefix / "lib", *sorted(site.glob("ros_*.libs"))]
    if rmw == "rmw_cyclonedds_cpp":
        why = cyclonedds_missing(prefix)
        if why is not None:
            raise FileNotFoundError(why)
        dirs.insert(0, cyclonedds_dir(prefix))
    ours = [str(d) for d in dirs]
    # What the caller had (a bootstrapped parent has the wheel directories in some order): after
    # ours, without the directories ours list.
    rest = [p for p in env.get("LD_LIBRARY_PATH", "").split(os.pathsep) if p and p not in ours]
    rest = [p for p in rest if Path(p) != cyclonedds_dir(prefix)]
    env["LD_LIBRARY_PATH"] = os.pathsep.join(ours + rest)
    env["_ROS_WHEELS_BOOTSTRAP_COMPLETE"] = "1"
    env["RMW_IMPLEMENTATION"] = rmw
    return env


TYPE_HASH = re.compile(r"Failed to parse type hash for topic '(?P<topic>[^']*)'")
"""rmw_cyclonedds_cpp's warning about a remote endpoint whose USER_DATA carries no
``typehash=RIHS01_...;`` (a ROS 2 Jazzy endpoint has one; a plain DDS one has no USER_DATA)."""

_ANSI = re.compile(r"\x1b\[[0-9;]*m")


def rmw_warnings(text: str) -> list[str]:
    """The lines of a process's output that :data:`RMW_WARNING` matches, without the terminal
    colours Fast DDS's log puts in them."""
    lines = (_ANSI.sub("", ln) for ln in text.splitlines())
    return [ln for ln in lines if RMW_WARNING.search(ln)]
