"""The rclpy tests again with rclpy on rmw_cyclonedds_cpp (when a Jazzy build of it is in the
venv: tests/python/rmw.py; else skipped, with the reason): rclpy uses one RMW per process, so each
module below runs in a child pytest whose environment (:func:`rmw.rmw_env`) puts rclpy on Cyclone DDS. Together they
cover the pose subscription at 1 kHz, the type hashes, ``~/step`` and ``~/reset``, parameters
listed, got and set, lockstep with use_sim_time, the RViz topics, every Simulation Interfaces
call, and commands published by the commander's rclpy backend. Every test of each module passes
there, and the child prints no RMW warning on stderr: no ``Failed to parse type hash`` either,
for any endpoint of the node, of rclpy or of the raw Cyclone DDS peer (which announces its types'
hashes: test_peer_type_hashes.py)."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from commander_testing import rclpy_missing
from conftest import find_quadsim_bin, require_isolated_dds
from rmw import TYPE_HASH, cyclonedds_dir, cyclonedds_missing, rmw_env, rmw_warnings

WHY = rclpy_missing() or cyclonedds_missing()
pytestmark = pytest.mark.skipif(WHY is not None, reason=f"rclpy on Cyclone DDS not here: {WHY}")

HERE = Path(__file__).parent
# (module, -k expression): the rclpy tests. The commander tests run their rclpy backend only.
MODULES = [
    ("test_rclpy_jazzy.py", None),
    ("test_sim_interfaces.py", None),
    ("test_mission_hover.py", "rclpy"),
    # Every `ros2` line of README.md and docs/*.md, and the other ros2 commands, on Cyclone
    # (when ros2cli is here).
    ("test_ros2cli.py", None),
]
# The child's own DDS domains, 20 for each module (the domains go up to 232): no node of this
# session's earlier tests (which take them from 40 up) is running by now.
DOMAIN_BASE = 140
FIGURE = re.compile(r"^rclpy \(rmw_|^lockstep played|^WARNING: machine saturated")


@pytest.fixture(scope="module", params=MODULES, ids=[m for m, _ in MODULES])
def child(request) -> subprocess.CompletedProcess:
    """The child pytest of one module on rmw_cyclonedds_cpp (``-s``, so that what rclpy and the
    RMW print reaches the child's stderr; pytest's own report goes to stdout)."""
    if os.environ.get("RMW_IMPLEMENTATION") == "rmw_cyclonedds_cpp":
        pytest.fail("already on rmw_cyclonedds_cpp: run this module under Fast DDS", pytrace=False)
    require_isolated_dds()
    module, k = request.param
    if module == "test_ros2cli.py" and not (Path(sys.prefix) / "bin" / "ros2").is_file():
        pytest.skip(f"Jazzy's ros2 command not here: no {Path(sys.prefix) / 'bin' / 'ros2'}")
    env = rmw_env("rmw_cyclonedds_cpp")
    env["QUADSIM_BIN"] = str(find_quadsim_bin())
    env["QUADSIM_TEST_DOMAIN_BASE"] = str(DOMAIN_BASE + 20 * MODULES.index(request.param))
    args = [sys.executable, "-m", "pytest", str(HERE / module), "-q", "-s", "-rs"]
    args += ["-p", "no:cacheprovider"] + (["-k", k] if k else [])
    run = subprocess.run(args, env=env, cwd=HERE, capture_output=True, text=True, timeout=600)
    return run


def test_passes_with_rclpy_on_cyclone_dds(child):
    run = child
    out = run.stdout + "\n--- stderr\n" + run.stderr[-4000:]
    assert run.returncode == 0, out
    assert " passed" in run.stdout and "skipped" not in run.stdout, out
    # The child's figures (the 1 kHz reception, the lockstep pace) and its summary line.
    figures = [ln for ln in (run.stdout + run.stderr).splitlines() if FIGURE.search(ln)]
    print("\n".join([*figures, run.stdout.strip().splitlines()[-1]]))


def test_rclpy_on_cyclone_dds_warns_of_nothing_but_type_hashes(child):
    run = child
    assert [w for w in rmw_warnings(run.stderr) if not TYPE_HASH.search(w)] == []


def test_rclpy_on_cyclone_dds_prints_no_warning(child):
    # Not even a missing type hash: every endpoint in the graph announces one.
    assert rmw_warnings(child.stderr) == []


def test_the_environment_puts_the_chosen_rmw_first_in_a_fixed_order():
    lib = Path(sys.prefix) / "lib"
    link = cyclonedds_dir() / "librmw_fastrtps_cpp.so"
    assert link.resolve() == (lib / "librmw_cyclonedds_cpp.so").resolve(), link
    base = {"LD_LIBRARY_PATH": f"/elsewhere:{lib}:{cyclonedds_dir()}", "X": "1"}
    cyclone = rmw_env("rmw_cyclonedds_cpp", base=base)
    parts = cyclone["LD_LIBRARY_PATH"].split(os.pathsep)
    assert parts[:2] == [str(cyclonedds_dir()), str(lib)], parts
    assert parts[-1] == "/elsewhere" and len(parts) == len(set(parts)), parts
    assert all(Path(p).name.startswith("ros_") for p in parts[2:-1]), parts
    assert cyclone["RMW_IMPLEMENTATION"] == "rmw_cyclonedds_cpp" and cyclone["X"] == "1"
    assert cyclone["_ROS_WHEELS_BOOTSTRAP_COMPLETE"] == "1"  # no re-exec in a random order
    fast = rmw_env("rmw_fastrtps_cpp", base=cyclone)  # from a Cyclone parent: Cyclone gone
    assert fast["LD_LIBRARY_PATH"].split(os.pathsep) == parts[1:]
    assert fast["RMW_IMPLEMENTATION"] == "rmw_fastrtps_cpp"
    with pytest.raises(ValueError, match="unknown RMW"):
        rmw_env("rmw_connextdds")
