"""`quadsim info` agrees with an independent reader (Python `mcap`) on every count, for a
finalized file and for one cut short."""

from __future__ import annotations

import re
import subprocess
from collections import Counter
from pathlib import Path

from mcap.reader import NonSeekingReader

from conftest import SCENARIO_DIR, find_quadsim_bin, run_sim

ROW = re.compile(r"^  (\S+)\s+(\S+)\s+(\d+) msgs", re.MULTILINE)


def info(path: Path) -> tuple[str, dict[str, tuple[str, int]]]:
    out = subprocess.run(
        [str(find_quadsim_bin()), "info", str(path)], check=True, capture_output=True, text=True
    ).stdout
    return out, {m[1]: (m[2], int(m[3])) for m in ROW.finditer(out)}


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
    assert "mode sim" not in out and "sim mode" in out


def test_info_reads_a_file_cut_short(tmp_path):
    mcap_path, _ = run_sim(tmp_path, SCENARIO_DIR / "seed_yaw.yaml")
    data = mcap_path.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) // 2])
    out, rows = info(cut)
    assert "cut short" in out and "quadsim salvage" in out
    total = sum(n for _, n in rows.values())
    assert 0 < total < sum(independent_counts(mcap_path)[0].values())
