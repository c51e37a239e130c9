"""A content-addressed cache of tetrahedralized surfaces.

fTetWild takes seconds to minutes and does not give the same mesh twice, so a scene file that
tetrahedralizes a surface stores the result under a key made of the surface file's bytes, the
options and the tetrahedralizer's version: a rerun reads the same tets back, and any change of
the input or the options makes a new entry. Entries are ``.npz`` files (exact float64), written
to a temporary name and renamed, so a killed run never leaves a half-written entry.
"""

from __future__ import annotations

import hashlib
import json
import os
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from typing import Any

import numpy as np

from gelatina.mesh.surface_check import SurfaceReport
from gelatina.mesh.tet_mesh import TetMesh, TriangleSurface

__all__ = ["CACHE_DIRECTORY", "CACHE_FORMAT", "cache_key", "read_cached", "write_cached"]

#: The folder beside a scene file that holds its cache.
CACHE_DIRECTORY = ".gelatina-cache"
#: Bumped when the entries' layout changes (old entries are then ignored).
CACHE_FORMAT = 1
#: Hex digits of the key kept in the file name.
KEY_DIGITS = 16


def _package_version(package: str) -> str:
    try:
        return version(package)
    except PackageNotFoundError:
        return "absent"


def cache_key(source: bytes, options: dict[str, Any]) -> str:
    """The entry's key: SHA-256 of the input bytes, the options and the backend's version."""
    backend = str(options.get("backend", "ftetwild"))
    package = {"ftetwild": "pytetwild", "tetgen": "tetgen"}.get(backend, backend)
    meta = json.dumps(
        {"format": CACHE_FORMAT, "options": options, "backend_version": _package_version(package)}, sort_keys=True
    )
    return hashlib.sha256(source + b"\0" + meta.encode()).hexdigest()[:KEY_DIGITS]


def entry_path(folder: Path, stem: str, key: str) -> Path:
    return folder / f"{stem}-{key}.npz"


def read_cached(path: Path) -> TetMesh | None:
    """The cached mesh, or None when there is no usable entry."""
    if not path.is_file():
        return None
    try:
        with np.load(path, allow_pickle=False) as data:
            surface = TriangleSurface(data["surface_vertices"], data["surface_faces"].astype(np.int64))
            mesh = TetMesh(data["vertices"], data["tets"], source_surface=surface)
            mesh.surface_report = SurfaceReport(**json.loads(str(data["report"])))
            return mesh
    except (OSError, ValueError, KeyError, TypeError):
        return None  # a damaged or foreign entry is rebuilt


def write_cached(path: Path, mesh: TetMesh) -> None:
    assert mesh.source_surface is not None
    path.parent.mkdir(parents=True, exist_ok=True)
    report = mesh.surface_report or SurfaceReport()
    partial = path.with_suffix(f".{os.getpid()}.partial.npz")
    np.savez(
        partial,
        vertices=mesh.vertices,
        tets=mesh.tets,
        surface_vertices=mesh.source_surface.vertices,
        surface_faces=mesh.source_surface.faces,
        report=json.dumps(report.__dict__),
    )
    partial.replace(path)
