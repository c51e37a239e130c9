"""Render surfaces carried by the tets: embedding exactness, rigid motion, the recording's
render positions, and every exporter writing them (read back with its own library)."""

from __future__ import annotations

from pathlib import Path

import meshio
import numpy as np
import pytest
import trimesh

import gelatina as gel
from gelatina.export import export
from gelatina.export.surfaces import body_surfaces
from gelatina.scene_geometry import RenderSurfaces
from gelatina.transforms import rotation_matrix

#: Rigid motion reproduced to this (the weights sum to one; rounding of a few products of
#: coordinates of order 1).
RIGID_TOLERANCE = 1e-12


def detailed_sphere(radius: float = 0.1) -> trimesh.Trimesh:
    return trimesh.creation.icosphere(subdivisions=3, radius=radius)


def test_a_render_vertex_at_a_tet_vertex_follows_it_exactly() -> None:
    mesh = gel.mesh.box(size=(1, 1, 1), cells=(2, 2, 2))
    picks = [0, 5, 13, 26]
    render = gel.mesh.embed(mesh, (mesh.vertices[picks], np.array([[0, 1, 2], [1, 2, 3]])))
    rng = np.random.default_rng(3)
    moved = mesh.vertices + rng.normal(scale=0.1, size=mesh.vertices.shape)
    np.testing.assert_array_equal(render.positions(moved), moved[picks])


def test_points_inside_and_just_outside_take_barycentric_weights() -> None:
    mesh = gel.mesh.box(size=(1, 1, 1), cells=(3, 3, 3))
    rng = np.random.default_rng(4)
    inside = rng.uniform(-0.49, 0.49, size=(200, 3))
    outside = np.array([[0.5005, 0.1, 0.2], [-0.2, -0.5004, 0.3]])
    e = gel.mesh.embed(mesh, (np.vstack([inside, outside]), np.zeros((0, 3), np.int64)))
    np.testing.assert_allclose(e.weights.sum(axis=1), 1.0, atol=1e-15)
    assert np.all(e.weights[:200] >= -1e-9)
    assert e.outside == 2 and 0 < e.max_outside_distance < 2e-3
    # At rest the weights reproduce the points; under any affine map they follow it exactly.
    np.testing.assert_allclose(e.positions(mesh.vertices), np.vstack([inside, outside]), atol=1e-14)
    a = np.array([[1.2, 0.1, 0.0], [0.0, 0.9, 0.2], [0.1, 0.0, 1.1]])
    np.testing.assert_allclose(e.positions(mesh.vertices @ a.T), np.vstack([inside, outside]) @ a.T, atol=1e-14)


def test_under_a_rigid_motion_the_render_surface_moves_rigidly() -> None:
    s = detailed_sphere()
    mesh = gel.mesh.tetrahedralize(s.vertices, s.faces, edge_length=0.05)
    scene = gel.Scene()
    body = scene.add_body(mesh, gel.Material(young=1e5, poisson=0.3))
    assert body.render is not None and body.render.vertex_count == len(s.vertices)
    assert body.render.outside > 0  # fTetWild's boundary lies within ε of the surface, both sides
    np.testing.assert_allclose(body.render.positions(mesh.vertices), s.vertices, atol=RIGID_TOLERANCE)
    # Rigid motions of the tets, frame by frame, through the recording's sparse map as well.
    layout = RenderSurfaces.of_scene(scene)
    frames = []
    expected = []
    for k, angles in enumerate([(0, 0, 0), (10, 20, 30), (-45, 80, 170), (90, 0, 90)]):
        rot = rotation_matrix(angles)
        t = np.array([0.3 * k, -0.2, 1.0 - k])
        frames.append(mesh.vertices @ rot.T + t)
        expected.append(s.vertices @ rot.T + t)
        np.testing.assert_allclose(body.render.positions(frames[-1]), expected[-1], atol=RIGID_TOLERANCE)
    np.testing.assert_allclose(layout.positions(np.stack(frames)), np.stack(expected), atol=RIGID_TOLERANCE)


@pytest.fixture(scope="module")
def embedded_recording(tmp_path_factory: pytest.TempPathFactory) -> gel.Recording:
    """A tetrahedralized ball (its surface as render surface) and a plain box falling onto a floor."""
    s = detailed_sphere()
    ball = gel.mesh.tetrahedralize(s.vertices, s.faces, edge_length=0.05)
    scene = gel.Scene()
    scene.add_plane((0, 0, 0), (0, 0, 1))
    rubber = gel.Material("neo-hookean", young=1e5, poisson=0.3, shear_viscosity=10.0)
    scene.add_body(ball, rubber, name="ball", position=(0, 0, 0.15))
    scene.add_body(gel.mesh.box(size=(0.1, 0.1, 0.1)), rubber, name="box", position=(0.4, 0, 0.1))
    out = tmp_path_factory.mktemp("render") / "rec.h5"
    scene.simulate(duration=0.2, fps=30, output=out, store_energy_density=True)
    return gel.load(out)


def test_the_recording_stores_the_weights_once(embedded_recording: gel.Recording) -> None:
    rec = embedded_recording
    assert rec.render.embedded.tolist() == [True, False]
    ball, box = body_surfaces(rec)
    assert ball.embedded and ball.positions.shape[1] == 642 and len(ball.faces) == 1280
    # The box has no render surface of its own: its simulation surface stands in.
    assert not box.embedded and box.vertices is not None
    np.testing.assert_array_equal(box.positions, rec.positions[:, box.vertices])
    sim_ball, _ = body_surfaces(rec, "simulation")
    assert not sim_ball.embedded and sim_ball.vertices is not None
    np.testing.assert_array_equal(sim_ball.positions, rec.positions[:, sim_ball.vertices])
    assert rec.render_positions.shape == (rec.frame_count, 642 + len(box.vertices), 3)
    with pytest.raises(gel.GelatinaError, match="surface = 'fine' is invalid"):
        body_surfaces(rec, "fine")


def test_exports_carry_the_render_surface(embedded_recording: gel.Recording, tmp_path: Path) -> None:
    from pxr import Usd, UsdGeom

    rec = embedded_recording
    ball = body_surfaces(rec)[0]
    k = rec.frame_count - 1
    # USD, read with usd-core.
    export(rec, "usd", tmp_path / "r.usda")
    stage = Usd.Stage.Open(str(tmp_path / "r.usda"))
    mesh = UsdGeom.Mesh(stage.GetPrimAtPath("/World/ball"))
    np.testing.assert_allclose(np.array(mesh.GetPointsAttr().Get(k)), ball.positions[k], atol=1e-6)
    assert len(mesh.GetFaceVertexIndicesAttr().Get()) == 3 * 1280
    # glTF, read with pygltflib.
    import pygltflib

    export(rec, "glb", tmp_path / "r.glb")
    g = pygltflib.GLTF2().load(str(tmp_path / "r.glb"))
    assert g.accessors[g.meshes[0].primitives[0].attributes.POSITION].count == 642
    # OBJ and VTK, read with meshio.
    files = export(rec, "obj", tmp_path / "r.obj")
    m = meshio.read(files[k])
    np.testing.assert_allclose(m.points[:642], ball.positions[k], atol=1e-8)
    files = export(rec, "vtk", tmp_path / "r.pvd")
    shell = meshio.read(files[2 + 2 * k])
    np.testing.assert_allclose(shell.points[:642], ball.positions[k])
    # The simulation surface on request.
    files = export(rec, "obj", tmp_path / "s.obj", surface="simulation")
    sim = body_surfaces(rec, "simulation")[0]
    np.testing.assert_allclose(meshio.read(files[k]).points[: sim.positions.shape[1]], sim.positions[k], atol=1e-8)
    # Video: renders (frames of the render surface), not blank.
    import imageio.v3 as iio

    (video,) = export(rec, "gif", tmp_path / "r.gif", size=(120, 90))
    assert iio.imread(video)[0].std() > 5


def test_a_render_surface_from_a_file_and_the_default_off(tmp_path: Path) -> None:
    s = detailed_sphere(0.04)
    path = tmp_path / "detail.obj"
    s.export(path)
    box = gel.mesh.box(size=(0.1, 0.1, 0.1), cells=(2, 2, 2))
    scene = gel.Scene()
    m = gel.Material(young=1e5, poisson=0.3)
    body = scene.add_body(box, m, render_surface=path)
    assert body.render is not None and body.render.vertex_count == len(s.vertices)
    ball = gel.mesh.tetrahedralize(s.vertices, s.faces, edge_length=0.03)
    assert scene.add_body(ball, m, name="plain", position=(1, 0, 0), render_surface=False).render is None
    with pytest.raises(gel.GelatinaError, match="render_surface=True needs a mesh tetrahedralized from a surface"):
        scene.add_body(box, m, name="bad", render_surface=True)
    with pytest.raises(gel.GelatinaError, match=r"no such mesh file"):
        scene.add_body(box, m, name="bad", render_surface=tmp_path / "missing.obj")
