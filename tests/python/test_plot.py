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


def png_pixels(data: bytes) -> tuple[int, int, list[bytes]]:
    """Width, height and RGB rows of an 8-bit RGB or RGBA PNG, unfiltered by hand (types 0-4)."""
    width, height = png_size(data)
    pos, idat, ctype = 8, b"", None
    while pos < len(data):
        length, kind = struct.unpack(">I4s", data[pos:pos + 8])
        body = data[pos + 8:pos + 8 + length]
        pos += 12 + length
        if kind == b"IHDR":
            depth, ctype = body[8], body[9]
            assert depth == 8 and ctype in (2, 6), (depth, ctype)
        elif kind == b"IDAT":
            idat += body
    bpp = 3 if ctype == 2 else 4
    raw, stride = zlib.decompress(idat), width * bpp
    rows, prev = [], bytearray(stride)
    for y in range(height):
        f, line = raw[y * (stride + 1)], bytearray(raw[y * (stride + 1) + 1:(y + 1) * (stride + 1)])
        for x in range(stride):
            a = line[x - bpp] if x >= bpp else 0
            b, c = prev[x], prev[x - bpp] if x >= bpp else 0
            if f == 4:
                p = a + b - c
                pa, pb, pc = abs(p - a), abs(p - b), abs(p - c)
                pred = a if pa <= pb and pa <= pc else b if pb <= pc else c
            else:
                pred = (0, a, b, (a + b) // 2)[f]
            line[x] = (line[x] + pred) & 255
        rows.append(b"".join(bytes(line[x:x + 3]) for x in range(0, stride, bpp)))
        prev = line
    return width, height, rows


def test_plot_writes_an_svg_and_an_anti_aliased_png(tmp_path):
    import xml.etree.ElementTree as ET

    mcap_path, _ = run_sim(tmp_path, SCENARIO_DIR / "seed_yaw.yaml", SEED_CONFIG)
    svg, png = tmp_path / "yaw.svg", tmp_path / "yaw.png"
    for out in (svg, png):
        r = subprocess.run(
            [str(find_quadsim_bin()), "plot", str(mcap_path), "-o", str(out), "--size", "640x720"],
            capture_output=True, text=True,
        )
        assert r.returncode == 0, r.stdout + r.stderr
    root = ET.parse(svg).getroot()
    assert root.tag == "{http://www.w3.org/2000/svg}svg"
    assert (root.get("width"), root.get("height")) == ("640", "720")
    texts = {(t.text or "").strip() for t in root.iter("{http://www.w3.org/2000/svg}text")}
    for title in ("Position", "Attitude quaternion", "Euler angles", "Velocity", "Body rates"):
        assert title in texts, sorted(texts)
    width, height, rows = png_pixels(png.read_bytes())
    assert (width, height) == (640, 720)
    colours = {row[x:x + 3] for row in rows for x in range(0, len(row), 3)}
    # Anti-aliased lines and text blend into the white: hundreds of colours, not a palette.
    assert len(colours) > 100, len(colours)
