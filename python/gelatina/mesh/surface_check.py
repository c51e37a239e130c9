"""Checking and repairing a triangle surface before it is tetrahedralized.

The checks are trimesh's (watertightness, winding consistency, components, degenerate and
duplicate faces) plus the engine's exact triangle–triangle test for self-intersections. What is
safe to repair is repaired and reported: duplicate vertices merged, degenerate, duplicate and
unused pieces dropped, inconsistent winding made consistent and an inside-out surface turned
outward. What is not safe is refused, naming the faces and vertices: holes (boundary edges) and
edges shared by more than two faces, whose inside is undefined. Self-intersections are reported;
fTetWild resolves them (it meshes the inside by winding number), TetGen cannot, so they are
refused there.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from gelatina.errors import GelatinaError
from gelatina.mesh.tet_mesh import TriangleSurface

__all__ = ["SurfaceError", "SurfaceReport", "repair_surface"]

#: Vertices closer than this fraction of the bounding-box diagonal are merged.
MERGE_RELATIVE = 1e-9
#: Faces with an area below this fraction of the diagonal squared are degenerate.
DEGENERATE_RELATIVE_AREA = 1e-14
#: At most this many offending faces, edges or vertices are named in a message.
NAMED_AT_MOST = 5


class SurfaceError(GelatinaError):
    """A surface that cannot be tetrahedralized as it is; the message says where and why."""


@dataclass
class SurfaceReport:
    """What the check found and what the repair did (counts refer to the input surface)."""

    vertices: int = 0
    faces: int = 0
    merged_vertices: int = 0
    unused_vertices: int = 0
    degenerate_faces: list[int] = field(default_factory=list)
    duplicate_faces: list[int] = field(default_factory=list)
    #: Faces whose winding was reversed to agree with their neighbours (or the whole surface
    #: turned outward).
    flipped_faces: int = 0
    #: Components that were inside out and turned outward.
    turned_outward: int = 0
    components: int = 0
    #: Pairs of (repaired) faces that cross each other.
    self_intersections: list[tuple[int, int]] = field(default_factory=list)

    @property
    def repairs(self) -> list[str]:
        """One sentence per repair made."""
        out = []
        if self.merged_vertices:
            out.append(f"merged {self.merged_vertices} duplicate vertices")
        if self.unused_vertices:
            out.append(f"dropped {self.unused_vertices} vertices no face uses")
        if self.degenerate_faces:
            out.append(f"dropped {len(self.degenerate_faces)} degenerate faces ({_named(self.degenerate_faces)})")
        if self.duplicate_faces:
            out.append(f"dropped {len(self.duplicate_faces)} duplicate faces ({_named(self.duplicate_faces)})")
        if self.flipped_faces:
            out.append(f"reversed the winding of {self.flipped_faces} faces to agree with their neighbours")
        if self.turned_outward:
            out.append(f"turned {self.turned_outward} inside-out component(s) outward")
        return out

    @property
    def warnings(self) -> list[str]:
        """What is kept as it is but worth knowing."""
        out = []
        if self.components > 1:
            out.append(f"{self.components} separate components: they become one body of {self.components} parts")
        if self.self_intersections:
            pairs = ", ".join(f"{a}×{b}" for a, b in self.self_intersections[:NAMED_AT_MOST])
            more = "" if len(self.self_intersections) <= NAMED_AT_MOST else ", …"
            out.append(f"{len(self.self_intersections)} pairs of faces intersect (faces {pairs}{more})")
        return out

    def __str__(self) -> str:
        lines = [f"surface: {self.vertices} vertices, {self.faces} faces, {self.components} component(s)"]
        lines += [f"  repaired: {r}" for r in self.repairs]
        lines += [f"  warning: {w}" for w in self.warnings]
        return "\n".join(lines)


def _named(items: list[int]) -> str:
    head = ", ".join(map(str, items[:NAMED_AT_MOST]))
    return f"faces {head}{', …' if len(items) > NAMED_AT_MOST else ''}"


def _as_arrays(vertices: ArrayLike, faces: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    try:
        v = np.asarray(vertices, dtype=np.float64)
        f_in = np.asarray(faces)
    except (TypeError, ValueError) as e:
        raise SurfaceError(f"the surface must be numeric arrays: vertices (n, 3) and faces (f, 3) ({e})") from None
    if v.ndim != 2 or v.shape[1] != 3:
        raise SurfaceError(f"surface vertices must have shape (n, 3); got {v.shape}")
    if f_in.size == 0:
        raise SurfaceError(
            f"the surface has no faces ({len(v)} vertices): a point cloud or an empty file cannot be "
            "tetrahedralized; give a closed triangle surface"
        )
    if f_in.ndim != 2 or f_in.shape[1] != 3:
        raise SurfaceError(f"surface faces must be triangles of shape (f, 3); got {f_in.shape}")
    if not np.issubdtype(f_in.dtype, np.integer) and (not np.all(np.isfinite(f_in)) or np.any(f_in != np.round(f_in))):
        raise SurfaceError("surface faces must hold integer vertex indices")
    f = f_in.astype(np.int64)
    bad = np.flatnonzero(np.any((f < 0) | (f >= len(v)), axis=1))
    if bad.size:
        raise SurfaceError(f"face {bad[0]} uses vertex {f[bad[0]].tolist()} but the surface has {len(v)} vertices")
    nonfinite = np.flatnonzero(~np.all(np.isfinite(v), axis=1))
    if nonfinite.size:
        raise SurfaceError(f"vertex {nonfinite[0]} has a non-finite coordinate {v[nonfinite[0]].tolist()}")
    return v, f


def _edge_faces(faces: NDArray[np.int64]) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Each undirected edge (sorted vertex pair) and how many faces use it."""
    edges = np.sort(faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
    unique, counts = np.unique(edges, axis=0, return_counts=True)
    return unique, counts


def repair_surface(
    vertices: ArrayLike, faces: ArrayLike, *, allow_self_intersections: bool = True
) -> tuple[TriangleSurface, SurfaceReport]:
    """The surface made safe to tetrahedralize, and the report of what was wrong and done.

    Raises :class:`SurfaceError` for what cannot be repaired safely, naming faces and vertices:
    no faces at all, indices out of range, non-finite coordinates, holes, non-manifold edges (and
    self-intersections when ``allow_self_intersections`` is False)."""
    import trimesh

    v, f = _as_arrays(vertices, faces)
    report = SurfaceReport(vertices=len(v), faces=len(f))
    diagonal = float(np.linalg.norm(np.ptp(v, axis=0))) or 1.0

    # Merge coincident vertices first: scanners and STL files repeat every vertex per face.
    # Coordinates are snapped to the tolerance's grid and equal cells merged.
    tolerance = MERGE_RELATIVE * diagonal
    keys = np.round((v - v.min(axis=0)) / tolerance).astype(np.int64)
    _, first, inverse = np.unique(keys, axis=0, return_index=True, return_inverse=True)
    # Keep the input's order: each merged vertex takes the place of its first occurrence.
    order = np.argsort(first)
    rank = np.empty_like(order)
    rank[order] = np.arange(order.size)
    used_before = np.unique(f).size
    f = rank[inverse.ravel()][f]
    report.merged_vertices = used_before - np.unique(f).size
    source = first[order]  # input index of each vertex kept
    v = v[source]

    area = 0.5 * np.linalg.norm(np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]]), axis=1)
    degenerate = (
        (f[:, 0] == f[:, 1])
        | (f[:, 1] == f[:, 2])
        | (f[:, 0] == f[:, 2])
        | (area <= DEGENERATE_RELATIVE_AREA * diagonal**2)
    )
    report.degenerate_faces = np.flatnonzero(degenerate).tolist()
    kept = np.flatnonzero(~degenerate)
    _, unique_rows = np.unique(np.sort(f[kept], axis=1), axis=0, return_index=True)
    duplicate = np.setdiff1d(np.arange(kept.size), unique_rows)
    report.duplicate_faces = sorted(kept[duplicate].tolist())
    original = np.sort(kept[unique_rows])  # input face index of each kept face
    f = f[original]
    if not len(f):
        raise SurfaceError(
            f"all {report.faces} faces are degenerate (zero area): there is no surface to tetrahedralize"
        )

    used = np.unique(f)
    report.unused_vertices = len(v) - used.size
    renumber = np.full(len(v), -1, dtype=np.int64)
    renumber[used] = np.arange(used.size)
    v, f = v[used], renumber[f]
    source = source[used]

    edges, counts = _edge_faces(f)
    nonmanifold = edges[counts > 2]
    if nonmanifold.size:
        a, b = source[nonmanifold[0]]
        users = [int(original[k]) for k in np.flatnonzero(np.sum(np.isin(f, nonmanifold[0]), axis=1) == 2)]
        raise SurfaceError(
            f"{len(nonmanifold)} edges are shared by more than two faces (non-manifold), e.g. the edge between "
            f"vertices {a} and {b}, used by faces {users[:NAMED_AT_MOST]}: the inside is undefined there; "
            "split the surface into closed parts or remesh it"
        )
    boundary = edges[counts == 1]
    if boundary.size:
        loop_vertices = np.unique(source[boundary])
        raise SurfaceError(
            f"the surface is not closed: {len(boundary)} edges border only one face (a hole), e.g. between vertices "
            f"{source[boundary[0, 0]]} and {source[boundary[0, 1]]}; the hole's rim has vertices "
            f"{loop_vertices[:NAMED_AT_MOST].tolist()}{' …' if loop_vertices.size > NAMED_AT_MOST else ''}. "
            "Close it in a modelling tool (Blender: Select → All by Trait → Non Manifold, then Fill) or with "
            "trimesh.repair.fill_holes"
        )

    mesh = trimesh.Trimesh(vertices=v, faces=f, process=False)
    before = mesh.faces.copy()
    trimesh.repair.fix_winding(mesh)  # type: ignore[no-untyped-call]
    report.flipped_faces = int(np.count_nonzero(np.any(mesh.faces != before, axis=1)))
    if not mesh.is_winding_consistent:
        raise SurfaceError(
            "the surface's winding cannot be made consistent (a one-sided surface such as a Möbius strip)"
        )
    components = trimesh.graph.connected_components(mesh.face_adjacency, nodes=np.arange(len(mesh.faces)))
    report.components = len(components)
    faces_out = np.asarray(mesh.faces, dtype=np.int64).copy()
    for component in components:
        # A closed component encloses positive volume when its faces wind outward.
        tri = v[faces_out[component]]
        if np.einsum("ij,ij->i", tri[:, 0], np.cross(tri[:, 1], tri[:, 2])).sum() < 0:
            faces_out[component] = faces_out[component][:, ::-1]
            report.turned_outward += 1
    surface = TriangleSurface(v, faces_out)

    from gelatina.collision import intersecting_triangles

    pairs = intersecting_triangles(surface.vertices, surface.faces)
    report.self_intersections = [(int(original[a]), int(original[b])) for a, b in pairs]
    if pairs.size and not allow_self_intersections:
        raise SurfaceError(
            f"the surface intersects itself: {report.warnings[-1]}; TetGen needs a surface that does not, "
            "fTetWild (the default backend) resolves it"
        )
    return surface, report
