"""The recording file: round trip, crash safety under SIGKILL, and bad files."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import h5py
import numpy as np
import pytest

import gelatina as gel
from conftest import hanging_torus_scene

#: A long run of a soft box: slow enough to be killed mid-run, frames written all along.
KILL_SCRIPT = """
import sys, gelatina as gel
scene = gel.Scene()
body = scene.add_body(gel.mesh.box(size=(2, 1, 1), cells=(8, 4, 4)),
                      gel.Material(young=1e5, poisson=0.3), name="box")
scene.pin(body, [0, 9, 45])
scene.simulate(duration=1000.0, fps=200, rtol=1e-7, atol=1e-10, output=sys.argv[1])
"""


def test_round_trip(tmp_path: Path) -> None:
    out = tmp_path / "run.h5"
    rec = hanging_torus_scene().simulate(duration=0.2, fps=30, output=out)
    back = gel.load(out)
    assert back.complete and rec.complete
    assert back.frame_count == 7
    np.testing.assert_array_equal(back.positions, rec.positions)
    np.testing.assert_array_equal(back.times, rec.times)
    assert back.bodies[0].name == "torus" and back.bodies[0].vertex_count == 180
    assert back.tets.shape == (480, 4) and back.surface_faces.shape == (320, 3)
    assert back.pinned.tolist() == [0]
    assert back.reactions.shape == (7, 1, 3)
    assert back.stats["steps"] > 0 and "wall_time" in back.stats
    assert back.attrs["integrator"] == "rkf45" and back.fps == 30
    np.testing.assert_allclose(back.energy.total, rec.energy.total)
    assert back.body_positions("torus").shape == (7, 180, 3)


def test_scene_text_is_stored(tmp_path: Path) -> None:
    scene = gel.Scene.from_toml(Path(__file__).parents[1] / "examples" / "torus.toml")
    rec = scene.simulate(duration=0.05, fps=20, output=tmp_path / "t.h5")
    assert "liesenfeld-stolfi" in gel.load(tmp_path / "t.h5").scene_text
    assert rec.frame_count == 2


def test_sigkill_keeps_every_frame_written(tmp_path: Path) -> None:
    out = tmp_path / "killed.h5"
    proc = subprocess.Popen([sys.executable, "-c", KILL_SCRIPT, str(out)])
    try:
        deadline = time.monotonic() + 60
        frames = 0
        while time.monotonic() < deadline and frames < 20:
            time.sleep(0.2)
            if out.exists():
                try:
                    with h5py.File(out, "r", swmr=True, locking=False) as f:
                        frames = f["frames/time"].shape[0]
                except (OSError, KeyError):
                    frames = 0
        assert frames >= 20, "the run wrote no frames in time"
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    assert proc.returncode == -signal.SIGKILL
    rec = gel.load(out)
    assert not rec.complete
    assert rec.frame_count >= 20
    np.testing.assert_allclose(rec.times, np.arange(rec.frame_count) / 200, atol=1e-12)
    assert np.all(np.isfinite(rec.positions)) and rec.positions.shape[1:] == (225, 3)
    assert np.all(np.isfinite(rec.energy.total))
    assert os.path.getsize(out) > 0


def test_missing_foreign_and_truncated_files(tmp_path: Path) -> None:
    with pytest.raises(gel.RecordingError, match="no such recording file"):
        gel.load(tmp_path / "none.h5")
    text = tmp_path / "notes.h5"
    text.write_text("hello")
    with pytest.raises(gel.RecordingError, match="not an HDF5 file"):
        gel.load(text)
    foreign = tmp_path / "foreign.h5"
    with h5py.File(foreign, "w") as f:
        f["x"] = 1
    with pytest.raises(gel.RecordingError, match="not a gelatina recording"):
        gel.load(foreign)
    good = tmp_path / "good.h5"
    hanging_torus_scene().simulate(duration=0.1, fps=30, output=good)
    data = good.read_bytes()
    truncated = tmp_path / "truncated.h5"
    truncated.write_bytes(data[: len(data) // 3])
    with pytest.raises(gel.RecordingError, match="truncated or damaged"):
        gel.load(truncated)


def test_a_version_2_file_reads_with_its_simulation_surfaces(tmp_path: Path) -> None:
    scene = gel.Scene()
    scene.add_plane((0, 0, -1), (0, 0, 1))
    scene.add_body(gel.mesh.box(size=(0.2, 0.2, 0.2)), gel.Material(young=1e5, poisson=0.3), name="cube")
    out = tmp_path / "v2.h5"
    scene.simulate(duration=0.1, fps=30, output=out, integrator="rkf45")
    # What a version 2 file lacks: render surfaces, materials, colliders.
    with h5py.File(out, "r+") as f:
        for group in ("render", "materials", "colliders", "mesh/tet_material"):
            del f[group]
        f.attrs["format_version"] = 2
    rec = gel.load(out)
    assert rec.attrs["format_version"] == 2
    assert rec.material_names == ["cube"] and rec.tet_material.tolist() == [0] * 6
    assert not rec.render.embedded.any()
    used = np.unique(rec.surface_faces)
    np.testing.assert_array_equal(rec.render_positions, rec.positions[:, used])
    assert rec.colliders.plane_points.shape == (0, 3)
    # The version 3 file itself holds them.
    fresh = gel.Scene()
    fresh.add_plane((0, 0, -1), (0, 0, 1))
    fresh.add_body(gel.mesh.box(size=(0.2, 0.2, 0.2)), gel.Material(young=1e5, poisson=0.3), name="cube")
    rec3 = fresh.simulate(duration=0.1, fps=30, output=tmp_path / "v3.h5", integrator="rkf45")
    np.testing.assert_allclose(gel.load(rec3.path).colliders.plane_normals, [[0, 0, 1]])
