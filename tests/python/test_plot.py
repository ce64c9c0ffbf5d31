"""`quadsim plot` of the seed's yaw run: the Euler panel's data ends at 57.3°, the PNG decodes at
the size asked for, and the CSV has the seed's five panels' columns at every tick. The figure's
title names the recording's file and the vehicle plotted."""

from __future__ import annotations

import csv
import subprocess

from conftest import SCENARIO_DIR, SEED_CONFIG, find_quadsim_bin, run_sim
from png_image import png_pixels, png_size


def test_plot_of_the_seed_yaw_run(tmp_path):
    mcap_path, final = run_sim(tmp_path, SCENARIO_DIR / "seed_yaw.yaml", SEED_CONFIG)
    png, table = tmp_path / "yaw.png", tmp_path / "yaw.csv"
    r = subprocess.run(
        [
            str(find_quadsim_bin()),
            "plot",
            str(mcap_path),
            "-o",
            str(png),
            "--size",
            "640x720",
            "--csv",
            str(table),
        ],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 0, r.stdout + r.stderr
    assert png_size(png.read_bytes()) == (640, 720)
    rows = list(csv.DictReader(table.open()))
    assert list(rows[0]) == [
        "t",
        "x",
        "y",
        "z",
        "qw",
        "qx",
        "qy",
        "qz",
        "roll_deg",
        "pitch_deg",
        "yaw_deg",
        "vx",
        "vy",
        "vz",
        "p",
        "q",
        "r",
    ]
    assert len(rows) == 10001
    assert float(rows[0]["t"]) == 0.0 and abs(float(rows[-1]["t"]) - 10.0) < 1e-12
    assert abs(float(rows[-1]["yaw_deg"]) - 57.3) < 0.1
    assert float(rows[-1]["z"]) == final["p"][2]


def test_plot_refuses_a_tiny_figure(tmp_path):
    mcap_path, _ = run_sim(tmp_path, SCENARIO_DIR / "seed_yaw.yaml", SEED_CONFIG)
    r = subprocess.run(
        [
            str(find_quadsim_bin()),
            "plot",
            str(mcap_path),
            "-o",
            str(tmp_path / "x.png"),
            "--size",
            "100x100",
        ],
        capture_output=True,
        text=True,
    )
    assert r.returncode != 0 and "at least 300x300" in r.stderr, r.stderr


def svg_texts(svg) -> set[str]:
    import xml.etree.ElementTree as ET

    root = ET.parse(svg).getroot()
    return {(t.text or "").strip() for t in root.iter("{http://www.w3.org/2000/svg}text")}


def test_the_title_of_a_fleet_plot_names_the_vehicle_asked_for(tmp_path):
    fleet = "quadsim:\n  ros__parameters:\n    fleet: {count: 2}\n"
    mcap_path, _ = run_sim(tmp_path, SCENARIO_DIR / "seed_yaw.yaml", fleet, name="fleet")
    for vehicle in (None, "quad1"):
        svg = tmp_path / f"{vehicle}.svg"
        args = ["--vehicle", vehicle] if vehicle else []
        r = subprocess.run(
            [str(find_quadsim_bin()), "plot", str(mcap_path), "-o", str(svg), *args],
            capture_output=True,
            text=True,
        )
        assert r.returncode == 0, r.stdout + r.stderr
        assert f"fleet.mcap: {vehicle or 'quad0'}" in svg_texts(svg), sorted(svg_texts(svg))


def test_plot_writes_an_svg_and_an_anti_aliased_png(tmp_path):
    import xml.etree.ElementTree as ET

    mcap_path, _ = run_sim(tmp_path, SCENARIO_DIR / "seed_yaw.yaml", SEED_CONFIG)
    svg, png = tmp_path / "yaw.svg", tmp_path / "yaw.png"
    for out in (svg, png):
        r = subprocess.run(
            [str(find_quadsim_bin()), "plot", str(mcap_path), "-o", str(out), "--size", "640x720"],
            capture_output=True,
            text=True,
        )
        assert r.returncode == 0, r.stdout + r.stderr
    root = ET.parse(svg).getroot()
    assert root.tag == "{http://www.w3.org/2000/svg}svg"
    assert (root.get("width"), root.get("height")) == ("640", "720")
    texts = svg_texts(svg)
    for title in ("Position", "Attitude quaternion", "Euler angles", "Velocity", "Body rates"):
        assert title in texts, sorted(texts)
    assert f"{mcap_path.name}: /quad" in texts, sorted(texts)
    width, height, rows = png_pixels(png.read_bytes())
    assert (width, height) == (640, 720)
    colours = {row[x : x + 3] for row in rows for x in range(0, len(row), 3)}
    # Anti-aliased lines and text blend into the white: hundreds of colours, not a palette.
    assert len(colours) > 100, len(colours)
