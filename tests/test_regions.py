"""Materials per region: a bar of two materials in series stretches as the series stiffness says,
and the recording names each tet's material."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import gelatina as gel

#: The bar: length [m], square section side [m], cells along and across.
LENGTH, SIDE = 1.0, 0.1
CELLS = (20, 2, 2)
#: The two Young's moduli [Pa] and the pull [N]: a strain of 1e-4 in the softer half.
SOFT, HARD = 1e5, 4e5
FORCE = 1e-4 * SOFT * SIDE**2
#: With ν = 0, uniaxial stress is an exact solution of linear elasticity that linear tets
#: reproduce exactly (the displacement is piecewise linear along the bar); the neo-Hookean model
#: departs from it by the order of the strain, 1e-4.
STRAIN = FORCE / (SOFT * SIDE**2)


def consistent_end_loads(mesh: gel.mesh.TetMesh, x_end: float, total: float) -> dict[int, float]:
    """A uniform traction on the face x = x_end as nodal forces: each triangle gives a third of
    its share to each of its vertices."""
    faces = mesh.surface.faces
    x = mesh.vertices
    on_end = np.all(np.abs(x[faces][:, :, 0] - x_end) < 1e-12, axis=1)
    loads: dict[int, float] = {}
    area = 0.5 * np.linalg.norm(np.cross(x[faces[:, 1]] - x[faces[:, 0]], x[faces[:, 2]] - x[faces[:, 0]]), axis=1)
    total_area = area[on_end].sum()
    for f, a in zip(faces[on_end], area[on_end], strict=True):
        for v in f:
            loads[int(v)] = loads.get(int(v), 0.0) + total * a / total_area / 3
    return loads


def test_two_materials_in_series_stretch_as_the_series_stiffness(tmp_path: Path) -> None:
    mesh = gel.mesh.box(size=(LENGTH, SIDE, SIDE), cells=CELLS)
    scene = gel.Scene(gravity=(0, 0, 0))
    soft = gel.Material("neo-hookean", young=SOFT, poisson=0.0)
    hard = gel.Material("neo-hookean", young=HARD, poisson=0.0)
    # The left half (x < 0, by tet centroid) soft, the right half hard.
    body = scene.add_body(
        mesh, {"soft": soft, "hard": hard}, regions={"hard": gel.select.plane_side((0, 0, 0), (1, 0, 0))}
    )
    assert np.bincount(body.tet_material).tolist() == [mesh.tet_count // 2] * 2
    scene.pin(body, gel.select.box((-0.5, -1, -1), (-0.5, 1, 1)))
    for v, f in consistent_end_loads(mesh, 0.5, FORCE).items():
        scene.add_force(body, [v], (f, 0.0, 0.0))
    rec = scene.solve_static(output=tmp_path / "bar.h5", newton_tolerance=1e-12)
    end = np.flatnonzero(np.abs(mesh.vertices[:, 0] - 0.5) < 1e-12)
    stretch = float(rec.positions[0, end, 0].mean() - 0.5)
    area = SIDE**2
    series = FORCE * (LENGTH / 2) / (SOFT * area) + FORCE * (LENGTH / 2) / (HARD * area)
    print(f"stretch {stretch:.6e} m, series stiffness says {series:.6e} m ({stretch / series - 1:+.2e})")
    assert stretch == pytest.approx(series, rel=5 * STRAIN)
    # Each half strains by its own modulus: the middle moves by the soft half's stretch.
    middle = np.flatnonzero(np.abs(mesh.vertices[:, 0]) < 1e-12)
    soft_stretch = float(rec.positions[0, middle, 0].mean())
    assert soft_stretch == pytest.approx(FORCE * (LENGTH / 2) / (SOFT * area), rel=5 * STRAIN)
    # The recording names every tet's material; the strain energy per tet is density × volume.
    loaded = gel.load(tmp_path / "bar.h5")
    assert loaded.material_names == ["soft", "hard"]
    np.testing.assert_array_equal(loaded.tet_material, body.tet_material)


def test_region_errors_name_what_is_wrong() -> None:
    mesh = gel.mesh.box(cells=(2, 1, 1))
    m = gel.Material(young=1e5, poisson=0.3)
    scene = gel.Scene()
    with pytest.raises(gel.GelatinaError, match="2 materials need regions="):
        scene.add_body(mesh, {"a": m, "b": m})
    with pytest.raises(gel.GelatinaError, match=r"regions has shape \(3,\); give one per tet \(12,\)"):
        scene.add_body(mesh, {"a": m, "b": m}, regions=["a", "b", "a"])
    with pytest.raises(
        gel.GelatinaError, match="tet 0 is in region 'c', which has no material; materials are 'a', 'b'"
    ):
        scene.add_body(mesh, {"a": m, "b": m}, regions=["c"] * 12)
    with pytest.raises(gel.GelatinaError, match="regions need materials by name"):
        scene.add_body(mesh, m, regions=["a"] * 12)
    with pytest.raises(gel.GelatinaError, match=r"material 'b' is a str, not a gelatina\.Material"):
        scene.add_body(mesh, {"a": m, "b": "steel"}, regions=["a"] * 12)  # type: ignore[dict-item]


def test_the_scene_file_gives_materials_by_region(tmp_path: Path) -> None:
    scene_file = tmp_path / "bar.toml"
    scene_file.write_text(
        """
[materials.rubber]
young = 1e5
poisson = 0.3
[materials.steel]
young = 1e7
poisson = 0.3
[[bodies]]
name = "bar"
mesh = { primitive = "box", size = [1.0, 0.1, 0.1], cells = [4, 1, 1] }
material = { soft = "rubber", hard = "steel" }
regions = { hard = { box = { min = [0.0, -1.0, -1.0], max = [1.0, 1.0, 1.0] } } }
"""
    )
    scene = gel.Scene.from_toml(scene_file)
    b = scene.bodies[0]
    assert list(b.materials) == ["soft", "hard"] and np.bincount(b.tet_material).tolist() == [12, 12]
    rec = scene.simulate(duration=0.02, fps=50, store_energy_density=True)
    assert rec.material_names == ["soft", "hard"]
    assert rec.tet_strain_energy is not None and rec.tet_strain_energy.shape == (rec.frame_count, 24)
    scene_file.write_text(scene_file.read_text().replace('hard = "steel"', 'hard = "iron"'))
    with pytest.raises(gel.SceneError, match=r"bodies\[0\]\.material\.hard: no material named 'iron'"):
        gel.Scene.from_toml(scene_file)
