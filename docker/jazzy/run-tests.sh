#!/bin/bash
# The quadsim-jazzy image's checks (its default command), with Jazzy as tests/run has it (rclpy
# on rmw_fastrtps_cpp from PyPI; no ros2cli, no rmw_cyclonedds_cpp in this image):
#   1. pytest: the commander tests (test_commander_*.py, test_mission_*.py) with the rclpy
#      backend (-k rclpy: the [rclpy] case of the backend-parametrized tests) against
#      `quadsim run`;
#   2. the mission example (tests/python/examples/fly_mission.py --spawn --lockstep) with the
#      node recording, then `quadsim info` on that recording.
#
# DDS stays inside the container: run it with `--network none --cap-add NET_ADMIN`. With only
# loopback, this script gives lo multicast (DDS discovery multicasts), as tests/isolated does, and
# sets QUADSIM_DDS_ISOLATED=1. On any other network it refuses unless QUADSIM_ALLOW_HOST_DDS=1
# says that DDS traffic on that network is meant.
#
# Environment: QUADSIM_COMMANDER_TESTS (test files, space-separated), QUADSIM_PYTEST_K (pytest -k,
# default rclpy), PYTEST_ADDOPTS (more pytest options), QUADSIM_SKIP_PYTEST=1,
# QUADSIM_SKIP_MISSION=1.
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
    # (grep -q on a here-string: in a pipe under pipefail, its early exit fails ip with SIGPIPE)
    if ! grep -q MULTICAST <<< "$(ip link show lo)"; then
        if ! { ip link set lo up && ip link set lo multicast on; }; then
            die "cannot enable multicast on lo: run the container with --cap-add NET_ADMIN"
        fi
    fi
    if ! grep -q '224.0.0.0/4 dev lo' <<< "$(ip route show table all)"; then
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

# ------------------------------------------------------------------------------------------------
# 1. pytest: the commander with the rclpy backend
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
    say "pytest -k ${QUADSIM_PYTEST_K:-rclpy}: ${tests[*]}"
    # -rs: the reason of every skip (a skipped rclpy case means this image is broken);
    # -p no:cacheprovider: no .pytest_cache in the image's tree.
    python3 -m pytest -q -rs -p no:cacheprovider \
        -k "${QUADSIM_PYTEST_K:-rclpy}" "${tests[@]}" | tee /tmp/pytest.log
    if grep -q '^SKIPPED' /tmp/pytest.log; then
        die "rclpy tests were skipped (see the reasons above)"
    fi
fi

# ------------------------------------------------------------------------------------------------
# 2. the mission example, recorded, and the recording read back
# ------------------------------------------------------------------------------------------------
if [ "${QUADSIM_SKIP_MISSION:-}" != 1 ]; then
    work=$(mktemp -d /tmp/quadsim-mission.XXXXXX)
    say "fly_mission.py --spawn --lockstep --backend rclpy --record $work/mission.mcap"
    python3 tests/python/examples/fly_mission.py --spawn --lockstep --backend rclpy \
        --record "$work/mission.mcap" | tee "$work/mission.txt"
    grep -q "0 rejected; failsafe engaged 0 times" "$work/mission.txt" \
        || die "the node rejected commands or engaged its failsafe"
    [ "$(grep -c "landed: True" "$work/mission.txt")" = 2 ] || die "the mission did not land twice"
    say "quadsim info $work/mission.mcap"
    "$QUADSIM_BIN" info "$work/mission.mcap"
    rm -rf "$work"
fi
say "all checks passed"
