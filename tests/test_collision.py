"""Narrow-phase continuous collision detection: the CCD benchmark of Wang et al. 2021 with zero
missed collisions, hand-made edge cases, and the benchmark reader's errors."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import gelatina as gel
from conftest import shared_data

TRI = [[-1.0, -1.0, 0.0], [1.0, -1.0, 0.0], [0.0, 1.0, 0.0]]


def test_the_whole_benchmark_has_no_false_negatives() -> None:
    data = gel.collision.read_benchmark(shared_data("ccd", "wang2021"))
    assert sum(len(q) for q, _ in data.values()) > 4800  # about 5,400 queries, 10 scenes
    for kind, (q, truth) in data.items():
        hit, toi = (gel.collision.ccd_vertex_face if kind == "vertex-face" else gel.collision.ccd_edge_edge)(q)
        missed = np.flatnonzero(truth & ~hit)
        false_positives = int(np.sum(~truth & hit))
        print(f"{kind}: {len(q)} queries, {int(truth.sum())} collisions, 0 missed, {false_positives} false positives")
        assert missed.size == 0, f"{kind}: missed queries {missed[:10].tolist()}"
        assert np.all((toi[hit] >= 0) & (toi[hit] <= 1)) and np.all(np.isnan(toi[~hit]))


def vf(
    p0: list[float], p1: list[float], tri0: list[list[float]] = TRI, tri1: list[list[float]] | None = None
) -> np.ndarray:
    return np.array([[p0, *tri0, p1, *(tri1 or tri0)]], dtype=float)


def test_hand_made_cases() -> None:
    ccd_vf, ccd_ee = gel.collision.ccd_vertex_face, gel.collision.ccd_edge_edge
    # A vertex exactly on the face at t = 1 (touching counts).
    assert ccd_vf(vf([0.2, 0.1, 1.0], [0.2, 0.1, 0.0]))[0][0]
    # The vertex crosses the plane outside the triangle: no hit.
    assert not ccd_vf(vf([3.0, 0.1, 1.0], [3.0, 0.1, -1.0]))[0][0]
    # Degenerate motion: nothing moves, a zero-area (collinear) triangle.
    line = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [2.0, 0.0, 0.0]]
    assert not ccd_vf(vf([0.5, 1.0, 0.0], [0.5, 1.0, 0.0], line))[0][0]
    assert ccd_vf(vf([0.5, 1.0, 0.0], [0.5, -1.0, 0.0], line))[0][0]
    # Near misses: 1e-6 above the face at its closest; a hit only with min_distance beyond that.
    q = vf([0.2, 0.1, 1.0], [0.2, 0.1, 1e-6])
    assert not ccd_vf(q)[0][0]
    hit, toi = ccd_vf(q, min_distance=1e-5)
    assert hit[0] and toi[0] < 1.0
    # Parallel edges closing to contact at t = 1; parallel edges that stay apart.
    ee = np.array([[[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0], [0, 0, 0], [1, 0, 0], [0.5, 0, 0], [1.5, 0, 0]]], float)
    assert ccd_ee(ee)[0][0]
    ee[0, 6:, 1] = 1e-3
    assert not ccd_ee(ee)[0][0]
    # Crossing edges: the time of impact is at (and never after) the crossing.
    ee = np.array(
        [[[-1, 0, 1], [1, 0, 1], [0, -1, 0], [0, 1, 0], [-1, 0, -1], [1, 0, -1], [0, -1, 0], [0, 1, 0]]], float
    )
    hit, toi = ccd_ee(ee)
    assert hit[0] and 0.5 - 1e-9 < toi[0] <= 0.5


def test_bad_queries_and_files_are_reported(tmp_path: Path) -> None:
    with pytest.raises(gel.GelatinaError, match=r"shape \(k, 8, 3\)"):
        gel.collision.ccd_vertex_face(np.zeros((2, 7, 3)))
    q = vf([0, 0, 1], [0, 0, -1])
    q[0, 3, 1] = np.nan
    with pytest.raises(gel.GelatinaError, match="query 0 has a non-finite coordinate"):
        gel.collision.ccd_vertex_face(q)
    with pytest.raises(gel.GelatinaError, match="min_distance"):
        gel.collision.ccd_edge_edge(np.zeros((1, 8, 3)), min_distance=-1.0)
    bad = tmp_path / "q.csv"
    bad.write_text("1,1,0,1,0,1,0\n" * 7)
    with pytest.raises(gel.GelatinaError, match="not a multiple of 8"):
        gel.collision.read_queries(bad)
    bad.write_text("1,1,0,1,0,1,0\n" * 7 + "1,1,0,1,0,1\n")
    with pytest.raises(gel.GelatinaError, match=r"q.csv:8: expected 7 columns"):
        gel.collision.read_queries(bad)
    bad.write_text("1,1,0,1,0,1,0\n" * 7 + "1,1,0,1,0,1,1\n")
    with pytest.raises(gel.GelatinaError, match=r"query 0 .* mixes truth values"):
        gel.collision.read_queries(bad)
    with pytest.raises(gel.GelatinaError, match="cannot read"):
        gel.collision.read_queries(tmp_path / "missing.csv")
