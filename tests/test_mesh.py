"""Meshes: primitives, validation messages, import of real meshes, surfaces, transforms, gluing."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import gelatina as gel


def unit_tet() -> tuple[np.ndarray, np.ndarray]:
    return np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], dtype=float), np.array([[0, 1, 2, 3]])


def test_paper_torus_has_180_vertices_and_480_tets() -> None:
    m = gel.mesh.torus()
    assert (m.vertex_count, m.tet_count) == (180, 480)
    assert m.vertices.shape == (180, 3) and m.vertices.dtype == np.float64
    assert m.tets.shape == (480, 4) and m.tets.dtype == np.int64
    np.testing.assert_allclose(m.vertices[0], [1.3, 0, 0], atol=1e-15)
    assert np.all(m.tet_volumes > 0)
    # A closed surface of genus one: Euler characteristic 0.
    s = m.surface
    assert len(s.vertices) - len(s.edges) + len(s.faces) == 0


def test_negative_tets_are_reordered() -> None:
    v, t = unit_tet()
    m = gel.mesh.TetMesh(v, t[:, [0, 2, 1, 3]])
    assert m.tet_volumes[0] == pytest.approx(1 / 6)


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (lambda v, t: (v, np.array([[0, 1, 2, 9]])), "tet 0 refers to vertex 9"),
        (lambda v, t: (v, np.array([[0, 1, 2, -1]])), "tet 0 refers to vertex -1"),
        (lambda v, t: (np.where(np.arange(12).reshape(4, 3) == 7, np.nan, v), t), "vertex 2 has a non-finite"),
        (lambda v, t: (np.vstack([v, [[5, 5, 5]]]), t), "vertex 4 belongs to no tet"),
        (lambda v, t: (np.vstack([v[:3], [[0.5, 0.5, 0]]]), t), "tet 0 is degenerate"),
        (lambda v, t: (v, np.array([[0, 1, 1, 3]])), "tet 0 uses vertex 1 more than once"),
        (lambda v, t: (v[:, :2], t), "vertices must have shape (n, 3)"),
    ],
)
def test_bad_meshes_name_the_offending_item(edit, message: str) -> None:  # type: ignore[no-untyped-def]
    v, t = edit(*unit_tet())
    with pytest.raises(gel.GelatinaError, match=message.replace("(", r"\(").replace(")", r"\)")):
        gel.mesh.TetMesh(v, t)


def test_box_grid_volume_and_centre() -> None:
    for tpc in (5, 6):
        m = gel.mesh.box(size=(4, 1, 1), cells=(8, 2, 2), tets_per_cube=tpc)
        assert m.tet_count == 32 * tpc
        assert m.volume == pytest.approx(4.0)
        np.testing.assert_allclose(m.vertices.mean(axis=0), 0, atol=1e-12)
    with pytest.raises(gel.GelatinaError, match="tets_per_cube"):
        gel.mesh.box(tets_per_cube=4)


@pytest.mark.parametrize(
    ("name", "vertices", "tets"),
    [("bar-186.msh", 86, 186), ("bar-651.msh", 292, 651), ("torus-491.msh", 200, 491), ("bunny.msh", 4670, 19379)],
)
def test_loads_real_meshes(shared_meshes: Path, name: str, vertices: int, tets: int) -> None:
    m = gel.mesh.load(shared_meshes / name)
    assert (m.vertex_count, m.tet_count) == (vertices, tets)
    assert np.all(m.tet_volumes > 0)


def test_load_errors_name_the_file(tmp_path: Path, shared_meshes: Path) -> None:
    with pytest.raises(gel.GelatinaError, match="no such mesh file"):
        gel.mesh.load(tmp_path / "missing.msh")
    # A surface where a tet mesh is expected: the message says to tetrahedralize it, and how.
    with pytest.raises(
        gel.GelatinaError, match=r"is a surface mesh \(5002 triangles.*tetrahedralize it.*gelatina mesh"
    ):
        gel.mesh.load(shared_meshes / "bunny-surface.ply")
    bad = tmp_path / "bad.msh"
    bad.write_text("not a mesh\n")
    with pytest.raises(gel.GelatinaError, match=r"bad\.msh: cannot read"):
        gel.mesh.load(bad)


def test_transforms() -> None:
    m = gel.mesh.single_tet()
    r = m.rotated((0, 0, 90))
    np.testing.assert_allclose(r.vertices[1], [0, 1, 0], atol=1e-15)
    assert m.translated((1, 2, 3)).vertices[0].tolist() == [1, 2, 3]
    mirrored = m.scaled((-1, 1, 1))
    assert mirrored.volume == pytest.approx(1 / 6)


def test_merge_and_glue_two_boxes() -> None:
    a = gel.mesh.box(cells=(2, 2, 2))
    merged, offsets = gel.mesh.merge(a, a.translated((1, 0, 0)))
    assert offsets == [0, 27]
    glued, index_map = gel.mesh.glue(merged, 1e-9)
    assert glued.vertex_count == 54 - 9
    assert index_map.shape == (54,)
    one = gel.mesh.box(size=(2, 1, 1), cells=(4, 2, 2))
    assert len(glued.surface.faces) == len(one.surface.faces)
