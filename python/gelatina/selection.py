"""Vertex selections: by index list, axis-aligned box, side of a plane, nearest vertex to a point,
or a name given earlier.

Selections are resolved against a body's mesh in world coordinates (after its position and
rotation), when a constraint or force is added; one that matches no vertex is an error.

>>> import gelatina as gel
>>> mesh = gel.mesh.box(size=(1, 1, 1), cells=(1, 1, 1))
>>> gel.select.box(min=(-1, -1, 0.4), max=(1, 1, 1)).resolve(mesh).tolist()
[4, 5, 6, 7]
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, TypeAlias

import numpy as np
from numpy.typing import ArrayLike, NDArray

from gelatina.errors import GelatinaError

if TYPE_CHECKING:
    from gelatina.mesh import TetMesh

__all__ = [
    "BoxSelection",
    "IndexSelection",
    "NearestSelection",
    "PlaneSideSelection",
    "Selection",
    "Vertices",
    "box",
    "indices",
    "plane_side",
]

#: Points within this fraction of the mesh's size of a box face or plane count as on it (so a
#: box or plane drawn through a row of vertices selects them despite rounding).
BOUNDARY_TOLERANCE = 1e-9


def _vec3(value: ArrayLike, what: str) -> NDArray[np.float64]:
    a = np.asarray(value, dtype=np.float64)
    if a.shape != (3,) or not np.all(np.isfinite(a)):
        raise GelatinaError(f"{what} must be three finite numbers; got {value!r}")
    return a


def _tolerance(mesh: TetMesh) -> float:
    extent = np.ptp(mesh.vertices, axis=0)
    return BOUNDARY_TOLERANCE * float(np.linalg.norm(extent))


@dataclass(frozen=True)
class IndexSelection:
    """Vertices given by their indices in the body."""

    vertices: tuple[int, ...]

    def resolve(self, mesh: TetMesh) -> NDArray[np.int64]:
        idx = np.asarray(self.vertices, dtype=np.int64)
        bad = idx[(idx < 0) | (idx >= mesh.vertex_count)]
        if bad.size:
            raise GelatinaError(
                f"vertex {int(bad[0])} does not exist; the body has {mesh.vertex_count} vertices "
                f"(valid indices 0..{mesh.vertex_count - 1})"
            )
        return np.unique(idx)

    def describe(self) -> str:
        return f"vertices {list(self.vertices)}"


@dataclass(frozen=True)
class BoxSelection:
    """Vertices inside an axis-aligned box [m] (faces included)."""

    min: tuple[float, float, float]
    max: tuple[float, float, float]

    def resolve(self, mesh: TetMesh) -> NDArray[np.int64]:
        return np.flatnonzero(self.contains(mesh.vertices, _tolerance(mesh))).astype(np.int64)

    def contains(self, x: NDArray[np.float64], tol: float) -> NDArray[np.bool_]:
        """Which of the points (m, 3) are inside, within `tol` [m]."""
        inside: NDArray[np.bool_] = np.all(
            (x >= np.asarray(self.min) - tol) & (x <= np.asarray(self.max) + tol), axis=1
        )
        return inside

    def describe(self) -> str:
        return f"box from {list(self.min)} to {list(self.max)}"


@dataclass(frozen=True)
class PlaneSideSelection:
    """Vertices on the side of a plane its normal points to (the plane included)."""

    point: tuple[float, float, float]
    normal: tuple[float, float, float]

    def resolve(self, mesh: TetMesh) -> NDArray[np.int64]:
        return np.flatnonzero(self.contains(mesh.vertices, _tolerance(mesh))).astype(np.int64)

    def contains(self, x: NDArray[np.float64], tol: float) -> NDArray[np.bool_]:
        """Which of the points (m, 3) are on the side, within `tol` [m]."""
        n = np.asarray(self.normal) / np.linalg.norm(self.normal)
        side: NDArray[np.bool_] = (x - np.asarray(self.point)) @ n >= -tol
        return side

    def describe(self) -> str:
        return f"side of the plane through {list(self.point)} with normal {list(self.normal)}"


@dataclass(frozen=True)
class NearestSelection:
    """The one vertex nearest to a point [m] (the lowest index among equals)."""

    point: tuple[float, float, float]

    def resolve(self, mesh: TetMesh) -> NDArray[np.int64]:
        d = np.linalg.norm(mesh.vertices - np.asarray(self.point), axis=1)
        return np.array([int(np.argmin(d))], dtype=np.int64)

    def describe(self) -> str:
        return f"vertex nearest to {list(self.point)}"


Selection: TypeAlias = IndexSelection | BoxSelection | PlaneSideSelection | NearestSelection
#: What an argument naming vertices accepts: an index, indices, a selection, or a selection's name.
Vertices: TypeAlias = int | Sequence[int] | NDArray[np.integer] | Selection | str


def indices(vertices: Sequence[int] | NDArray[np.integer]) -> IndexSelection:
    """Vertices by index in the body."""
    try:
        flat = np.asarray(vertices, dtype=np.int64).ravel()
    except OverflowError:
        limit = np.iinfo(np.int64).max
        big = next(int(v) for v in np.asarray(vertices, dtype=object).ravel() if abs(int(v)) > limit)
        raise GelatinaError(
            f"vertex {big} does not exist: vertex indices run from 0 to the body's vertex count − 1"
        ) from None
    return IndexSelection(tuple(int(v) for v in flat))


def box(min: ArrayLike, max: ArrayLike) -> BoxSelection:
    """Vertices inside the axis-aligned box from corner `min` to corner `max` [m]."""
    lo, hi = _vec3(min, "box min"), _vec3(max, "box max")
    if np.any(lo > hi):
        raise GelatinaError(f"box min {lo.tolist()} must not exceed max {hi.tolist()} on any axis")
    return BoxSelection(tuple(lo.tolist()), tuple(hi.tolist()))


def nearest(point: ArrayLike) -> NearestSelection:
    """The vertex nearest to `point` [m]."""
    return NearestSelection(tuple(_vec3(point, "point").tolist()))


def plane_side(point: ArrayLike, normal: ArrayLike) -> PlaneSideSelection:
    """Vertices on the side of the plane through `point` that `normal` points to."""
    p, n = _vec3(point, "plane point"), _vec3(normal, "plane normal")
    if not np.linalg.norm(n) > 0:
        raise GelatinaError("the plane normal must be a non-zero vector")
    return PlaneSideSelection(tuple(p.tolist()), tuple(n.tolist()))
