"""Tetrahedral meshes: primitives, import, validation, surfaces, transforms and gluing.

Shapes: ``vertices`` is (n, 3) float64 in metres, ``tets`` is (k, 4) int64 of vertex indices.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

from gelatina import _core
from gelatina.errors import GelatinaError
from gelatina.transforms import rotation_matrix

__all__ = ["Surface", "TetMesh", "box", "glue", "load", "merge", "single_tet", "torus"]


@dataclass(frozen=True)
class Surface:
    """Boundary of a tet mesh: the collision primitives."""

    #: Outward-oriented boundary triangles, (f, 3) int64.
    faces: NDArray[np.int64]
    #: Tet each face belongs to, (f,) int64.
    face_tet: NDArray[np.int64]
    #: Unique boundary edges, (e, 2) int64.
    edges: NDArray[np.int64]
    #: Boundary vertices, sorted, (s,) int64.
    vertices: NDArray[np.int64]


class TetMesh:
    """A validated mesh of linear tetrahedra.

    Construction checks every index, coordinate and volume and raises :class:`GelatinaError`
    naming the first bad tet or vertex; negatively oriented tets are reordered.
    """

    vertices: NDArray[np.float64]
    tets: NDArray[np.int64]

    def __init__(self, vertices: ArrayLike, tets: ArrayLike, *, drop_unreferenced: bool = False) -> None:
        v = np.ascontiguousarray(vertices, dtype=np.float64)
        t_in = np.asarray(tets)
        if (
            t_in.size
            and not np.issubdtype(t_in.dtype, np.integer)
            and (not np.all(np.isfinite(t_in)) or np.any(t_in != np.round(t_in)))
        ):
            raise GelatinaError("tets must hold integer vertex indices")
        t = np.ascontiguousarray(t_in, dtype=np.int64)
        if v.ndim != 2 or v.shape[1] != 3:
            raise GelatinaError(f"vertices must have shape (n, 3); got {v.shape}")
        if t.ndim != 2 or t.shape[1] != 4:
            raise GelatinaError(f"tets must have shape (k, 4); got {t.shape}")
        self.vertices, self.tets = _core.validate_mesh(v, t, drop_unreferenced)
        self.vertices.flags.writeable = False
        self.tets.flags.writeable = False
        self._surface: Surface | None = None

    @classmethod
    def _trusted(cls, vertices: NDArray[np.float64], tets: NDArray[np.int64]) -> TetMesh:
        """Wraps arrays that the engine has just produced and validated."""
        return cls(vertices, tets)

    def __repr__(self) -> str:
        return f"TetMesh({self.vertex_count} vertices, {self.tet_count} tets)"

    @property
    def vertex_count(self) -> int:
        return int(self.vertices.shape[0])

    @property
    def tet_count(self) -> int:
        return int(self.tets.shape[0])

    @property
    def tet_volumes(self) -> NDArray[np.float64]:
        """Signed rest volume of each tet [m³], (k,); all positive."""
        x = self.vertices[self.tets]
        return np.asarray(np.einsum("ij,ij->i", x[:, 1] - x[:, 0], np.cross(x[:, 2] - x[:, 0], x[:, 3] - x[:, 0])) / 6)

    @property
    def volume(self) -> float:
        """Total volume [m³]."""
        return float(self.tet_volumes.sum())

    @property
    def surface(self) -> Surface:
        """The boundary faces, edges and vertices (computed once)."""
        if self._surface is None:
            self._surface = Surface(*_core.surface(self.vertices, self.tets))
        return self._surface

    def bounds(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Axis-aligned bounding box (min corner, max corner) [m]."""
        return self.vertices.min(axis=0), self.vertices.max(axis=0)

    def translated(self, offset: ArrayLike) -> TetMesh:
        """A copy moved by `offset` [m]."""
        return TetMesh(self.vertices + np.asarray(offset, dtype=np.float64), self.tets)

    def rotated(self, rotation: ArrayLike) -> TetMesh:
        """A copy rotated about the origin: Euler angles in degrees (x, y, z) or a 3×3 matrix."""
        r = rotation_matrix(rotation)
        return TetMesh(self.vertices @ r.T, self.tets)

    def scaled(self, factor: float | ArrayLike) -> TetMesh:
        """A copy scaled about the origin, uniformly or per axis."""
        f = np.broadcast_to(np.asarray(factor, dtype=np.float64), (3,))
        return TetMesh(self.vertices * f, self.tets)


def torus(segments: int = 20, sides: int = 8, major_radius: float = 1.0, minor_radius: float = 0.3) -> TetMesh:
    """The paper's torus: `segments` cross-sections around a horizontal ring (xy-plane), each a
    regular `sides`-gon plus its centre, joined by prisms split into 3 tets. Defaults give 180
    vertices and 480 tets; vertex 0 is the outermost vertex of section 0, at (R + r, 0, 0)."""
    return TetMesh._trusted(*_core.torus_mesh(segments, sides, major_radius, minor_radius))


def box(
    size: tuple[float, float, float] = (1.0, 1.0, 1.0),
    cells: tuple[int, int, int] = (1, 1, 1),
    tets_per_cube: int = 6,
) -> TetMesh:
    """A box of `size` [m] centred at the origin, `cells` cubes per axis, 5 or 6 tets each."""
    s = tuple(float(c) for c in size)
    c = tuple(int(n) for n in cells)
    if len(s) != 3 or len(c) != 3:
        raise GelatinaError("box size and cells need three values each (x, y, z)")
    return TetMesh._trusted(*_core.box_mesh((s[0], s[1], s[2]), (c[0], c[1], c[2]), tets_per_cube))


def single_tet(edge: float = 1.0) -> TetMesh:
    """The corner tet (0,0,0), (e,0,0), (0,e,0), (0,0,e)."""
    return TetMesh._trusted(*_core.single_tet_mesh(edge))


def merge(*meshes: TetMesh) -> tuple[TetMesh, list[int]]:
    """Concatenates meshes; returns the merged mesh and each input's vertex offset."""
    if not meshes:
        raise GelatinaError("merge needs at least one mesh")
    offsets = np.cumsum([0] + [m.vertex_count for m in meshes[:-1]]).tolist()
    v = np.concatenate([m.vertices for m in meshes])
    t = np.concatenate([m.tets + o for m, o in zip(meshes, offsets, strict=True)])
    return TetMesh(v, t), [int(o) for o in offsets]


def glue(mesh: TetMesh, tolerance: float = 1e-9) -> tuple[TetMesh, NDArray[np.int64]]:
    """Welds vertices closer than `tolerance` [m]; returns the mesh and the old→new vertex map."""
    v, t, index_map = _core.glue_mesh(mesh.vertices, mesh.tets, tolerance)
    return TetMesh._trusted(v, t), index_map


#: Cell types meshio reports for linear tetrahedra.
_TET_CELL_TYPES = ("tetra",)


def load(path: str | Path) -> TetMesh:
    """Reads a tet mesh from any format meshio reads (.msh, .vtu, .vtk, .mesh, TetGen .node/.ele …).

    Only linear tetrahedra are used; vertices no tet uses (e.g. of surface elements) are dropped.
    """
    import meshio

    p = Path(path)
    if not p.exists():
        raise GelatinaError(f"{p}: no such mesh file")
    try:
        m = meshio.read(p)
    except (Exception, SystemExit) as e:  # meshio raises many kinds of errors, and exits on unknown formats
        raise GelatinaError(f"{p}: cannot read as a mesh ({type(e).__name__}: {e})") from e
    blocks = [c.data for c in m.cells if c.type in _TET_CELL_TYPES]
    if not blocks:
        kinds = sorted({c.type for c in m.cells})
        raise GelatinaError(
            f"{p}: holds no linear tetrahedra (cell types: {', '.join(kinds) or 'none'}); "
            "surface meshes must be tetrahedralized first"
        )
    try:
        return TetMesh(m.points[:, :3], np.concatenate(blocks), drop_unreferenced=True)
    except GelatinaError as e:
        raise GelatinaError(f"{p}: {e}") from e
