"""A real browser (Debian's headless Chromium) opens the project's live page (web/live.html,
three.js vendored by web/build), which connects to `quadsim run --live` over the Foxglove
WebSocket protocol and draws the vehicle; two screenshots a second apart, taken over the Chrome
DevTools Protocol, show the vehicle (its orange front rotor) in two different places, where the
page says it projected the received pose. The later screenshot is kept as
``$QUADSIM_SCREENSHOT_DIR/live_view.png`` when that variable is set (the picture in the README
and docs/live-view.md).

tests/run installs chromium and runs web/build (outside the private network namespace, where
the package mirrors are reachable); without them this test fails and says what to run."""

from __future__ import annotations

import base64
import functools
import http.server
import json
import os
import shutil
import subprocess
import threading
import time
import urllib.request
from pathlib import Path

import pytest
from websockets.sync.client import connect

from foxglove_ws import live_url
from png_image import png_pixels

WEB = Path(__file__).resolve().parents[2] / "web"
SIZE = (800, 560)


def chromium() -> str:
    for name in ("chromium", "chromium-browser", "google-chrome"):
        if path := shutil.which(name):
            return path
    pytest.fail("no chromium: `apt-get install chromium` (tests/run does)", pytrace=False)


class DevTools:
    """One page of a headless Chromium, driven over the DevTools Protocol."""

    def __init__(self, port: int):
        deadline = time.monotonic() + 20
        while True:
            try:
                with urllib.request.urlopen(f"http://127.0.0.1:{port}/json/list", timeout=2) as r:
                    pages = [p for p in json.load(r) if p["type"] == "page"]
                if pages:
                    break
            except OSError:
                pass
            assert time.monotonic() < deadline, "chromium's DevTools did not come up"
            time.sleep(0.2)
        self.conn = connect(pages[0]["webSocketDebuggerUrl"], max_size=None)
        self.ws = self.conn.__enter__()
        self.next_id = 0

    def call(self, method: str, **params) -> dict:
        self.next_id += 1
        self.ws.send(json.dumps({"id": self.next_id, "method": method, "params": params}))
        while True:
            msg = json.loads(self.ws.recv(timeout=30))
            if msg.get("id") == self.next_id:
                assert "error" not in msg, msg
                return msg["result"]

    def state(self) -> dict:
        r = self.call(
            "Runtime.evaluate",
            expression="JSON.stringify(window.quadsim || null)",
            returnByValue=True,
        )
        return json.loads(r["result"].get("value") or "null") or {}

    def screenshot(self) -> bytes:
        return base64.b64decode(self.call("Page.captureScreenshot", format="png")["data"])

    def close(self) -> None:
        self.conn.__exit__(None, None, None)


def orange_centroid(png: bytes) -> tuple[float, float, int]:
    """The centroid and count of the front rotor's pixels (unlit orange #f2731a)."""
    w, _h, rows = png_pixels(png)
    xs = ys = n = 0
    for y, row in enumerate(rows):
        for x in range(w):
            r, g, b = row[3 * x], row[3 * x + 1], row[3 * x + 2]
            if r > 200 and 80 < g < 150 and b < 70:
                xs, ys, n = xs + x, ys + y, n + 1
    assert n > 0, "no front rotor in the screenshot"
    return xs / n, ys / n, n


def test_a_browser_draws_the_vehicle_moving(start_node, tmp_path):
    assert (WEB / "vendor" / "three.module.js").is_file(), "run web/build first (tests/run does)"
    browser = chromium()
    # Hovering while gliding along +x and up: it crosses the picture of the fixed camera.
    node = start_node(
        record=False,
        extra_args=("--live", "127.0.0.1:0"),
        params={
            "command.initial": "hover",
            "initial_state.position": [0.0, 0.0, 2.0],
            "initial_state.velocity": [1.5, 0.0, 0.4],
        },
    )
    url = live_url(node)
    handler = functools.partial(http.server.SimpleHTTPRequestHandler, directory=str(WEB))
    httpd = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    threading.Thread(target=httpd.serve_forever, daemon=True).start()
    page = f"http://127.0.0.1:{httpd.server_address[1]}/live.html?ws={url}&ns=/quad"
    devtools_port = 9222
    # The browser has its own copy of the log file: ours is closed once it started.
    with open(tmp_path / "chromium.log", "wb") as log:
        proc = subprocess.Popen(
            [
                browser,
                "--headless=new",
                "--no-sandbox",
                "--disable-gpu-sandbox",
                "--use-angle=swiftshader",
                "--enable-unsafe-swiftshader",
                "--no-first-run",
                f"--user-data-dir={tmp_path / 'chromium'}",
                f"--window-size={SIZE[0]},{SIZE[1]}",
                f"--remote-debugging-port={devtools_port}",
                page,
            ],
            stdout=subprocess.DEVNULL,
            stderr=log,
        )
    try:
        dt = DevTools(devtools_port)
        deadline = time.monotonic() + 20
        while not (s := dt.state()).get("screen"):
            assert time.monotonic() < deadline, (s, (tmp_path / "chromium.log").read_text()[-2000:])
            time.sleep(0.2)
        first_state, first = s, dt.screenshot()
        time.sleep(1.5)
        second_state, second = dt.state(), dt.screenshot()
        dt.close()
    finally:
        proc.terminate()
        proc.wait(timeout=10)
        httpd.shutdown()
    node.stop()
    (tmp_path / "first.png").write_bytes(first)
    (tmp_path / "second.png").write_bytes(second)

    assert "/quad/pose" in first_state["channels"]
    assert second_state["poses"] > first_state["poses"] + 500  # ~1 kHz into the page
    assert second_state["last"]["p"][0] > first_state["last"]["p"][0] + 1.0
    (x0, y0, _n0), (x1, y1, _n1) = orange_centroid(first), orange_centroid(second)
    moved = ((x1 - x0) ** 2 + (y1 - y0) ** 2) ** 0.5
    print(f"front rotor at ({x0:.0f}, {y0:.0f}) then ({x1:.0f}, {y1:.0f}): moved {moved:.0f} px")
    assert moved > 20, (x0, y0, x1, y1)
    # Where the page says it drew the vehicle's centre: the rotor is within an arm of it.
    for (x, y), state in (((x0, y0), first_state), ((x1, y1), second_state)):
        sx, sy = state["screen"]
        assert abs(x - sx) < 120 and abs(y - sy) < 120, ((x, y), (sx, sy))
    if out := os.environ.get("QUADSIM_SCREENSHOT_DIR"):
        Path(out).mkdir(parents=True, exist_ok=True)
        (Path(out) / "live_view.png").write_bytes(second)
