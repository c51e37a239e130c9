"""The viewer in a real browser: Debian's Chromium, headless (software WebGL), driven through the
DevTools protocol. The page loads, the torus is drawn mid-animation, and Play advances frames."""

from __future__ import annotations

import base64
import io
import json
import re
import shutil
import subprocess
import sys
import time
import urllib.request
from pathlib import Path
from typing import Any

import imageio.v3 as iio
import numpy as np
import pytest
from websockets.sync.client import connect

from conftest import free_port, hanging_torus_scene

#: Flags for a headless Chromium on a machine without GPU or network (see the tool notes).
CHROMIUM_FLAGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--enable-unsafe-swiftshader",
    "--use-angle=swiftshader",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
    "--window-size=1000,700",
]


def wait_http(url: str, timeout: float = 30) -> bytes:
    deadline = time.monotonic() + timeout
    while True:
        try:
            with urllib.request.urlopen(url, timeout=5) as r:
                return bytes(r.read())
        except OSError:
            if time.monotonic() > deadline:
                raise
            time.sleep(0.2)


class Page:
    """A minimal DevTools-protocol client for one page."""

    def __init__(self, ws_url: str) -> None:
        self.ws = connect(ws_url, max_size=None)
        self.next_id = 0

    def call(self, method: str, **params: Any) -> dict[str, Any]:
        self.next_id += 1
        self.ws.send(json.dumps({"id": self.next_id, "method": method, "params": params}))
        while True:
            message = json.loads(self.ws.recv(timeout=60))
            if message.get("id") == self.next_id:
                if "error" in message:
                    raise RuntimeError(message["error"])
                return dict(message.get("result", {}))

    def evaluate(self, expression: str) -> Any:
        return self.call("Runtime.evaluate", expression=expression, returnByValue=True)["result"].get("value")

    def text(self) -> str:
        return str(self.evaluate("document.body ? document.body.innerText : ''") or "")

    def screenshot(self) -> np.ndarray:
        png = base64.b64decode(self.call("Page.captureScreenshot", format="png")["data"])
        return np.asarray(iio.imread(io.BytesIO(png)))


def shown_frame(text: str) -> int | None:
    match = re.search(r"frame (\d+) / \d+", text)
    return int(match.group(1)) if match else None


@pytest.fixture
def viewer(tmp_path: Path) -> Any:
    out = tmp_path / "rec.h5"
    hanging_torus_scene().simulate(duration=1.0, fps=30, output=out)
    port = free_port()
    proc = subprocess.Popen(
        [sys.executable, "-m", "gelatina", "view", str(out), "--port", str(port)], stdout=subprocess.DEVNULL
    )
    try:
        wait_http(f"http://127.0.0.1:{port}/")
        yield f"http://127.0.0.1:{port}/"
    finally:
        proc.terminate()
        proc.wait(timeout=30)


def test_page_shows_the_torus_and_play_advances_the_frame(viewer: str, tmp_path: Path) -> None:
    chromium = shutil.which("chromium")
    assert chromium, "Debian's chromium is needed (scripts/test.sh installs it)"
    debug_port = free_port()
    browser = subprocess.Popen(
        [
            chromium,
            *CHROMIUM_FLAGS,
            f"--remote-debugging-port={debug_port}",
            f"--user-data-dir={tmp_path / 'profile'}",
            "about:blank",
        ],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        targets = json.loads(wait_http(f"http://127.0.0.1:{debug_port}/json"))
        page = Page(next(t for t in targets if t["type"] == "page")["webSocketDebuggerUrl"])
        page.call("Page.enable")
        page.call("Page.navigate", url=viewer)
        deadline = time.monotonic() + 60
        while shown_frame(page.text()) is None:
            assert time.monotonic() < deadline, f"the viewer's controls never appeared: {page.text()[:500]!r}"
            time.sleep(0.5)
        assert shown_frame(page.text()) == 0
        clicked = page.evaluate(
            "(() => { const b = [...document.querySelectorAll('button')].find(b => b.innerText.includes('Play'));"
            " if (b) { b.click(); return true; } return false; })()"
        )
        assert clicked, "no Play button on the page"
        deadline = time.monotonic() + 30
        while (shown_frame(page.text()) or 0) == 0:
            assert time.monotonic() < deadline, "playing did not advance the frame"
            time.sleep(0.2)
        # Mid-animation: the torus (orange-red) covers part of the canvas; not a blank page.
        image = page.screenshot()[..., :3].astype(int)
        red_enough = (image[..., 0] - image[..., 2] > 40) & (image[..., 0] > 120)
        print(f"torus pixel fraction {red_enough.mean():.4f}")
        assert red_enough.mean() > 0.005, f"torus not visible (fraction {red_enough.mean():.4f})"
        page.ws.close()
    finally:
        browser.terminate()
        browser.wait(timeout=30)
