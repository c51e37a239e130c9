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
        assert colours.shape == (len(s.positions[6]), 3) and colours.min() >= 0 and colours.max() <= 1


def test_usd_tet_meshes_round_trip_and_read_as_blender_and_houdini_do(recording: gel.Recording, tmp_path: Path) -> None:
    from pxr import Usd, UsdGeom

    path = tmp_path / "rec.usdc"
    export(recording, "usd", path)
    stage = Usd.Stage.Open(str(path))
    # What the recipes in docs/export.md rely on: Z up in metres, one time code per frame, the
    # surfaces as Mesh prims with time-sampled points (Blender's USD import turns them into a
    # Mesh Sequence Cache), the volumes as TetMesh prims with their boundary faces (Houdini's
    # LOP import makes tetrahedron primitives), velocities for motion blur.
    assert UsdGeom.GetStageMetersPerUnit(stage) == 1.0 and stage.GetEndTimeCode() == recording.frame_count - 1
    kinds = {str(p.GetPath()): p.GetTypeName() for p in stage.Traverse()}
    assert kinds == {
        "/World": "Xform",
        "/World/torus": "Mesh",
        "/World/torus_volume": "TetMesh",
        "/World/block_2": "Mesh",
        "/World/block_2_volume": "TetMesh",
    }
    for b in recording.bodies:
        tet = UsdGeom.TetMesh(stage.GetPrimAtPath(f"/World/{b.name.replace(' ', '_')}_volume"))
        faces = np.array(tet.GetSurfaceFaceVertexIndicesAttr().Get())
        # usd-core's own boundary extraction agrees with the faces written.
        computed = np.array(UsdGeom.TetMesh.ComputeSurfaceFaces(tet, Usd.TimeCode(0)))
        assert sorted(map(tuple, np.sort(faces, axis=1))) == sorted(map(tuple, np.sort(computed, axis=1)))
        assert tet.GetVelocitiesAttr().GetNumTimeSamples() == recording.frame_count
        span = slice(b.vertex_start, b.vertex_start + b.vertex_count)
        # Velocities: the recording's own (stored by default).
        k = 3
        assert recording.velocities is not None
        np.testing.assert_allclose(np.array(tet.GetVelocitiesAttr().Get(k)), recording.velocities[k, span], atol=1e-6)
        energy = UsdGeom.PrimvarsAPI(tet.GetPrim()).GetPrimvar("strainEnergyDensity")
        assert energy.GetInterpolation() == UsdGeom.Tokens.uniform and len(energy.Get(k)) == b.tet_count
    # The round trip: TetMesh prims read back as the recording's meshes (float32 points).
    meshes = gel.mesh.read_usd_tet_meshes(path)
    for b in recording.bodies:
        m = meshes[f"/World/{b.name.replace(' ', '_')}_volume"]
        np.testing.assert_allclose(
            m.vertices, recording.rest_positions[b.vertex_start : b.vertex_start + b.vertex_count], atol=1e-6
        )
        np.testing.assert_array_equal(m.tets, recording.tets[b.tet_start : b.tet_start + b.tet_count] - b.vertex_start)
    one = gel.mesh.load(path, prim="/World/torus_volume")
    assert (one.vertex_count, one.tet_count) == (180, 480)
    with pytest.raises(gel.GelatinaError, match="holds 2 TetMesh prims"):
        gel.mesh.load(path)
    with pytest.raises(gel.GelatinaError, match="no TetMesh prim at /World/x"):
        gel.mesh.load(path, prim="/World/x")
    # As a body: from a scene file.
    scene_file = tmp_path / "again.toml"
    scene_file.write_text(
        '[materials.m]\nyoung = 1e5\npoisson = 0.3\n[[bodies]]\nmaterial = "m"\n'
        f'mesh = {{ file = "{path.name}", prim = "/World/block_2_volume" }}\n'
    )
    assert gel.Scene.from_toml(scene_file).bodies[0].mesh.tet_count == 48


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


def test_usd_velocities_are_differenced_when_not_stored(tmp_path: Path) -> None:
    from pxr import Usd, UsdGeom

    scene = gel.Scene()
    scene.add_body(gel.mesh.box(size=(0.2, 0.2, 0.2)), gel.Material(young=1e5, poisson=0.3), name="box")
    rec = scene.simulate(duration=0.2, fps=30, store_velocities=False)
    assert rec.velocities is None
    export(rec, "usd", tmp_path / "fall.usda", volumes=False)
    stage = Usd.Stage.Open(str(tmp_path / "fall.usda"))
    assert not stage.GetPrimAtPath("/World/box_volume")
    mesh = UsdGeom.Mesh(stage.GetPrimAtPath("/World/box"))
    (s,) = body_surfaces(rec)
    # Free fall: central differences of a parabola are exact at the interior frames.
    for k in (1, 3, 5):
        expected = (s.positions[k + 1] - s.positions[k - 1]) * rec.fps / 2
        np.testing.assert_allclose(np.array(mesh.GetVelocitiesAttr().Get(k)), expected, atol=1e-5)
        np.testing.assert_allclose(expected[:, 2], -9.81 * rec.times[k], rtol=1e-4)


def test_xdmf_reads_the_recording_in_place_as_paraview_does(tmp_path: Path) -> None:
    """ParaView's and VisIt's XDMF reader (VTK's vtkXdmfReader) opens the .xdmf: every frame's
    positions and velocities are the recording's to the bit (read through hyperslabs of its own
    datasets), the strain energy density its float32 values, the contact forces its sparse
    forces summed per vertex."""
    xdmf_io = pytest.importorskip("vtkmodules.vtkIOXdmf2", reason="VTK (a dev dependency) reads XDMF as ParaView")
    from vtkmodules.util.numpy_support import vtk_to_numpy
    from vtkmodules.vtkCommonExecutionModel import vtkStreamingDemandDrivenPipeline

    scene = gel.Scene.from_toml(Path(__file__).resolve().parent.parent / "examples" / "drop.toml")
    rec = scene.simulate(duration=0.6, output=tmp_path / "drop.h5", integrator="rkf45")
    assert any(rec.contact_forces(k)[0].size for k in range(rec.frame_count)), "the drop should touch the floor"
    files = export(gel.load(tmp_path / "drop.h5"), "xdmf", tmp_path / "paraview" / "drop.xdmf")
    assert [f.name for f in files] == ["drop.xdmf", "drop.xdmf.h5"]
    reader = xdmf_io.vtkXdmfReader()
    reader.SetFileName(str(files[0]))
    reader.UpdateInformation()
    times = reader.GetOutputInformation(0).Get(vtkStreamingDemandDrivenPipeline.TIME_STEPS())
    np.testing.assert_array_equal(times, rec.times)
    for k in range(rec.frame_count):
        reader.UpdateTimeStep(times[k])
        grid = reader.GetOutputDataObject(0)
        assert grid.GetNumberOfCells() == rec.tets.shape[0]
        assert np.array_equal(vtk_to_numpy(grid.GetPoints().GetData()), rec.positions[k])
        assert np.array_equal(vtk_to_numpy(grid.GetPointData().GetArray("velocity")), rec.velocities[k])
        assert np.array_equal(vtk_to_numpy(grid.GetCellData().GetArray("strain_energy_density")), rec.energy_density[k])
        vertices, forces = rec.contact_forces(k)
        dense = np.zeros_like(rec.positions[k])
        np.add.at(dense, vertices, forces)
        np.testing.assert_array_equal(
            vtk_to_numpy(grid.GetPointData().GetArray("contact_force")), dense.astype(np.float32)
        )
        assert np.array_equal(vtk_to_numpy(grid.GetCellData().GetArray("material")), rec.tet_material)
