"""``motionlog view --serve`` in a real browser: headless Chromium shows the log's data.

Drives Chromium through chromedriver's W3C WebDriver HTTP API (no Selenium needed). The
viewer renders with WebGL on Chromium's software rasterizer (SwiftShader). The check: the
video frame from the log (a known colour gradient) is on screen, so the page loaded, the
viewer connected to the served recording and drew it under our layout.
"""

from __future__ import annotations

import base64
import io
import json
import shutil
import signal
import socket
import subprocess
import time
import urllib.request
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from tests.conftest import MOTIONLOG
from tests.replay.view_session import write_session
from tests.signals import sigint_default

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
CHROMEDRIVER = shutil.which("chromedriver")
pytestmark = pytest.mark.skipif(
    CHROMIUM is None or CHROMEDRIVER is None,
    reason="headless Chromium not installed (Debian packages chromium, chromium-driver)",
)
CHROME_FLAGS = [
    "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
    "--disable-background-networking", "--disable-component-update", "--disable-sync",
    "--window-size=1600,1000",
]  # fmt: skip


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _webdriver(base: str, method: str, path: str, body: dict | None = None) -> dict:
    data = None if body is None else json.dumps(body).encode()
    req = urllib.request.Request(base + path, data=data, method=method,
                                 headers={"Content-Type": "application/json"})  # fmt: skip
    with urllib.request.urlopen(req, timeout=60) as resp:
        return json.loads(resp.read())


def _wait_for_line(proc: subprocess.Popen, needle: str, timeout_s: float) -> str:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        line = proc.stdout.readline()
        if needle in line:
            return line
        if not line and proc.poll() is not None:
            break
    raise AssertionError(
        f"no {needle!r} from the viewer: {proc.stderr.read() if proc.stderr else ''}"
    )


def frame_on_screen(png: bytes) -> bool:
    """Whether the log's last video frame (blue/magenta/cyan corners) is drawn."""
    rgb = np.asarray(Image.open(io.BytesIO(png)).convert("RGB")).astype(int)
    r, g, b = rgb[..., 0], rgb[..., 1], rgb[..., 2]
    magenta = (r > 200) & (g < 80) & (b > 200)
    cyan = (r < 80) & (g > 200) & (b > 200)
    return bool(magenta.sum() > 500 and cyan.sum() > 500)


def test_served_web_viewer_shows_the_session(tmp_path):
    session = write_session(tmp_path / "session.mcap", duration_s=6.0)
    web, grpc, driver_port = _free_port(), _free_port(), _free_port()
    serve = subprocess.Popen(
        [*MOTIONLOG, "view", str(session), "-o", str(tmp_path / "s.rrd"),
         "--serve", "--web-port", str(web), "--grpc-port", str(grpc), "--duration", "180"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, preexec_fn=sigint_default,
    )  # fmt: skip
    driver = subprocess.Popen([CHROMEDRIVER, f"--port={driver_port}"],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)  # fmt: skip
    base = f"http://127.0.0.1:{driver_port}"
    sid = None
    shot = tmp_path / "viewer.png"
    try:
        line = _wait_for_line(serve, "serving", 60)
        url = line.split(" at ", 1)[1].split()[0]
        assert url.startswith(f"http://localhost:{web}/")
        for _ in range(100):  # chromedriver takes a moment to listen
            try:
                _webdriver(base, "GET", "/status")
                break
            except OSError:
                time.sleep(0.1)
        opts = {
            "binary": CHROMIUM,
            "args": [*CHROME_FLAGS, f"--user-data-dir={tmp_path / 'chrome'}"],
        }
        caps = {"capabilities": {"alwaysMatch": {"goog:chromeOptions": opts}}}
        sid = _webdriver(base, "POST", "/session", caps)["value"]["sessionId"]
        _webdriver(base, "POST", f"/session/{sid}/url", {"url": url})
        deadline = time.monotonic() + 240  # software WebGL on 2 busy cores can take minutes
        seen = False
        while time.monotonic() < deadline and not seen:
            time.sleep(2)
            try:
                reply = _webdriver(base, "GET", f"/session/{sid}/screenshot")
            except TimeoutError:  # the browser is still busy drawing: ask again
                continue
            png = base64.b64decode(reply["value"])
            shot.write_bytes(png)
            seen = frame_on_screen(png)
        assert seen, f"viewer never showed the session's video frame; last screenshot: {shot}"
    finally:
        if sid is not None:
            try:
                _webdriver(base, "DELETE", f"/session/{sid}")
            except OSError:
                pass
        driver.terminate()
        driver.wait(timeout=30)
        serve.send_signal(signal.SIGINT)
        try:
            serve.wait(timeout=30)
        except subprocess.TimeoutExpired:
            serve.kill()
    assert Path(shot).stat().st_size > 0
