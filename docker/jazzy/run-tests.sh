#!/bin/bash
# The quadsim-jazzy image's checks (its default command):
#   1. pytest: the commander tests (test_commander_*.py, test_mission_*.py) with the rclpy
#      backend (-k rclpy: the [rclpy] case of the backend-parametrized tests) against
#      `quadsim run`, under rmw_cyclonedds_cpp;
#   2. live topics: `ros2 topic echo` (rclpy) receives /quad/pose from the node under both
#      rmw_fastrtps_cpp (Jazzy's default) and rmw_cyclonedds_cpp, while `ros2 topic pub` sends it
#      commands and the node records the session;
#   3. that recording: `ros2 bag info` reads it and `ros2 bag play` plays it (including
#      quadsim_msgs/msg/Command, from the colcon workspace) to `ros2 topic echo`, under both RMWs.
#
# Why Cyclone for pytest: topics interoperate with either RMW, but the node serves ~/reset and
# ~/step in the rmw_cyclonedds request/reply form (rq/...Request, rr/...Reply with a 16-byte
# request header: docs/node.md, Services, and src/dds/service.rs). Every commander
# mission uses them (lockstep), and tests/python/commander_testing.py skips the rclpy case under
# any other RMW, so a second pytest
# pass under Fast DDS would skip everything; steps 2 and 3 cover Fast DDS on topics instead.
#
# DDS stays inside the container: run it with `--network none --cap-add NET_ADMIN`. With only
# loopback, this script gives lo multicast (DDS discovery multicasts), as tests/isolated does, and
# sets QUADSIM_DDS_ISOLATED=1. On any other network it refuses unless QUADSIM_ALLOW_HOST_DDS=1
# says that DDS traffic on that network is meant.
#
# Environment: QUADSIM_COMMANDER_TESTS (test files, space-separated), QUADSIM_PYTEST_K (pytest -k,
# default rclpy), PYTEST_ADDOPTS (more pytest options), QUADSIM_SKIP_PYTEST=1, QUADSIM_SKIP_BAG=1,
# QUADSIM_BAG_DOMAIN (ROS_DOMAIN_ID of steps 2 and 3, default 17).

# ROS's setup scripts read unset variables: source them before `set -u`.
# shellcheck source=/dev/null
source /opt/ros/jazzy/setup.bash
# shellcheck source=/dev/null
source /opt/quadsim_ws/install/setup.bash
set -euo pipefail

cd /opt/quadsim
export QUADSIM_BIN=${QUADSIM_BIN:-/usr/local/bin/quadsim}
export PYTHONDONTWRITEBYTECODE=1

say() { printf '== %s\n' "$*"; }
die() { printf 'run-tests.sh: %s\n' "$*" >&2; exit 1; }

# ------------------------------------------------------------------------------------------------
# Network: loopback only, with multicast (as tests/isolated), or an explicit opt-in
# ------------------------------------------------------------------------------------------------
others=()
while read -r _ name _; do
    name=${name%:}
    name=${name%%@*}
    [ "$name" = lo ] || others+=("$name")
done < <(ip -o link show)
if [ "${#others[@]}" -eq 0 ]; then
    if ! ip link show lo | grep -q MULTICAST; then
        if ! { ip link set lo up && ip link set lo multicast on; }; then
            die "cannot enable multicast on lo: run the container with --cap-add NET_ADMIN"
        fi
    fi
    if ! ip route show table all | grep -q '224.0.0.0/4 dev lo'; then
        ip route add 224.0.0.0/4 dev lo \
            || die "cannot route multicast to lo: run the container with --cap-add NET_ADMIN"
    fi
    export QUADSIM_DDS_ISOLATED=1
    say "network: loopback only (multicast on lo); QUADSIM_DDS_ISOLATED=1"
elif [ "${QUADSIM_ALLOW_HOST_DDS:-}" = 1 ]; then
    say "network: ${others[*]} besides lo; DDS traffic goes there (QUADSIM_ALLOW_HOST_DDS=1)"
else
    die "this container has network interfaces besides lo (${others[*]}): run it with
  --network none --cap-add NET_ADMIN (DDS stays inside the container), or set
  QUADSIM_ALLOW_HOST_DDS=1 to put DDS traffic on that network on purpose"
fi

pids=()
cleanup() {
    local pid
    for pid in "${pids[@]}"; do
        kill "$pid" 2>/dev/null || true
    done
    ros2 daemon stop >/dev/null 2>&1 || true
}
trap cleanup EXIT

# ------------------------------------------------------------------------------------------------
# 1. pytest: the commander with the rclpy backend, under rmw_cyclonedds_cpp
# ------------------------------------------------------------------------------------------------
if [ "${QUADSIM_SKIP_PYTEST:-}" != 1 ]; then
    if [ -n "${QUADSIM_COMMANDER_TESTS:-}" ]; then
        read -r -a tests <<< "$QUADSIM_COMMANDER_TESTS"
    else
        shopt -s nullglob
        tests=(tests/python/test_commander_*.py tests/python/test_mission_*.py)
        shopt -u nullglob
    fi
    [ "${#tests[@]}" -gt 0 ] || die "no commander tests found (set QUADSIM_COMMANDER_TESTS)"
    for t in "${tests[@]}"; do
        [ -e "$t" ] || die "no such test file: $t"
    done
    say "pytest -k ${QUADSIM_PYTEST_K:-rclpy}, RMW_IMPLEMENTATION=rmw_cyclonedds_cpp: ${tests[*]}"
    # -rs: the reason of every skip (a skipped rclpy case means this image is broken);
    # -p no:cacheprovider: no .pytest_cache in the image's tree.
    RMW_IMPLEMENTATION=rmw_cyclonedds_cpp python3 -m pytest -q -rs -p no:cacheprovider \
        -k "${QUADSIM_PYTEST_K:-rclpy}" "${tests[@]}" | tee /tmp/pytest.log
    if grep -q '^SKIPPED' /tmp/pytest.log; then
        die "rclpy tests were skipped (see the reasons above)"
    fi
fi

# ------------------------------------------------------------------------------------------------
# 2. live topics under both RMWs, and a recording with commands in it
# ------------------------------------------------------------------------------------------------
if [ "${QUADSIM_SKIP_BAG:-}" != 1 ]; then
    work=$(mktemp -d /tmp/quadsim-bag.XXXXXX)
    rec=$work/session.mcap
    export ROS_DOMAIN_ID=${QUADSIM_BAG_DOMAIN:-17}
    rmws=(rmw_fastrtps_cpp rmw_cyclonedds_cpp)

    say "quadsim run --duration 6 --output $rec (ROS_DOMAIN_ID=$ROS_DOMAIN_ID)"
    "$QUADSIM_BIN" run --duration 6 --output "$rec" > "$work/node.log" 2>&1 &
    node=$!
    pids+=("$node")
    live=()
    for rmw in "${rmws[@]}"; do
        # best effort: matches whatever reliability the writer offers
        RMW_IMPLEMENTATION=$rmw timeout 30 ros2 topic echo --once --qos-reliability best_effort \
            /quad/pose geometry_msgs/msg/PoseStamped > "$work/live.$rmw.txt" &
        live+=($!)
        pids+=($!)
    done
    # Publish once the node's subscription matched: 100 commands at 100 Hz (mixer mode, hover).
    RMW_IMPLEMENTATION=rmw_cyclonedds_cpp timeout 30 ros2 topic pub \
        --wait-matching-subscriptions 1 --rate 100 --times 100 \
        /quad/cmd quadsim_msgs/msg/Command "{mode: 1, u: [9.81, 0.0, 0.0, 0.0]}" > /dev/null \
        || { cat "$work/node.log"; die "ros2 topic pub to /quad/cmd failed"; }
    for i in "${!rmws[@]}"; do
        wait "${live[$i]}" || { cat "$work/node.log"; die "no live /quad/pose under ${rmws[$i]}"; }
        grep -q "frame_id: world" "$work/live.${rmws[$i]}.txt" \
            || die "unexpected live /quad/pose: $(cat "$work/live.${rmws[$i]}.txt")"
        say "live /quad/pose reached rclpy under ${rmws[$i]}"
    done
    wait "$node" || { cat "$work/node.log"; die "quadsim run exited non-zero"; }
    [ -s "$rec" ] || die "no recording at $rec"

    # --------------------------------------------------------------------------------------------
    # 3. ros2 bag info and ros2 bag play
    # --------------------------------------------------------------------------------------------
    say "ros2 bag info $rec"
    ros2 bag info "$rec" | tee "$work/info.txt"
    for topic in /quad/pose /quad/twist /quad/odom /quad/imu /quad/cmd; do
        grep -Eq "Topic: $topic \| Type: [^|]+ \| Count: [1-9]" "$work/info.txt" \
            || die "ros2 bag info: no messages on $topic"
    done

    for rmw in "${rmws[@]}"; do
        say "ros2 bag play under $rmw, received by ros2 topic echo (rclpy)"
        export RMW_IMPLEMENTATION=$rmw
        timeout 60 ros2 topic echo --once --qos-reliability best_effort \
            /quad/pose geometry_msgs/msg/PoseStamped > "$work/pose.$rmw.txt" &
        pose=$!
        timeout 60 ros2 topic echo --once --qos-reliability best_effort \
            /quad/cmd quadsim_msgs/msg/Command > "$work/cmd.$rmw.txt" &
        cmd=$!
        pids+=("$pose" "$cmd")
        # --delay: the subscribers and the player discover each other before the first message.
        timeout 60 ros2 bag play --delay 2 "$rec"
        wait "$pose" || die "no /quad/pose from ros2 bag play under $rmw"
        wait "$cmd" || die "no /quad/cmd from ros2 bag play under $rmw"
        grep -q "frame_id: world" "$work/pose.$rmw.txt" \
            || die "unexpected /quad/pose from ros2 bag play: $(cat "$work/pose.$rmw.txt")"
        grep -q "mode: 1" "$work/cmd.$rmw.txt" \
            || die "unexpected /quad/cmd from ros2 bag play: $(cat "$work/cmd.$rmw.txt")"
    done
    rm -rf "$work"
fi
say "all checks passed"
