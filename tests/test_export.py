"""Exporters: each output reads back with its own ecosystem's library and matches the recording."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import meshio
import numpy as np
import pytest

import gelatina as gel
from gelatina.export import export
from gelatina.export.surfaces import body_surfaces


@pytest.fixture(scope="module")
def recording(tmp_path_factory: pytest.TempPathFactory) -> gel.Recording:
    scene = gel.Scene()
    material = gel.Material(young=1e5, poisson=0.3)
    torus = scene.add_body(gel.mesh.torus(), material, name="torus", position=(-1.3, 0, 0))
    scene.pin(torus, [0])
    scene.add_body(gel.mesh.box(size=(0.5, 0.5, 0.5), cells=(2, 2, 2)), material, name="block 2", position=(0, 0, -3))
    out = tmp_path_factory.mktemp("rec") / "rec.h5"
    scene.simulate(duration=0.2, fps=30, output=out)
    return gel.load(out)


def test_energy_density_is_recorded(recording: gel.Recording) -> None:
    assert recording.energy_density is not None
    assert recording.energy_density.shape == (7, 480 + 48)
    assert recording.energy_density[0].max() == pytest.approx(0, abs=1e-6)
    assert recording.energy_density[-1].max() > 0


def test_usd_time_samples_match(recording: gel.Recording, tmp_path: Path) -> None:
    from pxr import Usd, UsdGeom

    path = tmp_path / "rec.usda"
    export(recording, "usd", path)
    stage = Usd.Stage.Open(str(path))
    assert stage.GetTimeCodesPerSecond() == 30
    assert UsdGeom.GetStageUpAxis(stage) == UsdGeom.Tokens.z
    for s, prim in zip(body_surfaces(recording), ("/World/torus", "/World/block_2"), strict=True):
        mesh = UsdGeom.Mesh(stage.GetPrimAtPath(prim))
        points = mesh.GetPointsAttr()
        assert points.GetNumTimeSamples() == recording.frame_count
        for k in (0, 3, 6):
            np.testing.assert_allclose(np.array(points.Get(k)), recording.positions[k, s.vertices], atol=1e-6)
        assert np.array(mesh.GetFaceVertexIndicesAttr().Get()).reshape(-1, 3).tolist() == s.faces.tolist()
        # Motion blur and framing: velocities and extents per frame.
        assert mesh.GetVelocitiesAttr().GetNumTimeSamples() == recording.frame_count
        lo, hi = np.array(mesh.GetExtentAttr().Get(6))
        np.testing.assert_allclose(lo, s.positions[6].min(axis=0), atol=1e-6)
        np.testing.assert_allclose(hi, s.positions[6].max(axis=0), atol=1e-6)
        colours = np.array(mesh.GetDisplayColorAttr().Get(6))
        assert colours.shape == (len(s.positions[6]), 3) and 0 <= colours.min() and colours.max() <= 1


def test_glb_morph_targets_match(recording: gel.Recording, tmp_path: Path) -> None:
    import pygltflib

    path = tmp_path / "rec.glb"
    export(recording, "glb", path)
    g = pygltflib.GLTF2().load(str(path))
    blob = g.binary_blob()

    def read(index: int) -> np.ndarray:
        acc = g.accessors[index]
        view = g.bufferViews[acc.bufferView]
        width = {"SCALAR": 1, "VEC3": 3}[acc.type]
        dtype = np.float32 if acc.componentType == pygltflib.FLOAT else np.uint32
        data = np.frombuffer(blob, dtype=dtype, count=acc.count * width, offset=view.byteOffset)
        return data.reshape(acc.count, width) if width > 1 else data

    assert len(g.meshes) == 2 and len(g.animations) == 1
    np.testing.assert_allclose(read(g.animations[0].samplers[0].input), recording.times, atol=1e-6)
    for mesh, s in zip(g.meshes, body_surfaces(recording), strict=True):
        primitive = mesh.primitives[0]
        base = read(primitive.attributes.POSITION)
        assert len(primitive.targets) == recording.frame_count
        for k in (0, 4, 6):
            np.testing.assert_allclose(
                base + read(primitive.targets[k]["POSITION"]), recording.positions[k, s.vertices], atol=1e-5
            )
        assert read(primitive.indices).reshape(-1, 3).tolist() == s.faces.tolist()


def test_vtk_series_matches(recording: gel.Recording, tmp_path: Path) -> None:
    files = export(recording, "vtk", tmp_path / "rec.pvd")
    # The collection, then per frame the tets (part 0) and the surfaces (part 1).
    assert files[0].suffix == ".pvd" and len(files) == 1 + 2 * recording.frame_count
    text = files[0].read_text()
    assert text.count("<DataSet") == 2 * recording.frame_count and text.count('part="1"') == recording.frame_count
    surfaces = body_surfaces(recording)
    for k in (0, 6):
        m = meshio.read(files[1 + 2 * k])
        np.testing.assert_allclose(m.points, recording.positions[k])
        assert m.cells_dict["tetra"].tolist() == recording.tets.tolist()
        assert recording.energy_density is not None
        np.testing.assert_allclose(m.cell_data["strain_energy_density"][0], recording.energy_density[k])
        assert m.cell_data["material"][0].tolist() == recording.tet_material.tolist()
        shell = meshio.read(files[2 + 2 * k])
        np.testing.assert_allclose(shell.points, np.concatenate([s.positions[k] for s in surfaces]))
        assert len(shell.cells_dict["triangle"]) == sum(len(s.faces) for s in surfaces)


def test_obj_sequence_matches(recording: gel.Recording, tmp_path: Path) -> None:
    files = export(recording, "obj", tmp_path / "rec.obj")
    assert len(files) == recording.frame_count
    m = meshio.read(files[5])
    surfaces = body_surfaces(recording)
    expected = np.concatenate([recording.positions[5, s.vertices] for s in surfaces])
    np.testing.assert_allclose(m.points, expected, atol=1e-8)
    assert sum(len(c.data) for c in m.cells) == sum(len(s.faces) for s in surfaces)


def test_cli_export_and_errors(recording: gel.Recording, tmp_path: Path) -> None:
    assert recording.path is not None
    r = subprocess.run(
        [sys.executable, "-m", "gelatina", "export", str(recording.path), "--to", "glb", "-o", str(tmp_path / "a.glb")],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 0 and "wrote" in r.stdout, r.stderr
    with pytest.raises(gel.GelatinaError, match="unknown export format 'fbx'"):
        export(recording, "fbx", tmp_path / "a.fbx")


@pytest.mark.parametrize("fmt", ["gif", "mp4"])
def test_video_has_the_frames_and_size_asked(recording: gel.Recording, tmp_path: Path, fmt: str) -> None:
    import imageio.v3 as iio

    (path,) = export(recording, fmt, tmp_path / f"rec.{fmt}", fps=15, size=(160, 120))
    frames = iio.imread(path)
    # 0.2 s at 15 fps: frames at 0, 1/15, 2/15, 3/15 s.
    assert frames.shape[0] == 4
    assert frames.shape[1:3] == (120, 160)
    # Not a blank canvas: the bodies' colours are there, and the picture changes as they move.
    assert frames[0].std() > 5
    assert np.abs(frames[-1].astype(float) - frames[0].astype(float)).mean() > 0.1


def test_plot_writes_a_png(recording: gel.Recording, tmp_path: Path) -> None:
    import imageio.v3 as iio

    assert recording.path is not None
    out = tmp_path / "audit.png"
    r = subprocess.run(
        [sys.executable, "-m", "gelatina", "plot", str(recording.path), "-o", str(out)], capture_output=True, text=True
    )
    assert r.returncode == 0, r.stderr
    image = iio.imread(out)
    assert image.shape[0] > 500 and image.shape[1] > 800 and image[..., :3].std() > 5


def test_export_and_plot_report_bad_files_in_one_sentence(tmp_path: Path) -> None:
    foreign = tmp_path / "foreign.h5"
    foreign.write_bytes(b"\x89HDF\r\n\x1a\n" + b"\0" * 40)
    text = tmp_path / "notes.h5"
    text.write_text("hello")
    cases = [
        (
            ["export", str(tmp_path / "missing.h5"), "--to", "obj", "-o", str(tmp_path / "a.obj")],
            "no such recording file",
        ),
        (["export", str(text), "--to", "usd", "-o", str(tmp_path / "a.usda")], "not an HDF5 file"),
        (["plot", str(foreign), "-o", str(tmp_path / "a.png")], "truncated or damaged"),
    ]
    for args, message in cases:
        r = subprocess.run([sys.executable, "-m", "gelatina", *args], capture_output=True, text=True)
        assert r.returncode == 2, (args, r.stderr)
        assert "Traceback" not in r.stderr and message in r.stderr, r.stderr
        assert len(r.stderr.strip().splitlines()) == 1
