"""Bodies from surfaces: tetrahedralization (fTetWild, TetGen), the surface check and repair,
mesh quality, the tetrahedralization cache, `gelatina mesh` and `gelatina info` on meshes."""

from __future__ import annotations

import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
import trimesh

import gelatina as gel
from conftest import shared_data
from gelatina.mesh.quality import SLIVER_DIHEDRAL_DEGREES, tet_shape, wave_speed

#: The regular tet's dihedral angle, arccos(1/3) [degrees].
REGULAR_DIHEDRAL = float(np.degrees(np.arccos(1.0 / 3.0)))


def sphere(subdivisions: int = 2, radius: float = 0.1) -> trimesh.Trimesh:
    return trimesh.creation.icosphere(subdivisions=subdivisions, radius=radius)


def surface_distance(points: np.ndarray, target: trimesh.Trimesh, candidates: int = 32) -> np.ndarray:
    """Distance of each point to the target surface, over the triangles whose centroids are among
    the `candidates` nearest (an upper bound of the true distance, exact when the nearest
    triangle is among them)."""
    from scipy.spatial import cKDTree

    tri = target.triangles
    _, near = cKDTree(tri.mean(axis=1)).query(points, k=min(candidates, len(tri)))
    closest = trimesh.triangles.closest_point(tri[near.ravel()], np.repeat(points, near.shape[1], axis=0))
    d = np.linalg.norm(closest - np.repeat(points, near.shape[1], axis=0), axis=1).reshape(near.shape)
    return np.asarray(d.min(axis=1))


def boundary_samples(mesh: gel.mesh.TetMesh) -> np.ndarray:
    """Points on the tet mesh's boundary: its vertices, face centroids and edge midpoints."""
    f = mesh.surface.faces
    x = mesh.vertices
    mids = [(x[f[:, a]] + x[f[:, b]]) / 2 for a, b in ((0, 1), (1, 2), (2, 0))]
    return np.concatenate([x[np.unique(f)], x[f].mean(axis=1), *mids])


@pytest.fixture(scope="module")
def bunny_surface() -> trimesh.Trimesh:
    return trimesh.load(shared_data("meshes", "bunny-surface.ply"), process=False)


#: The bunny's envelope (fraction of its 1.36 m diagonal): twice fTetWild's default keeps the
#: meshes near 10k tets.
BUNNY_EPSILON = 2e-3


@pytest.fixture(scope="module", params=[0.1, 0.05], ids=["edge 0.1 m", "edge 0.05 m"])
def bunny_tets(request: pytest.FixtureRequest, bunny_surface: trimesh.Trimesh) -> tuple[float, gel.mesh.TetMesh]:
    edge = float(request.param)
    return edge, gel.mesh.tetrahedralize(
        bunny_surface.vertices, bunny_surface.faces, edge_length=edge, epsilon=BUNNY_EPSILON
    )


def test_the_bunny_tetrahedralizes_to_its_volume_within_the_envelope(
    bunny_tets: tuple[float, gel.mesh.TetMesh], bunny_surface: trimesh.Trimesh
) -> None:
    edge, mesh = bunny_tets
    assert bunny_surface.is_watertight
    volume = float(bunny_surface.volume)
    print(f"edge {edge}: {mesh.tet_count} tets, volume {mesh.volume:.6g} vs enclosed {volume:.6g}")
    assert np.all(mesh.tet_volumes > 0)
    assert mesh.volume == pytest.approx(volume, rel=0.01)
    # fTetWild keeps the output's boundary within ε (a fraction of the bounding-box diagonal) of the input.
    diagonal = float(np.linalg.norm(np.ptp(bunny_surface.vertices, axis=0)))
    out_to_in = surface_distance(boundary_samples(mesh), bunny_surface).max()
    boundary = trimesh.Trimesh(mesh.vertices, mesh.surface.faces, process=False)
    in_to_out = surface_distance(bunny_surface.vertices, boundary).max()
    envelope = BUNNY_EPSILON * diagonal
    print(f"Hausdorff: output → input {out_to_in:.3g} m, input → output {in_to_out:.3g} m, ε {envelope:.3g} m")
    assert out_to_in <= envelope
    # The render surface (the input) is carried by the tets.
    assert mesh.source_surface is not None and len(mesh.source_surface.faces) == len(bunny_surface.faces)


def test_a_tetrahedralized_bunny_drops_onto_a_floor_and_settles(bunny_surface: trimesh.Trimesh) -> None:
    # A coarse mesh (large envelope) keeps the run short; the scan's up is +y, turned to +z.
    mesh = gel.mesh.tetrahedralize(bunny_surface.vertices, bunny_surface.faces, edge_length=0.12, epsilon=1e-2)
    mesh = mesh.rotated((90, 0, 0))
    scene = gel.Scene()
    scene.add_plane((0, 0, 0), (0, 0, 1), friction=0.5)
    rubber = gel.Material("neo-hookean", young=1e6, poisson=0.3, shear_viscosity=100.0)
    scene.add_body(mesh, rubber, position=(0, 0, 0.05 - float(mesh.vertices[:, 2].min())))
    rec = scene.simulate(duration=1.5, fps=30, fixed_step=1 / 60)
    print(f"{mesh.tet_count} tets: {rec.stats['steps']} steps, {rec.stats['wall_time']:.2f} s")
    assert rec.attrs["integrator"] == "implicit-euler"
    assert rec.positions[:, :, 2].min() > 0, "went through the floor"
    # It lands at about 1 m/s and comes to rest: the last frames move by under 1 cm/s.
    speed = np.abs(np.diff(rec.positions[-3:], axis=0)).max() * rec.fps
    assert speed < 0.01, f"still moving at {speed:.3g} m/s"
    assert rec.render_positions.shape[1] == len(bunny_surface.vertices)


def test_tetgen_is_the_opt_in_backend() -> None:
    s = sphere()
    mesh = gel.mesh.tetrahedralize(s.vertices, s.faces, backend="tetgen", edge_length=0.03)
    assert np.all(mesh.tet_volumes > 0)
    # TetGen conforms to the input: the volume is the polyhedron's.
    assert mesh.volume == pytest.approx(s.volume, rel=1e-9)
    with pytest.raises(gel.GelatinaError, match="epsilon is fTetWild's envelope"):
        gel.mesh.tetrahedralize(s.vertices, s.faces, backend="tetgen", epsilon=1e-3)


def test_max_volume_bounds_the_tets() -> None:
    s = sphere()
    bound = 2e-6
    mesh = gel.mesh.tetrahedralize(s.vertices, s.faces, backend="tetgen", max_volume=bound)
    volumes = mesh.tet_volumes
    over = np.count_nonzero(volumes > bound)
    print(f"{mesh.tet_count} tets, {over} above the bound, the largest {volumes.max() / bound:.3f}× it")
    # TetGen refines until every tet is within the bound, then its mesh improvement moves
    # vertices, which can enlarge a few tets again (documented): all but 1 % keep it.
    assert over <= 0.01 * mesh.tet_count
    assert mesh.volume == pytest.approx(s.volume, rel=1e-9)
    # fTetWild takes it as the regular tet's edge: a target size, not a bound.
    coarse = gel.mesh.tetrahedralize(s.vertices, s.faces, max_volume=8 * bound)
    fine = gel.mesh.tetrahedralize(s.vertices, s.faces, max_volume=bound)
    # (The surface's own detail and the envelope limit how coarse it can go.)
    assert fine.tet_count > coarse.tet_count and fine.tet_volumes.mean() < coarse.tet_volumes.mean()


# Broken inputs: each gives the named error or the reported repair.


def test_a_hole_is_refused_naming_its_rim() -> None:
    s = sphere()
    with pytest.raises(gel.mesh.SurfaceError, match=r"not closed: 3 edges border only one face.*rim has vertices"):
        gel.mesh.tetrahedralize(s.vertices, s.faces[1:])


def test_flipped_faces_are_repaired_and_reported() -> None:
    s = sphere()
    faces = s.faces.copy()
    faces[:7] = faces[:7, ::-1]
    with pytest.warns(gel.mesh.SurfaceWarning, match="reversed the winding of 7 faces"):
        mesh = gel.mesh.tetrahedralize(s.vertices, faces, edge_length=0.05)
    assert mesh.surface_report is not None
    assert mesh.surface_report.flipped_faces == 7
    assert "reversed the winding of 7 faces" in str(mesh.surface_report)
    assert mesh.volume == pytest.approx(s.volume, rel=0.01)


def test_an_inside_out_surface_is_turned_outward() -> None:
    s = sphere()
    mesh = gel.mesh.tetrahedralize(s.vertices, s.faces[:, ::-1], edge_length=0.05)
    assert mesh.surface_report is not None and mesh.surface_report.turned_outward == 1
    assert mesh.volume == pytest.approx(s.volume, rel=0.01)


def test_two_components_are_reported_and_kept() -> None:
    a, b = sphere(), sphere()
    b.apply_translation((0.5, 0, 0))
    both = trimesh.util.concatenate([a, b])
    mesh = gel.mesh.tetrahedralize(both.vertices, both.faces, edge_length=0.05)
    assert mesh.surface_report is not None and mesh.surface_report.components == 2
    assert "2 separate components" in str(mesh.surface_report)
    assert mesh.volume == pytest.approx(2 * a.volume, rel=0.01)


def test_a_non_manifold_edge_is_refused_naming_it() -> None:
    s = sphere()
    a, b = s.faces[0, 0], s.faces[0, 1]
    fin = np.vstack([s.vertices, [[0.5, 0.5, 0.5]]])
    faces = np.vstack([s.faces, [[a, b, len(s.vertices)]]])
    with pytest.raises(gel.mesh.SurfaceError, match=rf"non-manifold.*between vertices {min(a, b)} and {max(a, b)}"):
        gel.mesh.tetrahedralize(fin, faces)


def test_duplicate_vertices_and_degenerate_faces_are_repaired() -> None:
    s = sphere()
    # STL-style: every face with its own three vertices, plus a zero-area face.
    v = s.vertices[s.faces].reshape(-1, 3)
    f = np.arange(len(v)).reshape(-1, 3)
    f = np.vstack([f, [[0, 0, 1]]])
    surface, report = gel.mesh.repair_surface(v, f)
    assert report.merged_vertices == len(v) - len(s.vertices)
    assert report.degenerate_faces == [len(f) - 1]
    assert len(surface.vertices) == len(s.vertices) and len(surface.faces) == len(s.faces)


def test_self_intersections_are_reported_and_refused_by_tetgen() -> None:
    a, b = sphere(), sphere()
    b.apply_translation((0.1, 0, 0))
    both = trimesh.util.concatenate([a, b])
    _, report = gel.mesh.repair_surface(both.vertices, both.faces)
    assert report.self_intersections and "pairs of faces intersect" in str(report)
    with pytest.raises(gel.mesh.SurfaceError, match=r"intersects itself.*fTetWild"):
        gel.mesh.tetrahedralize(both.vertices, both.faces, backend="tetgen")
    # fTetWild meshes the union.
    mesh = gel.mesh.tetrahedralize(both.vertices, both.faces, edge_length=0.05)
    assert a.volume < mesh.volume < 2 * a.volume


def test_an_empty_file_and_a_point_cloud_are_refused(tmp_path: Path) -> None:
    empty = tmp_path / "empty.obj"
    empty.write_text("")
    with pytest.raises(gel.GelatinaError, match=r"empty\.obj: the file is empty"):
        gel.mesh.load(empty, tetrahedralize=True)
    cloud = tmp_path / "cloud.ply"
    points = np.random.default_rng(1).random((20, 3))
    cloud.write_text(
        "ply\nformat ascii 1.0\nelement vertex 20\nproperty float x\nproperty float y\nproperty float z\nend_header\n"
        + "".join(f"{x} {y} {z}\n" for x, y, z in points)
    )
    with pytest.raises(gel.GelatinaError, match=r"cloud\.ply: holds no tetrahedra and no surface triangles.*20 points"):
        gel.mesh.load(cloud)
    with pytest.raises(gel.GelatinaError, match=r"no faces.*point cloud"):
        gel.mesh.load(cloud, tetrahedralize=True)


def test_bad_options_are_refused() -> None:
    s = sphere()
    with pytest.raises(gel.GelatinaError, match="edge_length or max_volume, not both"):
        gel.mesh.tetrahedralize(s.vertices, s.faces, edge_length=0.1, max_volume=1e-3)
    with pytest.raises(gel.GelatinaError, match="edge_length = -1 is invalid"):
        gel.mesh.tetrahedralize(s.vertices, s.faces, edge_length=-1)
    with pytest.raises(gel.GelatinaError, match="backend = 'cgal' is invalid"):
        gel.mesh.tetrahedralize(s.vertices, s.faces, backend="cgal")
    with pytest.raises(gel.GelatinaError, match="face 0 uses vertex"):
        gel.mesh.tetrahedralize(s.vertices, s.faces + 10_000)


# Quality.


def test_quality_of_the_regular_tet_and_a_sliver() -> None:
    regular = np.array([[1, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1]], dtype=float)
    shape = tet_shape(regular, np.array([[0, 1, 2, 3]]))
    np.testing.assert_allclose(shape["dihedral"], REGULAR_DIHEDRAL, atol=1e-12)
    np.testing.assert_allclose(shape["radius_ratio"], 1.0, atol=1e-12)
    # Altitude of the regular tet with edge a: a √(2/3).
    np.testing.assert_allclose(shape["altitude"], np.sqrt(8) * np.sqrt(2 / 3), rtol=1e-12)
    # A sliver: four nearly coplanar vertices (a square pushed 1 % out of plane).
    sliver = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0.0], [1, 1, 0.01]])
    q = gel.mesh.quality(gel.mesh.TetMesh(sliver, [[0, 1, 2, 3]]))
    assert q.min_dihedral < SLIVER_DIHEDRAL_DEGREES and q.slivers == 1
    assert "sliver" in str(q)
    material = gel.Material(young=1e6, poisson=0.25, density=2000.0)
    q = gel.mesh.quality(gel.mesh.box(size=(1, 1, 1), cells=(4, 4, 4)), material)
    assert q.explicit_step == pytest.approx(q.min_altitude / wave_speed(material))
    # P-wave speed √((λ + 2μ)/ρ): λ = μ = 4e5 Pa for E = 1 MPa, ν = 0.25.
    assert wave_speed(material) == pytest.approx(np.sqrt(1.2e6 / 2000.0))
    assert q.tets == 4**3 * 6 and int(q.dihedral_histogram.sum()) == 6 * q.tets


def test_tetrahedralized_quality_keeps_a_reasonable_step() -> None:
    s = sphere(3)
    q = gel.mesh.quality(gel.mesh.tetrahedralize(s.vertices, s.faces, edge_length=0.03))
    print(q)
    # fTetWild's optimization keeps slivers out: the smallest altitude stays a fair fraction of the
    # mean edge, so the explicit step is not set by a few bad tets.
    assert q.slivers == 0 and q.min_dihedral > 10
    assert q.min_altitude > 0.1 * q.mean_edge


# Files, the scene file's cache and the command line.


def test_the_scene_file_tetrahedralizes_once_and_caches(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    s = sphere()
    s.export(tmp_path / "ball.stl")
    scene_file = tmp_path / "ball.toml"
    scene_file.write_text(
        '[materials.rubber]\nyoung = 1e5\npoisson = 0.3\n\n[[bodies]]\nmaterial = "rubber"\n'
        'mesh = { file = "ball.stl", tetrahedralize = { edge_length = 0.05 } }\n'
    )
    first = gel.Scene.from_toml(scene_file)
    cached = list((tmp_path / ".gelatina-cache").glob("ball-*.npz"))
    assert len(cached) == 1
    # The rerun reads the cache: tetrahedralizing again would fail here.
    import gelatina.mesh.reading as loading

    def refuse(*args: object, **kwargs: object) -> None:
        raise AssertionError("tetrahedralized again")

    monkeypatch.setattr(loading, "tetrahedralize", refuse)
    again = gel.Scene.from_toml(scene_file)
    np.testing.assert_array_equal(first.bodies[0].mesh.vertices, again.bodies[0].mesh.vertices)
    np.testing.assert_array_equal(first.bodies[0].mesh.tets, again.bodies[0].mesh.tets)
    assert again.bodies[0].render is not None and again.bodies[0].render.vertex_count == len(s.vertices)
    # Other options, another entry (and here a refusal, as tetrahedralizing is disabled).
    scene_file.write_text(scene_file.read_text().replace("0.05", "0.04"))
    with pytest.raises(AssertionError, match="tetrahedralized again"):
        gel.Scene.from_toml(scene_file)


def test_a_surface_file_without_tetrahedralize_says_how(tmp_path: Path) -> None:
    sphere().export(tmp_path / "ball.obj")
    scene_file = tmp_path / "ball.toml"
    scene_file.write_text(
        '[materials.m]\nyoung = 1e5\npoisson = 0.3\n\n[[bodies]]\nmaterial = "m"\nmesh = { file = "ball.obj" }\n'
    )
    with pytest.raises(gel.SceneError, match=r"ball\.toml:7: .*is a surface mesh.*tetrahedralize = \{ edge_length"):
        gel.Scene.from_toml(scene_file)
    scene_file.write_text(scene_file.read_text().replace('"ball.obj" }', '"ball.obj", tetrahedralize = { size = 1 } }'))
    with pytest.raises(gel.SceneError, match="unknown key 'size'"):
        gel.Scene.from_toml(scene_file)


def run_cli(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "gelatina", *args], capture_output=True, text=True)


def test_gelatina_mesh_writes_a_tet_mesh_and_reports(tmp_path: Path) -> None:
    s = sphere()
    s.export(tmp_path / "ball.ply")
    out = tmp_path / "ball.msh"
    r = run_cli("mesh", str(tmp_path / "ball.ply"), "-o", str(out), "--edge-length", "0.05", "--report")
    assert r.returncode == 0, r.stderr
    assert "wrote" in r.stdout and "dihedral angles: min" in r.stdout and "explicit step of about" in r.stdout
    mesh = gel.mesh.load(out)
    assert mesh.volume == pytest.approx(s.volume, rel=0.01)
    r = run_cli("info", str(out))
    assert r.returncode == 0 and "radius ratio" in r.stdout and "smallest altitude" in r.stdout, r.stderr
    r = run_cli("info", str(tmp_path / "ball.ply"))
    assert r.returncode == 0 and "triangle surface" in r.stdout and "gelatina mesh" in r.stdout, r.stderr
    broken = tmp_path / "open.obj"
    trimesh.Trimesh(s.vertices, s.faces[1:], process=False).export(broken)
    r = run_cli("mesh", str(broken), "-o", str(tmp_path / "open.msh"))
    assert r.returncode == 2 and "not closed" in r.stderr and "Traceback" not in r.stderr


def test_gmsh_physical_groups_name_regions(tmp_path: Path) -> None:
    import meshio

    box = gel.mesh.box(size=(1, 0.2, 0.2), cells=(4, 1, 1))
    left = box.vertices[box.tets].mean(axis=1)[:, 0] < 0
    tags = np.where(left, 1, 2)
    path = tmp_path / "bar.msh"
    mesh = meshio.Mesh(
        box.vertices, [("tetra", box.tets)], cell_data={"gmsh:physical": [tags], "gmsh:geometrical": [tags]}
    )
    mesh.field_data = {"soft": np.array([1, 3]), "hard": np.array([2, 3])}
    meshio.write(path, mesh, file_format="gmsh22", binary=False)
    loaded = gel.mesh.load(path)
    assert loaded.tag_names == {1: "soft", 2: "hard"}
    np.testing.assert_array_equal(loaded.cell_data["gmsh:physical"], tags)
    scene = gel.Scene()
    soft, hard = gel.Material(young=1e5, poisson=0.3), gel.Material(young=1e6, poisson=0.3)
    body = scene.add_body(loaded, {"hard": hard, "soft": soft}, regions="gmsh:physical")
    assert body.tet_material.tolist() == np.where(left, 1, 0).tolist()
    with pytest.raises(
        gel.GelatinaError, match="tet 0 is in region 'soft', which has no material; materials are 'hard'"
    ):
        gel.Scene().add_body(loaded, {"hard": hard}, regions="gmsh:physical")
    with pytest.raises(gel.GelatinaError, match="no cell tag 'zones'; its cell tags are 'gmsh:physical'"):
        gel.Scene().add_body(loaded, {"hard": hard, "soft": soft}, regions="zones")


def test_the_pebble_example_falls_from_its_surface_file_and_stays_above_the_floor(
    example_run: Callable[[str], gel.Recording],
) -> None:
    rec = example_run("pebble.toml")
    assert rec.material_names == ["hard", "soft"] and set(np.unique(rec.tet_material)) == {0, 1}
    assert rec.render.embedded.tolist() == [True] and rec.render_faces.shape == (1280, 3)
    # The tilted floor through the origin with normal (0.1, 0, 1): every tet vertex stays on its
    # free side (the barrier keeps a gap), and the pebble has come down onto it.
    normal = np.array([0.1, 0.0, 1.0]) / np.linalg.norm([0.1, 0.0, 1.0])
    height = rec.positions @ normal
    assert height.min() > 0
    assert height[-1].min() < 1e-3


@pytest.mark.parametrize("backend", ["ftetwild", "tetgen"])
def test_an_edge_length_that_would_make_too_many_tets_is_refused_before_meshing(backend: str) -> None:
    # A 0.1 m sphere at 0.1 mm edges would be about 3e10 tets (its volume over a regular tet's):
    # hours of meshing and terabytes.
    s = sphere()
    with pytest.raises(gel.GelatinaError, match=r"about 3\.\d+e\+10 tets, more than the 10,000,000 a mesh may have"):
        gel.mesh.tetrahedralize(s.vertices, s.faces, edge_length=1e-4, backend=backend)
    with pytest.raises(gel.GelatinaError, match=r"max_volume = 1e-15 m³ would fill"):
        gel.mesh.tetrahedralize(s.vertices, s.faces, max_volume=1e-15, backend=backend)
