"""The Cyclone DDS fleet reader (``tests/cyclone/fleet_reader.c``) against a node flying three
vehicles: it sees every vehicle's pose, twist, odom and imu, in order, and what it counted agrees
with the node's own recording and publication count, as the Fast DDS peer's fleet mode does in
``test_fastdds_peer.py``. The rates are printed, never asserted (they depend on the load).

The binary: ``$QUADSIM_CYCLONE_READER``, else what ``tests/cyclone/build`` builds (fast when up
to date; it cannot install packages inside ``tests/isolated``, so ``tests/run`` builds it
first). A missing or failing build fails the test.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from fleet_reader import built_binary, run_fleet_reader

REPO = Path(__file__).resolve().parents[2]
BUILD_SCRIPT = REPO / "tests" / "cyclone" / "build"
READER_ENV = "QUADSIM_CYCLONE_READER"

FLEET_N = 3
FLEET_WINDOW_S = 3.0


@pytest.fixture(scope="session")
def cyclone_reader() -> Path:
    """The Cyclone DDS fleet reader; fails (never skips) when it is missing or does not build."""
    return built_binary(
        BUILD_SCRIPT, READER_ENV, "the Cyclone DDS fleet reader", "cyclonedds-dev and idlc"
    )


def test_cyclone_reader_sees_every_vehicles_state(cyclone_reader, start_node):
    out = run_fleet_reader(cyclone_reader, start_node, FLEET_N, FLEET_WINDOW_S, "Cyclone DDS")
    assert out["peer"] == "cyclonedds" and out["reliable"] is True, out
