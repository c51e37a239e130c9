"""Tetrahedral meshes: validation, surfaces, transforms, primitives, gluing and reading tet files.

Shapes: ``vertices`` is (n, 3) float64 in metres, ``tets`` is (k, 4) int64 of vertex indices.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from gelatina import _core
from gelatina.errors import GelatinaError
from gelatina.transforms import rotation_matrix

if TYPE_CHECKING:
    from gelatina.mesh.surface_check import SurfaceReport

__all__ = ["Surface", "TetMesh", "TriangleSurface", "box", "glue", "merge", "read_tet_file", "single_tet", "torus"]


@dataclass(frozen=True)
class TriangleSurface:
    """A triangle surface in metres: ``vertices`` (n, 3) float64, ``faces`` (f, 3) int64."""

    vertices: NDArray[np.float64]
    faces: NDArray[np.int64]

    def transformed(self, matrix: NDArray[np.float64], offset: ArrayLike = (0.0, 0.0, 0.0)) -> TriangleSurface:
        """``x ↦ matrix x + offset`` applied to the vertices."""
        return TriangleSurface(self.vertices @ matrix.T + np.asarray(offset, dtype=np.float64), self.faces)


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
    naming the first bad tet or vertex; negatively oriented tets are reordered (the tets keep
    their order, so per-tet data stays aligned).

    ``cell_data`` holds integer tags per tet read from the file (gmsh physical groups as
    ``"gmsh:physical"``, meshio's other cell data), each (k,) int64; ``tag_names`` names tag
    values (gmsh's physical names). ``source_surface`` is the triangle surface a tetrahedralized
    mesh was made from: the body's render surface by default.
    """

    vertices: NDArray[np.float64]
    tets: NDArray[np.int64]

    def __init__(
        self,
        vertices: ArrayLike,
        tets: ArrayLike,
        *,
        drop_unreferenced: bool = False,
        cell_data: Mapping[str, ArrayLike] | None = None,
        tag_names: dict[int, str] | None = None,
        source_surface: TriangleSurface | None = None,
    ) -> None:
        try:
            v = np.ascontiguousarray(vertices, dtype=np.float64)
        except (TypeError, ValueError, OverflowError):
            raise GelatinaError(f"vertices must be an (n, 3) array of numbers [m]; got {_shown(vertices)}") from None
        try:
            t_in = np.asarray(tets)
            numeric = np.issubdtype(t_in.dtype, np.number) or np.issubdtype(t_in.dtype, np.bool_)
        except (TypeError, ValueError, OverflowError):
            numeric = False
        if not numeric:
            raise GelatinaError(f"tets must be a (k, 4) array of vertex indices; got {_shown(tets)}")
        if (
            t_in.size
            and not np.issubdtype(t_in.dtype, np.integer)
            and (not np.all(np.isfinite(t_in)) or np.any(t_in != np.round(t_in)))
        ):
            raise GelatinaError("tets must hold integer vertex indices")
        try:
            t = np.ascontiguousarray(t_in, dtype=np.int64)
        except (TypeError, ValueError, OverflowError):
            raise GelatinaError("tets must hold vertex indices below 2⁶³") from None
        if v.ndim != 2 or v.shape[1] != 3:
            raise GelatinaError(f"vertices must have shape (n, 3); got {v.shape}")
        if t.ndim != 2 or t.shape[1] != 4:
            raise GelatinaError(f"tets must have shape (k, 4); got {t.shape}")
        self.vertices, self.tets = _core.validate_mesh(v, t, drop_unreferenced)
        self.vertices.flags.writeable = False
        self.tets.flags.writeable = False
        self._surface: Surface | None = None
        self.cell_data: dict[str, NDArray[np.int64]] = {}
        for name, values in (cell_data or {}).items():
            a = np.asarray(values)
            if a.shape != (self.tet_count,):
                raise GelatinaError(
                    f"cell data '{name}' has shape {a.shape}; it needs one value per tet ({self.tet_count},)"
                )
            self.cell_data[name] = a.astype(np.int64)
        self.tag_names: dict[int, str] = dict(tag_names or {})
        self.source_surface = source_surface
        #: What the check found on the surface this mesh was tetrahedralized from (None otherwise).
        self.surface_report: SurfaceReport | None = None
        #: The primitive call that made this mesh, as a scene file's ``mesh`` table (``{"primitive":
        #: "torus", "segments": 20, ...}``), so a scene can be written back as the same call; None
        #: for meshes from files, transforms and gluing.
        self.primitive: dict[str, Any] | None = None

    def _with(self, vertices: NDArray[np.float64], surface: TriangleSurface | None) -> TetMesh:
        """The same tets and tags on moved vertices."""
        return TetMesh(
            vertices, self.tets, cell_data=dict(self.cell_data), tag_names=self.tag_names, source_surface=surface
        )

    def transformed(self, matrix: ArrayLike, offset: ArrayLike = (0.0, 0.0, 0.0)) -> TetMesh:
        """A copy under ``x ↦ matrix x + offset`` (its source surface too)."""
        a = np.asarray(matrix, dtype=np.float64)
        b = np.asarray(offset, dtype=np.float64)
        surface = None if self.source_surface is None else self.source_surface.transformed(a, b)
        return self._with(self.vertices @ a.T + b, surface)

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
        return self.transformed(np.eye(3), offset)

    def rotated(self, rotation: ArrayLike) -> TetMesh:
        """A copy rotated about the origin: Euler angles in degrees (x, y, z) or a 3×3 matrix."""
        return self.transformed(rotation_matrix(rotation))

    def scaled(self, factor: float | ArrayLike) -> TetMesh:
        """A copy scaled about the origin, uniformly or per axis."""
        f = np.broadcast_to(np.asarray(factor, dtype=np.float64), (3,))
        return self.transformed(np.diag(f))


def torus(segments: int = 20, sides: int = 8, major_radius: float = 1.0, minor_radius: float = 0.3) -> TetMesh:
    """The paper's torus: `segments` cross-sections around a horizontal ring (xy-plane), each a
    regular `sides`-gon plus its centre, joined by prisms split into 3 tets. Defaults give 180
    vertices and 480 tets; vertex 0 is the outermost vertex of section 0, at (R + r, 0, 0)."""
    mesh = TetMesh._trusted(*_core.torus_mesh(segments, sides, major_radius, minor_radius))
    mesh.primitive = {
        "primitive": "torus",
        "segments": int(segments),
        "sides": int(sides),
        "major_radius": float(major_radius),
        "minor_radius": float(minor_radius),
    }
    return mesh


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
    mesh = TetMesh._trusted(*_core.box_mesh((s[0], s[1], s[2]), (c[0], c[1], c[2]), tets_per_cube))
    mesh.primitive = {"primitive": "box", "size": list(s), "cells": list(c), "tets_per_cube": int(tets_per_cube)}
    return mesh


def single_tet(edge: float = 1.0) -> TetMesh:
    """The corner tet (0,0,0), (e,0,0), (0,e,0), (0,0,e)."""
    mesh = TetMesh._trusted(*_core.single_tet_mesh(edge))
    mesh.primitive = {"primitive": "single_tet", "edge": float(edge)}
    return mesh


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


def _shown(value: object) -> str:
    """A short description of a bad argument for a message."""
    text = repr(value)
    return text if len(text) <= 60 else f"{type(value).__name__} {text[:57]}…"


#: Cell types meshio reports for linear tetrahedra.
TET_CELL_TYPES = ("tetra",)


def read_tet_file(path: Path, mesh: Any) -> TetMesh:
    """The linear tetrahedra of a mesh meshio has read from `path`, with their integer cell data
    (gmsh physical groups and the like) and the names gmsh gives them. Vertices no tet uses (e.g.
    of surface elements) are dropped."""
    blocks = [k for k, c in enumerate(mesh.cells) if c.type in TET_CELL_TYPES]
    tets = np.concatenate([mesh.cells[k].data for k in blocks])
    cell_data: dict[str, NDArray[np.int64]] = {}
    for name, per_block in mesh.cell_data.items():
        values = [np.asarray(per_block[k]) for k in blocks]
        if all(v.ndim == 1 and np.issubdtype(v.dtype, np.integer) for v in values):
            cell_data[name] = np.concatenate(values).astype(np.int64)
    # gmsh names its physical groups in field_data: name -> [tag, dimension]; volumes have dimension 3.
    tag_names = {
        int(v[0]): str(name)
        for name, v in getattr(mesh, "field_data", {}).items()
        if np.asarray(v).size >= 2 and int(np.asarray(v)[1]) == 3
    }
    try:
        return TetMesh(mesh.points[:, :3], tets, drop_unreferenced=True, cell_data=cell_data, tag_names=tag_names)
    except GelatinaError as e:
        raise GelatinaError(f"{path}: {e}") from e
