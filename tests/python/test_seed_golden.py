"""The seed document's two runs through `quadsim sim --config config/seed.yaml`, tick by tick
against the independent numpy reference (seed_reference.py), plus the published outcomes and the
frame conventions of the state topics. A third, tumbling run (not from the seed) under the same
config makes the frame checks non-trivial and pins the tick a command lands on."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import seed_reference as ref
from conftest import (
    CMD_TOPIC,
    SCENARIO_DIR,
    SEED_CONFIG,
    STATE_TOPICS,
    TopicData,
    read_mcap,
    run_sim,
    state_array,
)

N_TICKS = 10_000

# A third run, not from the seed, so that the frame checks are not vacuous: the seed's runs rotate
# about a fixed axis that ω stays parallel to (R ω = ω there). Tilted, moving and tumbling from
# the start, with mixer commands on all four channels.
_Q0 = np.array([0.9, 0.3, -0.2, 0.25]) / np.linalg.norm([0.9, 0.3, -0.2, 0.25])
TUMBLE_INITIAL = {
    "position": [1.0, -2.0, 30.0],
    "orientation": [float(x) for x in _Q0],
    "velocity": [1.0, -0.5, 0.3],
    "body_rates": [2.0, -1.0, 3.0],
}
TUMBLE_COMMANDS: list[tuple[float, list[float]]] = [
    (0.0, [9.81, 0.002, -0.001, 5.0]),
    (0.25, [12.0, -0.003, 0.002, -20.0]),
    (1.003, [8.0, 0.0, 0.004, 0.0]),
    (2.5, [10.5, 0.001, 0.0, 10.0]),
    # 4.001 / 0.001 = 4001.0000000000005 in binary floats: a naive ceil(t/dt) would apply this at
    # tick 4002; the contract (whole nanoseconds) says tick 4001.
    (4.001, [9.0, -0.001, -0.002, -5.0]),
]


def _yaml_list(xs: list[float]) -> str:
    return "[" + ", ".join(repr(float(x)) for x in xs) + "]"


TUMBLE_SCENARIO = (
    "duration: 10.0\ninitial_state:\n"
    + "".join(f"  {k}: {_yaml_list(v)}\n" for k, v in TUMBLE_INITIAL.items())
    + "commands:\n"
    + "".join(f"  - {{t: {t!r}, mode: mixer, u: {_yaml_list(u)}}}\n" for t, u in TUMBLE_COMMANDS)
)

RUNS = {
    "yaw": (SCENARIO_DIR / "seed_yaw.yaml", ref.YAW_COMMANDS, {"position": [0.0, 0.0, 2.0]}),
    "roll_pitch": (
        SCENARIO_DIR / "seed_roll_pitch.yaml",
        ref.ROLL_PITCH_COMMANDS,
        {"position": [0.0, 0.0, 2.0]},
    ),
    "tumble": (TUMBLE_SCENARIO, TUMBLE_COMMANDS, TUMBLE_INITIAL),
}


class Run:
    def __init__(self, name: str, tmp: Path):
        scenario, commands, initial = RUNS[name]
        self.name = name
        self.commands = commands
        self.mcap, self.final = run_sim(tmp, scenario, SEED_CONFIG)
        self.data: dict[str, TopicData] = read_mcap(self.mcap)
        self.state = state_array(self.data)
        self.expected = ref.simulate(commands, duration=10.0, **initial)


_CACHE: dict[str, Run] = {}


def get_run(name: str, tmp_path_factory: pytest.TempPathFactory) -> Run:
    if name not in _CACHE:
        _CACHE[name] = Run(name, tmp_path_factory.mktemp(name))
    return _CACHE[name]


@pytest.fixture(params=sorted(RUNS))
def run(request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory) -> Run:
    """Each of the three runs (yaw, roll_pitch, tumble), flown once per session."""
    return get_run(request.param, tmp_path_factory)


@pytest.fixture
def yaw(tmp_path_factory: pytest.TempPathFactory) -> Run:
    return get_run("yaw", tmp_path_factory)


@pytest.fixture
def roll_pitch(tmp_path_factory: pytest.TempPathFactory) -> Run:
    return get_run("roll_pitch", tmp_path_factory)


def quat_to_matrix(q: np.ndarray) -> np.ndarray:
    """Body→world rotation matrices of unit quaternions ``[w, x, y, z]`` (N, 4) -> (N, 3, 3)."""
    w, x, y, z = q.T
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
            np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
            np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
        ],
        axis=-2,
    )


def test_every_tick_is_recorded_once(run: Run) -> None:
    assert run.final["ticks"] == N_TICKS
    assert run.final["messages"] == 4 * (N_TICKS + 1) + len(run.commands)
    ticks = np.arange(N_TICKS + 1, dtype=np.int64) * 1_000_000
    for topic in STATE_TOPICS:
        d = run.data[topic]
        assert len(d) == N_TICKS + 1, topic
        np.testing.assert_array_equal(d.log_time, ticks, err_msg=topic)
        np.testing.assert_array_equal(d.stamp, ticks, err_msg=topic)


def test_matches_seed_reference_at_every_tick(run: Run) -> None:
    got, want = run.state, run.expected
    assert got.shape == want.shape == (N_TICKS + 1, 13)
    err = np.abs(got - want)
    worst = np.unravel_index(np.argmax(err), err.shape)
    assert err.max() <= 1e-9, (
        f"{run.name}: max |quadsim - seed reference| = {err.max():.3e} "
        f"at tick {worst[0]}, state index {worst[1]} (got {got[worst]!r}, want {want[worst]!r})"
    )


def test_final_line_is_the_last_recorded_state(run: Run) -> None:
    last = run.state[-1]
    np.testing.assert_array_equal(run.final["p"], last[0:3])
    np.testing.assert_array_equal(run.final["q"], last[3:7])
    np.testing.assert_array_equal(run.final["v"], last[7:10])
    np.testing.assert_array_equal(run.final["w"], last[10:13])
    np.testing.assert_allclose(run.final["p"], run.expected[-1, 0:3], rtol=0, atol=1e-9)


def test_commands_are_the_seed_schedule(run: Run) -> None:
    cmd = run.data[CMD_TOPIC]
    commands = run.commands
    assert len(cmd) == len(commands)
    np.testing.assert_array_equal(cmd["mode"][:, 0], 1)  # MODE_MIXER
    np.testing.assert_array_equal(cmd["u"], np.array([u for _, u in commands], dtype=float))
    want_ns = np.array([round(t * 1e9) for t, _ in commands], dtype=np.int64)
    np.testing.assert_array_equal(cmd.stamp, want_ns)  # the scenario's t
    # log_time: the tick the command was applied at (all these are on 1 ms boundaries).
    np.testing.assert_array_equal(cmd.log_time, want_ns)


def test_yaw_run_outcome(yaw: Run) -> None:
    """Seed run 1: yaw ≈ 57.3° (1 rad) at the end, no roll or pitch, z rising, no drift."""
    roll, pitch, psi = np.rad2deg(ref.quaternion_to_euler(yaw.state[-1, 3:7]))
    assert psi == pytest.approx(57.3, abs=0.1)
    assert abs(roll) < 1e-9 and abs(pitch) < 1e-9
    z = yaw.state[:, 2]
    assert z[-1] > z[0] + 2.0, "z must rise (thrust 9.86 > g)"
    assert np.all(np.diff(z[1:]) > 0), "z rises at every tick after the first"
    np.testing.assert_allclose(yaw.state[:, 0:2], 0.0, rtol=0, atol=1e-12)


def test_roll_pitch_run_outcome(roll_pitch: Run) -> None:
    """Seed run 2: roll ≈ pitch ≈ 4.6° afterwards, x drifting positive and y negative."""
    s = roll_pitch.state
    roll, pitch, psi = np.rad2deg(ref.quaternion_to_euler(s[-1, 3:7]))
    assert roll == pytest.approx(4.6, abs=0.1)
    assert pitch == pytest.approx(4.6, abs=0.1)
    assert abs(psi) < 0.5
    assert s[-1, 0] > 0.5, f"x must drift positive (x = {s[-1, 0]})"
    assert s[-1, 1] < -0.5, f"y must drift negative (y = {s[-1, 1]})"
    assert np.all(np.diff(s[2000:, 0]) > 0) and np.all(np.diff(s[2000:, 1]) < 0)
    # After the pulses the body rates are back to zero and the attitude stays tilted.
    np.testing.assert_allclose(s[1700:, 10:13], 0.0, atol=1e-12)
    tilt = np.array([ref.quaternion_to_euler(q)[:2] for q in s[1700::500, 3:7]])
    np.testing.assert_allclose(np.rad2deg(tilt), 4.6, atol=0.1)


def test_frame_conventions(run: Run) -> None:
    d = run.data
    q = d["/quad/pose"]["q"]
    w_body = d["/quad/odom"]["angular"]
    v_world = d["/quad/twist"]["linear"]
    R = quat_to_matrix(q)
    # Orientation is the same on pose, odom and imu; odom's pose equals pose.
    np.testing.assert_array_equal(d["/quad/odom"]["q"], q)
    np.testing.assert_array_equal(d["/quad/odom"]["p"], d["/quad/pose"]["p"])
    np.testing.assert_array_equal(d["/quad/imu"]["q"], q)
    # twist (world): angular = R ω.
    np.testing.assert_allclose(
        d["/quad/twist"]["angular"], np.einsum("nij,nj->ni", R, w_body), rtol=0, atol=1e-13
    )
    # odom twist (base_link): linear = Rᵀ v.
    np.testing.assert_allclose(
        d["/quad/odom"]["linear"], np.einsum("nji,nj->ni", R, v_world), rtol=0, atol=1e-12
    )
    # imu (base_link, ideal in the seed config): gyro = ω body, accel = [0, 0, u_c].
    np.testing.assert_array_equal(d["/quad/imu"]["gyro"], w_body)
    acc = d["/quad/imu"]["accel"]
    np.testing.assert_allclose(acc[:, 0:2], 0.0, rtol=0, atol=1e-12)
    u_c = ref.input_schedule(run.commands, N_TICKS)[:, 0]
    # The state at tick k+1 is recorded with the command held over step k; tick 0 with the first.
    np.testing.assert_allclose(acc[1:, 2], u_c, rtol=0, atol=1e-12)
    np.testing.assert_allclose(acc[0, 2], run.commands[0][1][0], rtol=0, atol=1e-12)
    # Where the frames differ, they must differ (the tumble run is there for this).
    if run.name == "tumble":
        assert np.abs(d["/quad/odom"]["linear"] - v_world).max() > 0.5
        assert np.abs(d["/quad/twist"]["angular"] - w_body).max() > 0.5
