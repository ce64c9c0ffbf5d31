"""The environment of a process that imports the Simulation Interfaces release 2.1.0 instead of
the venv's Jazzy 1.5.1: tests/jazzy/build-msgs builds 2.1.0 into
``VENV/opt/simulation_interfaces_2`` and the prefix goes first on PYTHONPATH (the Python
package), LD_LIBRARY_PATH (rosidl's typesupport dispatch finds
``libsimulation_interfaces__rosidl_typesupport_*.so`` by name there, and the extension modules
link them) and AMENT_PREFIX_PATH. _ROS_WHEELS_BOOTSTRAP_COMPLETE=1 keeps the wheels'
bootstrapper (ros_wheels_bootstrapper.pth) from re-executing Python with an LD_LIBRARY_PATH
rebuilt from a set, in no set order, so the venv's lib and ``site-packages/ros_*.libs`` are named
here too."""

from __future__ import annotations

import os
import sys
from pathlib import Path

from rmw import cyclonedds_dir


def prefix() -> Path:
    return Path(sys.prefix) / "opt" / "simulation_interfaces_2"


def env() -> dict[str, str]:
    p, venv = prefix(), Path(sys.prefix)
    pyver = f"python{sys.version_info[0]}.{sys.version_info[1]}"
    site = venv / "lib" / pyver / "site-packages"
    assert (p / "lib" / pyver / "site-packages" / "simulation_interfaces").is_dir(), (
        f"{p}: no simulation_interfaces 2.1.0 (tests/jazzy/build-msgs {venv} builds it)"
    )

    def first(var: str, *paths: Path) -> str:
        rest = [x for x in os.environ.get(var, "").split(os.pathsep) if x]
        return os.pathsep.join([*map(str, paths), *rest])

    e = dict(os.environ)
    e["_ROS_WHEELS_BOOTSTRAP_COMPLETE"] = "1"
    e["PYTHONPATH"] = first("PYTHONPATH", p / "lib" / pyver / "site-packages")
    libs = sorted(site.glob("ros_*.libs"))
    # On Cyclone DDS (rmw.rmw_env's environment) its link directory stays first.
    rmw = [cyclonedds_dir()] if e.get("RMW_IMPLEMENTATION") == "rmw_cyclonedds_cpp" else []
    e["LD_LIBRARY_PATH"] = first("LD_LIBRARY_PATH", *rmw, p / "lib", venv / "lib", *libs)
    e["AMENT_PREFIX_PATH"] = first("AMENT_PREFIX_PATH", p, venv)
    return e
