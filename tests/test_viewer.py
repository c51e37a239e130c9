"""The viewer: the playback clock, and the server starting from the command with its address.
(The page itself is tested in a real browser in test_viewer_browser.py.)"""

from __future__ import annotations

import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import numpy as np
import pytest

import gelatina as gel
from conftest import free_port, hanging_torus_scene
from gelatina.viewer import Player


def test_player_plays_at_the_recording_rate_loops_and_steps() -> None:
    p = Player(frame_count=61, fps=60)
    assert p.tick(0.5) == 0, "paused: no motion"
    p.playing = True
    assert p.tick(0.5) == 30
    p.speed = 2.0
    assert p.tick(0.25) == 60
    assert p.tick(0.5 / 60) == 0, "loops after the last frame"
    p.loop = False
    p.seek(59)
    p.tick(1.0)
    assert p.frame == 60 and not p.playing
    assert p.step(-5) == 55 and not p.playing
    assert p.seek(1000) == 60
    with pytest.raises(gel.GelatinaError, match="no frames"):
        Player(frame_count=0, fps=60)


def test_view_command_serves_the_page_and_prints_its_address(tmp_path: Path) -> None:
    out = tmp_path / "rec.h5"
    hanging_torus_scene().simulate(duration=0.2, fps=30, output=out)
    port = free_port()
    proc = subprocess.Popen(
        [sys.executable, "-m", "gelatina", "view", str(out), "--port", str(port), "--pixel-ratio", "0.5"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        assert proc.stdout is not None
        # viser prints a banner of its own first; the command's line names the address to open.
        lines = []
        while not any("gelatina view: open" in x for x in lines) and len(lines) < 50:
            lines.append(proc.stdout.readline())
            assert lines[-1] or proc.poll() is None, "".join(lines) + (proc.stderr.read() if proc.stderr else "")
        # The pixel ratio travels in the address (viser's page reads it from there).
        assert f"gelatina view: open http://localhost:{port}/?fixedDpr=0.5 in" in lines[-1], "".join(lines)
        deadline = time.monotonic() + 30
        while True:
            try:
                with urllib.request.urlopen(f"http://127.0.0.1:{port}/", timeout=5) as r:
                    assert r.status == 200 and b"<html" in r.read(400).lower()
                break
            except OSError:
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.2)
    finally:
        proc.terminate()
        proc.wait(timeout=30)


def test_view_command_rejects_a_bad_pixel_ratio(tmp_path: Path) -> None:
    out = tmp_path / "rec.h5"
    hanging_torus_scene().simulate(duration=0.1, fps=30, output=out)
    r = subprocess.run(
        [sys.executable, "-m", "gelatina", "view", str(out), "--pixel-ratio", "0"], capture_output=True, text=True
    )
    assert r.returncode != 0 and "--pixel-ratio 0 is invalid: use a number in (0, 4]" in r.stderr


def test_energy_colouring_maps_vertex_means_on_a_log_ramp() -> None:
    from gelatina.viewer.colouring import ENERGY_RAMP, EnergyColouring

    # Two tets sharing the face (1, 2, 3); vertex 0 only in tet 0, vertex 4 only in tet 1.
    tets = np.array([[0, 1, 2, 3], [4, 1, 2, 3]])
    density = np.array([[1.0, 1000.0], [1000.0, 1000.0]], dtype=np.float32)
    c = EnergyColouring(tets, np.arange(5), density)
    assert c.log_range == pytest.approx((0.0, 3.0))
    frame0 = c.colours(0)
    np.testing.assert_array_equal(frame0[0], ENERGY_RAMP[0])  # the lowest value: the ramp's start
    np.testing.assert_array_equal(frame0[4], ENERGY_RAMP[-1])  # the highest: its end
    assert len({tuple(row) for row in frame0[1:4]}) == 1  # shared vertices: the mean, in between
    assert frame0.dtype == np.uint8 and frame0.shape == (5, 3)
    np.testing.assert_array_equal(c.colours(1), np.tile(ENERGY_RAMP[-1], (5, 1)).astype(np.uint8))
    assert "J/m³" in c.legend()


def test_viewer_plays_recordings_with_contacts_constraints_and_prescribed_vertices(tmp_path: Path) -> None:
    from gelatina.viewer.server import serve

    scene = gel.Scene()
    material = gel.Material(young=1e6, poisson=0.3, shear_viscosity=200.0)
    a = scene.add_body(gel.mesh.box(size=(0.2, 0.2, 0.2), cells=(2, 2, 2)), material, name="a", position=(0, 0, 0.15))
    b = scene.add_body(gel.mesh.box(size=(0.2, 0.2, 0.2), cells=(2, 2, 2)), material, name="b", position=(0.2, 0, 0.15))
    scene.joint(a, gel.select.nearest((0.1, 0.1, 0.25)), b)
    scene.prescribe(a, gel.select.nearest((-0.1, 0.1, 0.25)), [(0.0, (0, 0, 0)), (0.5, (0, 0, 0.05))])
    scene.add_plane()
    rec = scene.simulate(0.5, 30, output=tmp_path / "rec.h5")
    assert any(len(rec.contact_forces(k)[0]) for k in range(rec.frame_count))
    server, player, stop = serve(gel.load(tmp_path / "rec.h5"), port=free_port())
    try:
        player.playing = True
        time.sleep(0.6)
        assert player.frame > 0
    finally:
        stop.set()
        time.sleep(0.1)  # let the playback thread see the stop before the server closes
        server.stop()


def test_the_viewer_follows_a_run_while_it_writes(tmp_path: Path) -> None:
    # A run in another process that writes a frame every 50 ms; the viewer, started on its
    # first frames, keeps up with the rest and shows each newest frame as it comes.
    from gelatina.recording import written_frames
    from gelatina.viewer.server import FOLLOW_SECONDS, serve

    out = tmp_path / "run.h5"
    script = (
        "import time\n"
        "from conftest import hanging_torus_scene\n"
        f"hanging_torus_scene().simulate(duration=1.0, fps=30, output={str(out)!r}, "
        "progress=lambda *a: time.sleep(0.05))\n"
    )
    run = subprocess.Popen([sys.executable, "-c", script], cwd=Path(__file__).parent)
    try:
        deadline = time.monotonic() + 60
        while written_frames(out)[0] < 3:
            assert time.monotonic() < deadline and run.poll() is None, "the run never wrote its first frames"
            time.sleep(0.05)
        first = gel.load(out)
        server, player, stop = serve(first, port=free_port(), follow=out)
        try:
            assert player.frame_count == first.frame_count < 31
            seen = set()
            while player.frame_count < 31:
                assert time.monotonic() < deadline, f"the viewer stopped at {player.frame_count} frames"
                seen.add(player.frame_count)
                time.sleep(FOLLOW_SECONDS / 2)
            # It grew in steps as the run wrote, and stands on the newest frame.
            assert len(seen) > 3
            time.sleep(2 * FOLLOW_SECONDS)
            assert player.frame == 30
        finally:
            stop.set()
            time.sleep(0.1)
            server.stop()
        assert run.wait(timeout=60) == 0
    finally:
        run.kill()
