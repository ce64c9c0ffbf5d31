"""Bad command lines get an error that says what is wrong, naming the file or the flag, and
leave nothing behind: ``run --duration -1`` (was clap's ``unexpected argument '-1'``), ``plot -o
x.jpg`` (was a PNG under a .jpg name), ``salvage`` of an empty file (named no file); and resim
says which command made the recording (was "(run run)")."""

from __future__ import annotations

import subprocess

from conftest import REPO, SCENARIO_DIR, SEED_CONFIG, find_quadsim_bin, run_sim


def quadsim(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [str(find_quadsim_bin()), *args], capture_output=True, text=True, timeout=60
    )


def test_a_negative_duration_is_refused_with_the_reason():
    r = quadsim("run", "--no-record", "--duration", "-1")
    assert r.returncode != 0
    assert "--duration must be a positive number of seconds (got -1)" in r.stderr, r.stderr
    assert "unexpected argument" not in r.stderr, r.stderr


def test_a_figure_name_that_is_neither_png_nor_svg_is_refused(tmp_path):
    mcap_path, _ = run_sim(tmp_path, SCENARIO_DIR / "seed_yaw.yaml", SEED_CONFIG)
    for name in ("x.jpg", "x"):
        out = tmp_path / name
        r = quadsim("plot", str(mcap_path), "-o", str(out))
        assert r.returncode != 0, r.stdout
        assert f"-o {out}: the figure is written as PNG or SVG: name it .png or .svg" in r.stderr
        assert not out.exists()
    r = quadsim("plot", str(mcap_path), "-o", str(tmp_path / "x.PNG"))
    assert r.returncode == 0, r.stderr


def test_salvage_of_an_empty_file_names_it_and_leaves_no_output(tmp_path):
    empty, out = tmp_path / "empty.mcap", tmp_path / "out.mcap"
    empty.write_bytes(b"")
    r = quadsim("salvage", str(empty), str(out))
    assert r.returncode != 0
    assert f"cannot salvage {empty}" in r.stderr, r.stderr
    assert not out.exists()


def test_resim_says_which_command_made_the_recording():
    """Was "(run run)" and "(sim run)"."""
    golden = REPO / "tests" / "data" / "golden"
    for name, made_by in [("sim.mcap", "quadsim sim"), ("node_realtime.mcap", "quadsim run")]:
        r = quadsim("resim", str(golden / name))
        assert r.returncode == 0, r.stdout + r.stderr
        assert f"commands (a `{made_by}` recording)" in r.stdout, r.stdout


def test_a_scenario_missing_a_key_names_its_file(tmp_path):
    """Was ``scenario: .: missing field `duration```, naming no file."""
    scenario = tmp_path / "no_duration.yaml"
    scenario.write_text("initial_state: {}\ncommands: []\n")
    r = quadsim("sim", "--scenario", str(scenario), "--out", str(tmp_path / "x.mcap"))
    assert r.returncode != 0
    assert f"{scenario}: scenario: missing field `duration`" in r.stderr, r.stderr
    assert ".:" not in r.stderr, r.stderr
    assert not (tmp_path / "x.mcap").exists()


def test_a_lockstep_summary_has_no_dangling_separator(start_node):
    """Lockstep has no real-time notes: the summary's first line ended in "; "."""
    node = start_node(params={"clock": "lockstep"}, record=False)
    first = node.stop().text.splitlines()[0]
    assert first.startswith("quadsim run: 0 ticks") and first.endswith("s sim)"), first
