"""The example script (tests/python/examples/fly_mission.py) runs as documented: it starts its own
node in lockstep (--spawn), flies the hover and the square through the chosen backend, lands,
and exits 0."""

from __future__ import annotations

import os
import re
import subprocess
import sys
import time

from commander_testing import require_backend, with_backends
from conftest import REPO

EXAMPLE = REPO / "tests" / "python" / "examples" / "fly_mission.py"


@with_backends
def test_mission_example_script_flies_hover_and_square(dds_domain, quadsim_bin, backend):
    require_backend(backend)
    t0 = time.monotonic()
    cmd = [
        sys.executable,
        str(EXAMPLE),
        "--spawn",
        "--lockstep",
        "--domain",
        str(dds_domain),
        "--backend",
        backend,
    ]
    env = dict(os.environ, QUADSIM_BIN=str(quadsim_bin))
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=120, env=env)
    out = res.stdout
    print(out)
    assert res.returncode == 0, f"{' '.join(cmd)} exited {res.returncode}\n{out}\n{res.stderr}"
    assert f"backend {backend}" in out
    hold = re.search(r"hover: held 1.5 m for 5.0 s: \|z error\| max ([0-9.]+) cm", out)
    assert hold and float(hold.group(1)) < 5.0, out
    corners = [float(x) for x in re.findall(r"corner \d .*: closest ([0-9.]+) cm", out)]
    assert len(corners) == 4 and max(corners) < 20.0, out
    assert "hover: held" in out and out.count("landed: True") == 2, out
    assert "0 rejected; failsafe engaged 0 times" in out, out
    print(f"[{backend}] example wall time {time.monotonic() - t0:.2f} s")
