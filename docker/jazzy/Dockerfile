# syntax=docker/dockerfile:1
# ROS 2 Jazzy with quadsim_msgs built by colcon and the quadsim binary: the rclpy side of the test
# suite, and a ros2 bag check of quadsim's recordings. The build context is the repo root:
#
#   docker build -f docker/Dockerfile -t quadsim .                # the image the binary comes from
#   docker build -f docker/jazzy/Dockerfile -t quadsim-jazzy .
#   docker run --rm --network none --cap-add NET_ADMIN quadsim-jazzy    # runs jazzy/run-tests.sh
#
# (compose.yaml passes the sim service's image as the named context `quadsim` instead; with plain
# docker build, --build-arg QUADSIM_IMAGE=... picks another tag.)
# Needs BuildKit, which reads docker/jazzy/Dockerfile.dockerignore.

ARG QUADSIM_IMAGE=quadsim:latest
FROM ${QUADSIM_IMAGE} AS quadsim

# ros:jazzy is this image: Jazzy ros-base on Ubuntu 24.04 (Noble).
FROM ros:jazzy-ros-base-noble
SHELL ["/bin/bash", "-o", "pipefail", "-c"]

# ros-base already brings rclpy, rosidl_default_generators, the common_interfaces messages,
# tf2_msgs and rosbag2; they are named here so that the image says what the tests use. Not in
# ros-base: rmw_cyclonedds_cpp (the node's services speak the rmw_cyclonedds request/reply form).
# iproute2: run-tests.sh gives a --network none container's loopback multicast for DDS discovery.
# Versions are not pinned: the ROS apt repository keeps only the current build of each package.
# hadolint ignore=DL3008
RUN apt-get update \
    && apt-get install -y --no-install-recommends \
        ros-jazzy-rclpy \
        ros-jazzy-rosidl-default-generators \
        ros-jazzy-rmw-cyclonedds-cpp \
        ros-jazzy-rmw-fastrtps-cpp \
        ros-jazzy-ros2bag \
        ros-jazzy-rosbag2-storage-mcap \
        ros-jazzy-std-msgs \
        ros-jazzy-std-srvs \
        ros-jazzy-geometry-msgs \
        ros-jazzy-nav-msgs \
        ros-jazzy-sensor-msgs \
        ros-jazzy-tf2-msgs \
        ros-jazzy-diagnostic-msgs \
        ros-jazzy-rosgraph-msgs \
        python3-pytest \
        python3-numpy \
        python3-pip \
        iproute2 \
    && rm -rf /var/lib/apt/lists/*

# From tests/python/requirements.txt, at its pinned versions: conftest.py's MCAP readers, and
# Cyclone DDS Python (tests/python/quadsim_dds, which conftest's start_node imports, and the
# commander's cyclonedds backend need it; its wheel bundles its own libddsc, apart from ROS's). Noble's Python is externally managed (hence
# --break-system-packages); numpy stays Debian's, the one ROS's compiled modules are built against.
COPY tests/python/requirements.txt /tmp/requirements.txt
RUN grep -E '^(mcap|mcap-ros2-support|cyclonedds)==' /tmp/requirements.txt \
        > /tmp/requirements-jazzy.txt \
    && pip install --no-cache-dir --break-system-packages -r /tmp/requirements-jazzy.txt \
    && rm /tmp/requirements.txt /tmp/requirements-jazzy.txt

# The commander package (python/: quadsim_commander), which the commander tests and the example
# mission import. --no-deps: rclpy and the messages are ROS's (apt), cyclonedds is pinned above.
COPY python/ /tmp/quadsim-commander/
RUN pip install --no-cache-dir --break-system-packages --no-deps /tmp/quadsim-commander \
    && rm -rf /tmp/quadsim-commander

# msg/ as a colcon workspace: rclpy (and ros2 bag play) get quadsim_msgs/msg/Command and
# quadsim_msgs/srv/Step.
WORKDIR /opt/quadsim_ws
COPY msg/ src/quadsim_msgs/
RUN source /opt/ros/jazzy/setup.bash \
    && colcon build --cmake-args -DBUILD_TESTING=OFF \
    && rm -rf build log

COPY --from=quadsim /usr/local/bin/quadsim /usr/local/bin/quadsim

# The pytest suite's files as in the repo (conftest.py finds config/ beside tests/).
WORKDIR /opt/quadsim
COPY config/ config/
COPY tests/python/ tests/python/
COPY docker/jazzy/entrypoint.sh docker/jazzy/run-tests.sh docker/jazzy/
ENV QUADSIM_BIN=/usr/local/bin/quadsim \
    RMW_IMPLEMENTATION=rmw_cyclonedds_cpp \
    PYTHONDONTWRITEBYTECODE=1
ENTRYPOINT ["/opt/quadsim/docker/jazzy/entrypoint.sh"]
CMD ["/opt/quadsim/docker/jazzy/run-tests.sh"]
