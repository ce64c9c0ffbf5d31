#!/bin/bash
# Entry point of the quadsim-jazzy image: the command (default: run-tests.sh) in /opt/quadsim.
# Nothing to source: Jazzy is the venv /opt/quadsim/venv (PyPI wheels, which find their own
# libraries), first on PATH, and quadsim_msgs and simulation_interfaces are built into it.
set -e
cd /opt/quadsim
exec "$@"
