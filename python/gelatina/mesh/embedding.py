"""Render surfaces carried by the tets: each render vertex is an affine combination of the four
vertices of a tet, fixed at rest.

A vertex inside the mesh takes its barycentric coordinates in the tet that contains it; one just
outside (fTetWild's boundary lies within ε of the surface, so part of the surface is outside
the tets) takes the extrapolated coordinates in the tet that is least outside among its
neighbours. The weights sum to one, so a rigid motion of the tets moves the render surface
rigidly, and a render vertex at a tet vertex follows it exactly (weights snapped to 0 and 1).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from gelatina.errors import GelatinaError
from gelatina.mesh.tet_mesh import TetMesh, TriangleSurface

__all__ = ["Embedding", "embed"]

#: Tets whose centroids are nearest a render vertex that are tried for containing it.
CANDIDATE_TETS = 32
#: A render vertex counts as inside a tet when its smallest barycentric coordinate is above
#: minus this.
INSIDE_TOLERANCE = 1e-9
#: Render vertices embedded per batch (bounds the scratch: 32 candidates × 3×3 inverses each).
BATCH_VERTICES = 8192
#: Weights within this of 0 are set to 0 (and the largest made to sum to one), so a render
#: vertex on a tet vertex, edge or face follows exactly those.
SNAP = 1e-12


@dataclass(frozen=True)
class Embedding:
    """A render surface in a tet mesh: ``faces`` (f, 3) over the render vertices, each of which
    is ``weights[i] @ x[vertices[i]]`` for mesh positions ``x``."""

    #: Mesh vertex indices carrying each render vertex, (r, 4) int64.
    vertices: NDArray[np.int64]
    #: Their weights, (r, 4) float64, each row summing to one.
    weights: NDArray[np.float64]
    #: Triangles over the render vertices, (f, 3) int64.
    faces: NDArray[np.int64]
    #: The tet each render vertex lies in (or nearest, for those outside), (r,) int64.
    tets: NDArray[np.int64]
    #: Render vertices outside every tet, and the largest distance of one from its tet [m].
    outside: int = 0
    max_outside_distance: float = 0.0

    @property
    def vertex_count(self) -> int:
        return int(self.weights.shape[0])

    def positions(self, x: ArrayLike) -> NDArray[np.float64]:
        """Render vertex positions (r, 3) [m] for mesh positions `x` (n, 3); with `x` (F, n, 3),
        (F, r, 3)."""
        a = np.asarray(x, dtype=np.float64)
        return np.asarray(np.einsum("rk,...rkc->...rc", self.weights, a[..., self.vertices, :]))

    @classmethod
    def identity(cls, mesh: TetMesh) -> Embedding:
        """The simulation surface itself as a render surface (one-hot weights)."""
        s = mesh.surface
        used, local = np.unique(s.faces, return_inverse=True)
        vertices = np.zeros((used.size, 4), dtype=np.int64)
        vertices[:, 0] = used
        weights = np.zeros((used.size, 4))
        weights[:, 0] = 1.0
        tet_of = np.zeros(mesh.vertex_count, dtype=np.int64)
        tet_of[mesh.tets.ravel()] = np.repeat(np.arange(mesh.tet_count), 4)
        return cls(vertices, weights, local.reshape(-1, 3).astype(np.int64), tet_of[used])


def _barycentric(
    inverse: NDArray[np.float64], origin: NDArray[np.float64], p: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Barycentric coordinates (…, 4) of points p (…, 3) in tets with inverse edge matrices (…, 3, 3)
    and first vertices (…, 3)."""
    rest = np.einsum("...ij,...j->...i", inverse, p - origin)
    return np.concatenate([1.0 - rest.sum(axis=-1, keepdims=True), rest], axis=-1)


def embed(mesh: TetMesh, surface: TriangleSurface | tuple[ArrayLike, ArrayLike]) -> Embedding:
    """Embeds a render surface (in the mesh's coordinates) in `mesh`."""
    from scipy.spatial import cKDTree

    if not isinstance(surface, TriangleSurface):
        try:
            v, f = surface
        except (TypeError, ValueError):
            raise GelatinaError("a render surface is (vertices (n, 3), faces (f, 3)) or a file path") from None
        surface = TriangleSurface(np.asarray(v, dtype=np.float64), np.asarray(f, dtype=np.int64))
    p, faces = surface.vertices, surface.faces
    if p.ndim != 2 or p.shape[1] != 3 or not len(p) or not np.all(np.isfinite(p)):
        raise GelatinaError(f"render surface vertices must be finite, of shape (n, 3) with n > 0; got {p.shape}")
    if faces.ndim != 2 or faces.shape[1] != 3 or (faces.size and (faces.min() < 0 or faces.max() >= len(p))):
        raise GelatinaError(f"render surface faces must be (f, 3) indices below {len(p)}")
    x = mesh.vertices[mesh.tets]
    edges = np.stack([x[:, 1] - x[:, 0], x[:, 2] - x[:, 0], x[:, 3] - x[:, 0]], axis=2)  # columns
    inverse = np.linalg.inv(edges)
    k = min(CANDIDATE_TETS, mesh.tet_count)
    tree = cKDTree(x.mean(axis=1))
    tets = np.empty(len(p), dtype=np.int64)
    weights = np.empty((len(p), 4))
    for start in range(0, len(p), BATCH_VERTICES):
        q = p[start : start + BATCH_VERTICES]
        _, near = tree.query(q, k=k)
        near = np.asarray(near).reshape(len(q), k)
        bary = _barycentric(inverse[near], x[near, 0], q[:, None, :])  # (batch, k, 4)
        best = np.argmax(bary.min(axis=2), axis=1)
        rows = np.arange(len(q))
        tets[start : start + len(q)] = near[rows, best]
        weights[start : start + len(q)] = bary[rows, best]
    rows = np.arange(len(p))
    outside = weights.min(axis=1) < -INSIDE_TOLERANCE
    # Distance of an outside vertex from its tet, bounded by the barycentric excess times the
    # tet's size (exact enough for a report).
    size = np.linalg.norm(edges[tets], axis=1).max(axis=1)
    distance = np.where(outside, -np.minimum(weights.min(axis=1), 0.0) * size, 0.0)
    weights = np.where(np.abs(weights) < SNAP, 0.0, weights)
    top = np.argmax(np.abs(weights), axis=1)
    weights[rows, top] = 0.0
    weights[rows, top] = 1.0 - weights.sum(axis=1)
    return Embedding(
        vertices=mesh.tets[tets].astype(np.int64),
        weights=weights,
        faces=faces.astype(np.int64),
        tets=tets.astype(np.int64),
        outside=int(np.count_nonzero(outside)),
        max_outside_distance=float(distance.max()) if len(distance) else 0.0,
    )
