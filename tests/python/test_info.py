"""`quadsim info` agrees with an independent reader (Python `mcap`) on every count, for a
finalized file and for one cut short; it tells a `sim` recording as an offline run of its
scenario, lists only the config keys that differ from the default (`--full`: the whole config),
and still reads the golden recordings made before those metadata keys."""

from __future__ import annotations

import re
import subprocess
import time
from collections import Counter
from pathlib import Path

from mcap.reader import NonSeekingReader, make_reader

from conftest import REPO, SCENARIO_DIR, find_quadsim_bin, run_sim

ROW = re.compile(r"^  (\S+)\s+(\S+)\s+(\d+) msgs", re.MULTILINE)


GOLDEN = REPO / "tests" / "data" / "golden"
# The initial state of seed_yaw.yaml and of the golden scenario.
INITIAL = (
    "initial:   position [0, 0, 2] m, attitude [1, 0, 0, 0] (w, x, y, z), "
    "velocity [0, 0, 0] m/s, body rates [0, 0, 0] rad/s"
)


def info(path: Path, *flags: str) -> tuple[str, dict[str, tuple[str, int]]]:
    out = subprocess.run(
        [str(find_quadsim_bin()), "info", *flags, str(path)],
        check=True,
        capture_output=True,
        text=True,
    ).stdout
    return out, {m[1]: (m[2], int(m[3])) for m in ROW.finditer(out)}


def from_session(out: str) -> list[str]:
    """The lines of ``info`` from ``session:`` on."""
    lines = out.splitlines()
    return lines[[ln.startswith("session:") for ln in lines].index(True) :]


def recorded_config(path: Path) -> str:
    with open(path, "rb") as f:
        meta = {m.name: m.metadata for m in make_reader(f).iter_metadata()}
    return meta["quadsim"]["config"]


def independent_counts(path: Path) -> tuple[Counter, dict[str, str]]:
    counts: Counter = Counter()
    types: dict[str, str] = {}
    with open(path, "rb") as f:
        for schema, channel, _msg in NonSeekingReader(f).iter_messages():
            counts[channel.topic] += 1
            types[channel.topic] = schema.name
    return counts, types


def test_info_counts_match_an_independent_reader(tmp_path):
    mcap_path, _final = run_sim(tmp_path, SCENARIO_DIR / "seed_yaw.yaml")
    out, rows = info(mcap_path)
    counts, types = independent_counts(mcap_path)
    assert "state:     finalized" in out
    assert {t: n for t, (_, n) in rows.items() if n} == dict(counts)
    assert {t: ty for t, (ty, n) in rows.items() if n} == types
    assert f"messages:  {sum(counts.values())}" in out
    assert "duration:  10.000 s" in out


def test_info_reads_a_file_cut_short(tmp_path):
    mcap_path, _ = run_sim(tmp_path, SCENARIO_DIR / "seed_yaw.yaml")
    data = mcap_path.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) // 2])
    out, rows = info(cut)
    assert "cut short" in out and "quadsim salvage" in out
    total = sum(n for _, n in rows.values())
    assert 0 < total < sum(independent_counts(mcap_path)[0].values())


def test_info_tells_a_sim_recording_as_an_offline_run_of_its_scenario(tmp_path):
    mcap_path, _ = run_sim(tmp_path, SCENARIO_DIR / "seed_yaw.yaml")
    out, _ = info(mcap_path)
    assert from_session(out) == [
        (
            "session:   `quadsim sim` (an offline run): node /quad/quadsim, clock: offline, "
            "period 1000000 ns, seed 0"
        ),
        "scenario:  seed_yaw: 10 s, 5 commands",
        INITIAL,
        (
            "timing:    10000 ticks (10.000 s of sim time), 0 saturated, 0 non-finite; "
            "no real-time statistics (offline run)"
        ),
        "config:    the default",
    ], out
    assert " -" not in out.split("session:")[1], out


def test_info_lists_the_config_keys_set_and_the_remaps_and_full_adds_the_config(tmp_path):
    out_path = tmp_path / "mass.mcap"
    ros = ["--ros-args", "-p", "airframe.mass:=1.2", "-r", "/quad/cmd:=/ctl/cmd"]
    cmd = [str(find_quadsim_bin()), "sim", str(SCENARIO_DIR / "seed_yaw.yaml"), "-o"]
    r = subprocess.run([*cmd, str(out_path), *ros], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stdout + r.stderr
    out, rows = info(out_path)
    assert "/ctl/cmd" in rows, out
    lines = from_session(out)
    assert "remaps:    /quad/cmd:=/ctl/cmd" in lines, out
    assert lines[-2:] == [
        "config:    1 key differs from the default:",
        "  airframe.mass: 1.2 (default 0.8)",
    ], out
    assert "rate_hz" not in out and "ros__parameters" not in out, out

    full, _ = info(out_path, "--full")
    summary, whole = full.split("recorded config:\n")
    assert summary == out
    config = recorded_config(out_path)
    assert "mass: 1.2" in config
    assert whole.splitlines() == ["  " + ln for ln in config.splitlines()], whole


def test_info_reads_the_golden_recordings_from_before_the_new_keys():
    out, _ = info(GOLDEN / "sim.mcap")
    assert from_session(out)[:3] == [
        "session:   `quadsim sim` (an offline run): clock: offline, period 1000000 ns, seed 0",
        "scenario:  (no name recorded): 0.6 s, 4 commands",
        INITIAL,
    ], out
    for name in ("node_realtime.mcap", "node_lockstep.mcap"):
        out, _ = info(GOLDEN / name)
        lines = from_session(out)
        assert lines[0].startswith("session:   `quadsim run`: node /quad/quadsim, clock: "), out
        assert "  command.initial: hover (default idle)" in lines, out
        assert "  initial_state.position: [0.0, 0.0, 2.0] (default [0.0, 0.0, 0.0])" in lines


def test_info_of_a_run_recording_lists_the_parameter_set(start_node):
    node = start_node(params={"airframe.mass": 1.2})
    time.sleep(0.3)
    node.stop()
    out, _ = info(node.record)
    lines = from_session(out)
    assert lines[0] == (
        "session:   `quadsim run`: node /quad/quadsim, clock: realtime, period 1000000 ns, seed 0"
    ), out
    assert lines[-2:] == [
        "config:    1 key differs from the default:",
        "  airframe.mass: 1.2 (default 0.8)",
    ], out
    assert any(ln.startswith("timing:") and "lateness p50" in ln for ln in lines), out
