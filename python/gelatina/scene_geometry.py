"""What a recording keeps of a scene besides the tets: every body's render surface (its own,
carried by the tets, or its simulation surface), the materials of the tets, and the colliders
the viewer draws.

Render surfaces are stored once as weights: render vertex i is ``Σ_k weights[i,k] x[vertices[i,k]]``
over four global mesh vertices, so ``render_positions`` of any frame is a sparse product with its
positions.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import TYPE_CHECKING, Any, TypeVar

import numpy as np
from numpy.typing import NDArray

from gelatina.mesh import Embedding, TetMesh

if TYPE_CHECKING:
    import h5py
    import scipy.sparse

    from gelatina.scene import Scene

__all__ = ["Colliders", "RenderSurfaces", "TetMaterials"]

T = TypeVar("T")


@dataclass(frozen=True)
class RenderSurfaces:
    """All bodies' render surfaces, in body order: render vertex i is the weighted sum of mesh
    vertices ``vertices[i]`` (global indices) with ``weights[i]``; ``faces`` index the render vertices."""

    vertices: NDArray[np.int64]  # (r, 4)
    weights: NDArray[np.float64]  # (r, 4)
    faces: NDArray[np.int64]  # (f, 3)
    #: Per body: first render vertex, their count, first face, their count, and whether the
    #: body has a render surface of its own (False: its simulation surface), each (b,).
    body_vertex_start: NDArray[np.int64]
    body_vertex_count: NDArray[np.int64]
    body_face_start: NDArray[np.int64]
    body_face_count: NDArray[np.int64]
    embedded: NDArray[np.bool_]

    @classmethod
    def from_bodies(cls, parts: list[tuple[int, Embedding, bool]]) -> RenderSurfaces:
        """From each body's (first global vertex, embedding, whether it is its own)."""
        vertices, weights, faces = [], [], []
        vs, vc, fs, fc, own = [], [], [], [], []
        rv = rf = 0
        for offset, e, is_own in parts:
            vertices.append(e.vertices + offset)
            weights.append(e.weights)
            faces.append(e.faces + rv)
            vs.append(rv)
            vc.append(e.vertex_count)
            fs.append(rf)
            fc.append(len(e.faces))
            own.append(is_own)
            rv += e.vertex_count
            rf += len(e.faces)

        def cat(xs: list[Any], shape: tuple[int, int]) -> NDArray[Any]:
            return np.concatenate(xs) if xs else np.zeros(shape)

        return cls(
            cat(vertices, (0, 4)).astype(np.int64),
            cat(weights, (0, 4)).astype(np.float64),
            cat(faces, (0, 3)).astype(np.int64),
            np.asarray(vs, np.int64),
            np.asarray(vc, np.int64),
            np.asarray(fs, np.int64),
            np.asarray(fc, np.int64),
            np.asarray(own, np.bool_),
        )

    @classmethod
    def of_scene(cls, scene: Scene) -> RenderSurfaces:
        parts, offset = [], 0
        for b in scene.bodies:
            e = b.render if b.render is not None else Embedding.identity(b.mesh)
            parts.append((offset, e, b.render is not None))
            offset += b.mesh.vertex_count
        return cls.from_bodies(parts)

    @classmethod
    def of_simulation_surfaces(
        cls, rest_positions: NDArray[np.float64], tets: NDArray[np.int64], bodies: list[Any]
    ) -> RenderSurfaces:
        """Every body's simulation surface (recordings made before render surfaces existed)."""
        parts = []
        for b in bodies:
            local = tets[b.tet_start : b.tet_start + b.tet_count] - b.vertex_start
            x = rest_positions[b.vertex_start : b.vertex_start + b.vertex_count]
            parts.append((b.vertex_start, Embedding.identity(TetMesh(x, local)), False))
        return cls.from_bodies(parts)

    def matrix(self, vertex_count: int) -> scipy.sparse.csr_matrix:
        """The (r, n) sparse map from mesh positions to render positions."""
        import scipy.sparse

        r = self.weights.shape[0]
        return scipy.sparse.csr_matrix(
            (self.weights.ravel(), (np.repeat(np.arange(r), 4), self.vertices.ravel())), shape=(r, vertex_count)
        )

    def positions(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        """Render positions for mesh positions x: (n, 3) → (r, 3), (F, n, 3) → (F, r, 3)."""
        if x.ndim == 2:
            return np.asarray(np.einsum("rk,rkc->rc", self.weights, x[self.vertices]))
        m = self.matrix(x.shape[1])
        frames, n = x.shape[0], x.shape[1]
        flat = np.ascontiguousarray(np.moveaxis(x, 1, 0)).reshape(n, frames * 3)
        return np.moveaxis(np.asarray(m @ flat).reshape(-1, frames, 3), 1, 0)

    def write(self, group: h5py.Group) -> None:
        _write_fields(self, group)

    @classmethod
    def read(cls, group: h5py.Group) -> RenderSurfaces:
        return _read_fields(cls, group)


@dataclass(frozen=True)
class TetMaterials:
    """The material of every tet: an index (k,) into the scene's material names (m,)."""

    names: list[str]
    tet_material: NDArray[np.int64]

    @classmethod
    def of_scene(cls, scene: Scene) -> TetMaterials:
        names: list[str] = []
        per_tet = []
        for b in scene.bodies:
            ids = []
            for n in b.materials:
                if n not in names:
                    names.append(n)
                ids.append(names.index(n))
            per_tet.append(np.asarray(ids, np.int64)[b.tet_material])
        return cls(names, np.concatenate(per_tet) if per_tet else np.zeros(0, np.int64))


@dataclass(frozen=True)
class Colliders:
    """The static colliders: planes (point and unit normal, each (p, 3)) and obstacles'
    triangles (vertices (v, 3), faces (f, 3), and each obstacle's first face (o,))."""

    plane_points: NDArray[np.float64]
    plane_normals: NDArray[np.float64]
    obstacle_vertices: NDArray[np.float64]
    obstacle_faces: NDArray[np.int64]
    obstacle_face_start: NDArray[np.int64]

    @classmethod
    def none(cls) -> Colliders:
        return cls(
            np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((0, 3), np.int64), np.zeros(0, np.int64)
        )

    @classmethod
    def of_scene(cls, scene: Scene) -> Colliders:
        normals = np.asarray([p.normal for p in scene.planes], dtype=np.float64).reshape(-1, 3)
        normals /= np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-300)
        vertices, faces, starts = [], [], []
        nv = nf = 0
        for o in scene.obstacles:
            vertices.append(np.asarray(o.vertices, dtype=np.float64))
            faces.append(np.asarray(o.faces, dtype=np.int64) + nv)
            starts.append(nf)
            nv += len(o.vertices)
            nf += len(o.faces)
        return cls(
            np.asarray([p.point for p in scene.planes], dtype=np.float64).reshape(-1, 3),
            normals,
            np.concatenate(vertices) if vertices else np.zeros((0, 3)),
            np.concatenate(faces) if faces else np.zeros((0, 3), np.int64),
            np.asarray(starts, np.int64),
        )

    def write(self, group: h5py.Group) -> None:
        _write_fields(self, group)

    @classmethod
    def read(cls, group: h5py.Group) -> Colliders:
        return _read_fields(cls, group)


def _write_fields(value: Any, group: h5py.Group) -> None:
    """Each array field of a dataclass as a dataset of its name."""
    for f in fields(value):
        group[f.name] = getattr(value, f.name)


def _read_fields(cls: type[T], group: h5py.Group) -> T:
    """The dataclass back from its datasets, indices as int64 (HDF5 keeps the type; older
    writers may have used another integer width)."""
    values = {}
    for f in fields(cls):  # type: ignore[arg-type]
        a = group[f.name][()]
        values[f.name] = a.astype(np.int64) if np.issubdtype(a.dtype, np.integer) else a
    return cls(**values)
