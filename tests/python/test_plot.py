"""`quadsim plot` of the seed's yaw run: the Euler panel's data ends at 57.3°, the PNG decodes at
the size asked for, and the CSV has the seed's five panels' columns at every tick."""

from __future__ import annotations

import csv
import struct
import subprocess
import zlib

from conftest import SCENARIO_DIR, SEED_CONFIG, find_quadsim_bin, run_sim


def png_size(data: bytes) -> tuple[int, int]:
    """Width and height from a PNG's IHDR chunk, checking the signature and the chunk CRC."""
    assert data[:8] == b"\x89PNG\r\n\x1a\n", "not a PNG"
    length, kind = struct.unpack(">I4s", data[8:16])
    assert kind == b"IHDR" and length == 13
    body = data[16:29]
    (crc,) = struct.unpack(">I", data[29:33])
    assert zlib.crc32(kind + body) == crc, "bad IHDR CRC"
    return struct.unpack(">II", body[:8])


def test_plot_of_the_seed_yaw_run(tmp_path):
    mcap_path, final = run_sim(tmp_path, SCENARIO_DIR / "seed_yaw.yaml", SEED_CONFIG)
    png, table = tmp_path / "yaw.png", tmp_path / "yaw.csv"
    r = subprocess.run(
        [str(find_quadsim_bin()), "plot", str(mcap_path), "-o", str(png), "--size", "640x720",
         "--csv", str(table)],
        capture_output=True, text=True,
    )
    assert r.returncode == 0, r.stdout + r.stderr
    assert png_size(png.read_bytes()) == (640, 720)
    rows = list(csv.DictReader(table.open()))
    assert list(rows[0]) == ["t", "x", "y", "z", "qw", "qx", "qy", "qz", "roll_deg",
                             "pitch_deg", "yaw_deg", "vx", "vy", "vz", "p", "q", "r"]
    assert len(rows) == 10001
    assert float(rows[0]["t"]) == 0.0 and abs(float(rows[-1]["t"]) - 10.0) < 1e-12
    assert abs(float(rows[-1]["yaw_deg"]) - 57.3) < 0.1
    assert float(rows[-1]["z"]) == final["p"][2]


def test_plot_refuses_a_tiny_figure(tmp_path):
    mcap_path, _ = run_sim(tmp_path, SCENARIO_DIR / "seed_yaw.yaml", SEED_CONFIG)
    r = subprocess.run(
        [str(find_quadsim_bin()), "plot", str(mcap_path), "-o", str(tmp_path / "x.png"),
         "--size", "100x100"],
        capture_output=True, text=True,
    )
    assert r.returncode != 0 and "at least 300x300" in r.stderr, r.stderr
