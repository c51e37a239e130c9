"""Continuous collision detection on its own: batched narrow-phase queries, and a reader for the
CCD benchmark of Wang et al. 2021 (``../shared/data/ccd/wang2021``).

A query is (8, 3): four points at t = 0, then the same four at t = 1, moving linearly —
vertex–face: the vertex, then the face's corners; edge–edge: one edge's ends, then the other's.
The method is conservative (no collision is missed): pairs that come within ``min_distance``
(and, whatever it is, within 1e-12 of the coordinates' size, above rounding error) count as
hitting, and the time of impact reported is no later than the first contact.

>>> import numpy as np, gelatina as gel
>>> tri = [[-1, -1, 0], [1, -1, 0], [0, 1, 0]]
>>> q = np.array([[[0, 0, 1], *tri, [0, 0, -1], *tri]], float)
>>> hit, toi = gel.collision.ccd_vertex_face(q)
>>> bool(hit[0]), round(float(toi[0]), 6)
(True, 0.5)
"""

from __future__ import annotations

import csv
from fractions import Fraction
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

from gelatina import _core
from gelatina.errors import GelatinaError

__all__ = [
    "BENCHMARK_KINDS",
    "ccd_edge_edge",
    "ccd_vertex_face",
    "intersecting_triangles",
    "read_benchmark",
    "read_queries",
]

#: The benchmark's query kinds, as its folders name them.
BENCHMARK_KINDS = ("vertex-face", "edge-edge")


def _queries(q: ArrayLike) -> NDArray[np.float64]:
    try:
        a = np.ascontiguousarray(q, dtype=np.float64)
    except (TypeError, ValueError, OverflowError):
        raise GelatinaError(f"queries must be a (k, 8, 3) array of numbers [m]; got {type(q).__name__}") from None
    if a.ndim == 2:
        a = a[None]
    if a.ndim != 3 or a.shape[1:] != (8, 3):
        raise GelatinaError(f"queries must have shape (k, 8, 3); got {a.shape}")
    return a


def ccd_vertex_face(q: ArrayLike, *, min_distance: float = 0.0) -> tuple[NDArray[np.bool_], NDArray[np.float64]]:
    """Vertex–face queries (k, 8, 3) → (hit (k,), time of impact in [0, 1] (k,), NaN for no hit)."""
    return _core.ccd_batch("vertex-face", _queries(q), float(min_distance))


def ccd_edge_edge(q: ArrayLike, *, min_distance: float = 0.0) -> tuple[NDArray[np.bool_], NDArray[np.float64]]:
    """Edge–edge queries (k, 8, 3) → (hit (k,), time of impact in [0, 1] (k,), NaN for no hit)."""
    return _core.ccd_batch("edge-edge", _queries(q), float(min_distance))


def intersecting_triangles(
    points: ArrayLike, triangles: ArrayLike, groups: ArrayLike | None = None, *, between_groups_only: bool = False
) -> NDArray[np.int64]:
    """Pairs (i, j), i < j, of ``triangles`` (m, 3) over ``points`` (n, 3) that intersect, by an
    exact test (Shewchuk's orientation predicates; touching counts as intersecting). Pairs that
    share a vertex are skipped (neighbours touch by construction). ``groups`` (m,) labels each
    triangle's surface (for instance its body); with ``between_groups_only`` triangles of one
    group are not checked against each other. Returns (k, 2)."""
    p = np.ascontiguousarray(points, dtype=np.float64)
    t = np.ascontiguousarray(triangles, dtype=np.int64)
    if p.ndim != 2 or p.shape[1] != 3 or t.ndim != 2 or t.shape[1] != 3:
        raise GelatinaError(f"points must be (n, 3) and triangles (m, 3); got {p.shape} and {t.shape}")
    g = [0] * len(t) if groups is None else [int(x) for x in np.asarray(groups).ravel()]
    pairs = _core.intersecting_triangles(p, t, g, between_groups_only)
    return np.array(pairs, dtype=np.int64).reshape(-1, 2)


def read_queries(path: str | Path) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """Reads a benchmark CSV: rows ``x_num,x_den,y_num,y_den,z_num,z_den,truth``, 8 rows per
    query. Returns (queries (k, 8, 3), truth (k,)). Coordinates are exact rationals; they are
    converted with correct rounding (they are exact doubles in the benchmark)."""
    p = Path(path)
    try:
        with p.open(newline="") as f:
            rows = list(csv.reader(f))
    except OSError as e:
        raise GelatinaError(f"{p}: cannot read the query file ({e})") from None
    if len(rows) % 8:
        raise GelatinaError(f"{p}: {len(rows)} rows is not a multiple of 8 (8 rows per query)")
    coords = np.empty((len(rows), 3))
    truth = np.empty(len(rows), dtype=bool)
    for i, row in enumerate(rows):
        if len(row) != 7:
            raise GelatinaError(
                f"{p}:{i + 1}: expected 7 columns (x_num,x_den,y_num,y_den,z_num,z_den,truth); got {len(row)}"
            )
        try:
            nums = [int(c) for c in row]
        except ValueError:
            raise GelatinaError(f"{p}:{i + 1}: expected integers; got {row!r}") from None
        if 0 in nums[1:6:2] or nums[6] not in (0, 1):
            raise GelatinaError(f"{p}:{i + 1}: denominators must be non-zero and truth 0 or 1; got {row!r}")
        coords[i] = [float(Fraction(nums[2 * k], nums[2 * k + 1])) for k in range(3)]
        truth[i] = bool(nums[6])
    q = coords.reshape(-1, 8, 3)
    t = truth.reshape(-1, 8)
    bad = np.flatnonzero(t.min(axis=1) != t.max(axis=1))
    if bad.size:
        raise GelatinaError(
            f"{p}: query {int(bad[0])} (rows {8 * int(bad[0]) + 1}–{8 * int(bad[0]) + 8}) mixes truth values"
        )
    return q, t[:, 0].copy()


def read_benchmark(root: str | Path) -> dict[str, tuple[NDArray[np.float64], NDArray[np.bool_]]]:
    """Every query of a benchmark folder laid out as ``<scene>/{vertex-face,edge-edge}/*.csv``,
    in sorted file order: kind -> (queries (k, 8, 3), truth (k,))."""
    base = Path(root)
    out = {}
    for kind in BENCHMARK_KINDS:
        files = sorted(base.glob(f"*/{kind}/*.csv"))
        if not files:
            raise GelatinaError(f"{base}: no {kind} query files (expected <scene>/{kind}/*.csv)")
        parts = [read_queries(f) for f in files]
        out[kind] = (np.concatenate([p[0] for p in parts]), np.concatenate([p[1] for p in parts]))
    return out
