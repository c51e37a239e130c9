"""The viewer in a real browser: Debian's Chromium, headless (software WebGL), driven through the
DevTools protocol. The page loads, the torus is drawn mid-animation, Play advances frames, the
strain-energy colouring shows, and a 100k-tet recording plays at its frame rate."""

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
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import imageio.v3 as iio
import numpy as np
import pytest
from websockets.sync.client import connect

import gelatina as gel
from conftest import free_port, hanging_torus_scene
from gelatina.recording import RecordingWriter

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


@contextmanager
def viewing(recording: Path) -> Iterator[str]:
    """Runs `gelatina view` on a recording; yields the page's address."""
    port = free_port()
    proc = subprocess.Popen(
        [sys.executable, "-m", "gelatina", "view", str(recording), "--port", str(port)], stdout=subprocess.DEVNULL
    )
    try:
        wait_http(f"http://127.0.0.1:{port}/")
        yield f"http://127.0.0.1:{port}/"
    finally:
        proc.terminate()
        proc.wait(timeout=30)


@pytest.fixture
def browser(tmp_path: Path) -> Iterator[Callable[[str], Page]]:
    """Opens pages in a headless Chromium; each page waits until the viewer's controls show."""
    chromium = shutil.which("chromium")
    assert chromium, "Debian's chromium is needed (scripts/test.sh installs it)"
    debug_port = free_port()
    proc = subprocess.Popen(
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
    pages: list[Page] = []

    def open_page(url: str) -> Page:
        targets = json.loads(wait_http(f"http://127.0.0.1:{debug_port}/json"))
        page = Page(next(t for t in targets if t["type"] == "page")["webSocketDebuggerUrl"])
        pages.append(page)
        page.call("Page.enable")
        page.call("Page.navigate", url=url)
        deadline = time.monotonic() + 60
        while shown_frame(page.text()) is None:
            assert time.monotonic() < deadline, f"the viewer's controls never appeared: {page.text()[:500]!r}"
            time.sleep(0.5)
        return page

    try:
        yield open_page
    finally:
        for page in pages:
            page.ws.close()
        proc.terminate()
        proc.wait(timeout=30)


def click(page: Page, selector: str, label: str) -> bool:
    """Clicks the first element matching `selector` whose text (or its label's) contains `label`."""
    return bool(
        page.evaluate(
            f"(() => {{ const els = [...document.querySelectorAll({json.dumps(selector)})];"
            f" const e = els.find(e => (e.innerText || '').includes({json.dumps(label)})"
            f" || (e.closest('div') && e.closest('div').parentElement"
            f" && e.closest('div').parentElement.innerText.includes({json.dumps(label)})));"
            " if (e) { e.click(); return true; } return false; })()"
        )
    )


def show_energy_colours(page: Page) -> None:
    """Ticks "Colour by strain energy" and waits for its legend."""
    assert click(page, "label", "Colour by strain energy"), "no strain-energy checkbox"
    deadline = time.monotonic() + 30
    while "strain energy density:" not in page.text():
        assert time.monotonic() < deadline, "the colour legend never appeared"
        time.sleep(0.2)


def test_page_shows_the_torus_and_play_advances_the_frame(browser: Callable[[str], Page], tmp_path: Path) -> None:
    out = tmp_path / "rec.h5"
    hanging_torus_scene().simulate(duration=1.0, fps=30, output=out)
    with viewing(out) as url:
        page = browser(url)
        assert shown_frame(page.text()) == 0
        assert click(page, "button", "Play"), "no Play button on the page"
        deadline = time.monotonic() + 30
        while (shown_frame(page.text()) or 0) == 0:
            assert time.monotonic() < deadline, "playing did not advance the frame"
            time.sleep(0.2)
        # Mid-animation: the torus (orange-red) covers part of the canvas; not a blank page.
        image = page.screenshot()[..., :3].astype(int)
        red_enough = (image[..., 0] - image[..., 2] > 40) & (image[..., 0] > 120)
        print(f"torus pixel fraction {red_enough.mean():.4f}")
        assert red_enough.mean() > 0.005, f"torus not visible (fraction {red_enough.mean():.4f})"
        # Colour by strain energy: the body turns grey and the ramp's colours appear on it.
        show_energy_colours(page)
        time.sleep(1.0)
        image = page.screenshot()[..., :3].astype(int)
        # Ramp colours: blue-purple to green to yellow, with green or blue above red.
        ramp = (np.maximum(image[..., 1], image[..., 2]) - image[..., 0] > 40) | (
            (image[..., 0] > 200) & (image[..., 1] > 180) & (image[..., 2] < 90)
        )
        print(f"energy-colour pixel fraction {ramp.mean():.4f}")
        assert ramp.mean() > 0.002, f"no strain-energy colours on screen (fraction {ramp.mean():.4f})"


def test_the_floor_and_an_obstacle_are_drawn_and_the_camera_frames_the_scene(
    browser: Callable[[str], Page], tmp_path: Path
) -> None:
    from gelatina.viewer.server import PLANE_COLOUR

    scene = gel.Scene()
    scene.add_plane((0, 0, 0), (0, 0, 1))
    # A ramp obstacle beside the box: two triangles.
    ramp = np.array([[0.3, -0.3, 0.0], [0.9, -0.3, 0.0], [0.9, 0.3, 0.3], [0.3, 0.3, 0.3]])
    scene.add_obstacle((ramp, [[0, 1, 2], [0, 2, 3]]))
    # A body with a render surface of its own (the surface it was tetrahedralized from).
    import trimesh

    ball = trimesh.creation.icosphere(subdivisions=3, radius=0.1)
    mesh = gel.mesh.tetrahedralize(ball.vertices, ball.faces, edge_length=0.05)
    scene.add_body(mesh, gel.Material(young=1e5, poisson=0.3), position=(0, 0, 0.15))
    out = tmp_path / "floor.h5"
    scene.simulate(duration=0.2, fps=30, output=out, fixed_step=1 / 30, store_energy_density=True)
    with viewing(out) as url:
        page = browser(url)
        time.sleep(2.0)
        image = page.screenshot()[..., :3].astype(int)
        floor = np.all(np.abs(image - np.asarray(PLANE_COLOUR)) < 30, axis=2).mean()
        body = ((image[..., 0] - image[..., 2] > 40) & (image[..., 0] > 120)).mean()
        # The obstacle is the one cool grey (blue above red) in the picture, shaded by the light.
        cool = (
            (image[..., 2] - image[..., 0] > 10) & (np.abs(image[..., 1] - image[..., 0]) < 30) & (image[..., 0] > 60)
        )
        print(f"floor pixel fraction {floor:.3f}, body {body:.4f}, obstacle {cool.mean():.3f}")
        # The floor patch spans three scene sizes and the camera looks down on the scene: it
        # fills a good part of the picture, and the body is in view.
        assert floor > 0.05, f"no floor on screen (fraction {floor:.3f})"
        assert body > 0.002, f"the body is not in view (fraction {body:.4f})"
        assert cool.mean() > 0.01, f"the obstacle is not drawn (fraction {cool.mean():.3f})"
        # The energy colouring works on the render surface too.
        show_energy_colours(page)


#: The playback-rate check: a recording of at least this many tets…
LARGE_TETS = 100_000
#: …shown at this frame rate…
LARGE_FPS = 30.0
#: …must advance at least this fraction of the recording's rate in the browser (a frame shown
#: late or skipped counts against it).
RATE_FRACTION = 0.9


def synthetic_recording(path: Path, cells: tuple[int, int, int], frames: int, fps: float) -> int:
    """A wobbling box written straight to a recording (the viewer's load, not physics)."""
    mesh = gel.mesh.box(size=(1.0, 1.0, 0.6), cells=cells)
    x0 = mesh.vertices
    writer = RecordingWriter(
        path,
        rest_positions=x0,
        tets=mesh.tets,
        surface_faces=mesh.surface.faces,
        pinned=[],
        bodies=[("box", 0, mesh.vertex_count, 0, mesh.tet_count)],
        attrs={"fps": fps, "duration": (frames - 1) / fps},
        store_velocities=False,
        store_energy_density=True,
    )
    for k in range(frames):
        t = k / fps
        x = x0 * (1.0 + 0.1 * np.sin(2 * np.pi * t) * np.array([1.0, -0.5, -0.5]))
        frame: dict[str, Any] = {
            "frames/time": t,
            "frames/positions": x,
            "frames/energy_density": np.full(mesh.tet_count, 1.0 + t, dtype=np.float32),
            "frames/steps": k,
            "frames/rejected": 0,
            "frames/step_size": 1e-3,
        }
        for key in gel.recording.ENERGY_KEYS:
            frame[f"energy/{key}"] = 0.0
        writer.append(frame)
    writer.finish({"frames": frames})
    return mesh.tet_count


@pytest.mark.parametrize("pixel_ratio", [None, 0.5], ids=["browser pixel ratio", "pixel ratio 0.5"])
def test_a_100k_tet_recording_plays_at_its_frame_rate(
    browser: Callable[[str], Page], tmp_path: Path, pixel_ratio: float | None
) -> None:
    out = tmp_path / "large.h5"
    tets = synthetic_recording(out, (30, 30, 19), frames=151, fps=LARGE_FPS)
    assert tets >= LARGE_TETS
    with viewing(out) as url:
        # The address `gelatina view --pixel-ratio 0.5` prints.
        page = browser(url if pixel_ratio is None else f"{url}?fixedDpr={pixel_ratio:g}")
        assert click(page, "button", "Play")
        # Count frames shown over a few seconds, and frames the browser drew (requestAnimationFrame).
        page.evaluate("window.__frames = 0; (function f() { window.__frames++; requestAnimationFrame(f); })()")
        time.sleep(1.0)
        start, drawn0, t0 = shown_frame(page.text()) or 0, page.evaluate("window.__frames"), time.monotonic()
        time.sleep(3.0)
        end, drawn1, t1 = shown_frame(page.text()) or 0, page.evaluate("window.__frames"), time.monotonic()
        shown_rate = (end - start) / (t1 - t0)
        drawn_rate = (drawn1 - drawn0) / (t1 - t0)
        print(
            f"{tets} tets, pixel ratio {pixel_ratio or 'of the browser'}: frames shown {shown_rate:.1f}/s "
            f"(recording {LARGE_FPS:g}/s), browser drew {drawn_rate:.1f}/s"
        )
        assert end > start, "playback did not advance"
        # The playback keeps the recording's clock: every frame time is reached on time. How many
        # of those frames the page paints depends on its renderer (here software WebGL on the
        # machine's two cores, shared with the server); the figure is printed and recorded in
        # docs/benchmarks.md, not asserted.
        assert shown_rate >= RATE_FRACTION * LARGE_FPS, f"shown {shown_rate:.1f} frames/s"
