#!/bin/bash
# Entry point of the quadsim-jazzy image: ROS 2 Jazzy and the colcon workspace with quadsim_msgs,
# then the command (default: run-tests.sh).
set -e
# shellcheck source=/dev/null
source /opt/ros/jazzy/setup.bash
# shellcheck source=/dev/null
source /opt/quadsim_ws/install/setup.bash
exec "$@"
