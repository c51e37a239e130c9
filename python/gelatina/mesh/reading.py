"""Reading meshes from files: tet meshes as they are, triangle surfaces tetrahedralized on request.

Tet meshes come from anything meshio reads (.msh, .vtu, .vtk, .mesh, TetGen .node/.ele …) and
from USD TetMesh prims; surfaces from .obj, .stl, .ply, .off and the other triangle formats.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from gelatina.errors import GelatinaError
from gelatina.mesh.cache import cache_key, entry_path, read_cached, write_cached
from gelatina.mesh.tet_mesh import TET_CELL_TYPES, TetMesh, TriangleSurface, read_tet_file
from gelatina.mesh.tetrahedralize import TetrahedralizeOptions, tetrahedralize
from gelatina.mesh.usd import USD_SUFFIXES, read_usd_tet_meshes

__all__ = ["load", "read_surface"]

#: Polygon cell types split into triangles (fans), as meshio names them.
POLYGON_CELL_TYPES = ("triangle", "quad", "polygon")


def read_mesh_file(path: Path) -> Any:
    import meshio

    if not path.is_file():
        raise GelatinaError(f"{path}: no such mesh file")
    if path.stat().st_size == 0:
        raise GelatinaError(f"{path}: the file is empty")
    try:
        return meshio.read(path)
    except (Exception, SystemExit) as e:  # meshio raises many kinds of errors, and exits on unknown formats
        raise GelatinaError(f"{path}: cannot read as a mesh ({type(e).__name__}: {e})") from e


def _triangles(mesh: Any) -> NDArray[np.int64]:
    """Every polygon cell as triangles (a fan from its first vertex)."""
    out: list[NDArray[np.int64]] = []
    for c in mesh.cells:
        if c.type in POLYGON_CELL_TYPES or c.type.startswith("polygon"):
            cells = np.asarray(c.data, dtype=np.int64)
            out.extend(cells[:, [0, k, k + 1]] for k in range(1, cells.shape[1] - 1))
    return np.concatenate(out) if out else np.zeros((0, 3), dtype=np.int64)


def read_surface(path: str | Path) -> TriangleSurface:
    """The triangles of a surface file (polygons split into fans), unchecked."""
    p = Path(path)
    m = read_mesh_file(p)
    return TriangleSurface(np.asarray(m.points[:, :3], dtype=np.float64), _triangles(m))


def load(
    path: str | Path,
    *,
    tetrahedralize: dict[str, Any] | bool | None = None,
    cache: str | Path | None = None,
    prim: str | None = None,
) -> TetMesh:
    """Reads a tet mesh, or tetrahedralizes a surface mesh.

    A file with linear tetrahedra is read as it is (with its cell tags in ``cell_data``). A USD
    stage gives its TetMesh prim: the one at path ``prim``, or the only one. A triangle surface (OBJ, STL, PLY, …) needs
    ``tetrahedralize``: True for the defaults or a dict of :func:`gelatina.mesh.tetrahedralize`'s
    options (``edge_length``, ``max_volume``, ``epsilon``, ``backend``); the surface is checked
    and repaired first, and becomes the mesh's ``source_surface`` (a body's render surface).
    With ``cache`` (a folder), the result is kept there by the file's content and the options,
    and read back on the next call instead of tetrahedralizing again."""
    p = Path(path)
    if p.suffix.lower() in USD_SUFFIXES:
        if tetrahedralize:
            raise GelatinaError(f"{p}: USD stages are read for their TetMesh prims; tetrahedralize applies to surfaces")
        if not p.is_file():
            raise GelatinaError(f"{p}: no such mesh file")
        meshes = read_usd_tet_meshes(p)
        if prim is not None:
            if prim not in meshes:
                found = ", ".join(meshes) or "none"
                raise GelatinaError(f"{p}: has no TetMesh prim at {prim}; its TetMesh prims are {found}")
            return meshes[prim]
        if len(meshes) != 1:
            found = ", ".join(meshes) or "none"
            raise GelatinaError(
                f'{p}: holds {len(meshes)} TetMesh prims ({found}); choose one with prim="/path" '
                "(in a scene file, mesh = { file = ..., prim = ... })"
            )
        return next(iter(meshes.values()))
    if prim is not None:
        raise GelatinaError(f"{p}: prim applies to USD stages (.usd, .usda, .usdc, .usdz)")
    m = read_mesh_file(p)
    if any(c.type in TET_CELL_TYPES for c in m.cells):
        if tetrahedralize:
            raise GelatinaError(f"{p}: is already a tet mesh; tetrahedralize applies to surface meshes")
        return read_tet_file(p, m)
    triangles = _triangles(m)
    if tetrahedralize is None or tetrahedralize is False:
        if not len(triangles):
            kinds = sorted({c.type for c in m.cells})
            raise GelatinaError(
                f"{p}: holds no tetrahedra and no surface triangles (cell types: {', '.join(kinds) or 'none'}; "
                f"{len(m.points)} points): give a tet mesh or a closed triangle surface"
            )
        raise GelatinaError(
            f"{p}: is a surface mesh ({len(triangles)} triangles, no tetrahedra): tetrahedralize it — in Python "
            f"gel.mesh.load({str(p)!r}, tetrahedralize={{'edge_length': L}}), in a scene file "
            f'mesh = {{ file = "{p.name}", tetrahedralize = {{ edge_length = L }} }}, or once with '
            f"`gelatina mesh {p} -o {p.with_suffix('.msh').name} --report`"
        )
    options = TetrahedralizeOptions.from_mapping({} if tetrahedralize is True else dict(tetrahedralize))
    points = np.asarray(m.points[:, :3], dtype=np.float64)
    if cache is None:
        return _tetrahedralize(p, points, triangles, options)
    entry = entry_path(Path(cache), p.stem, cache_key(p.read_bytes(), options.as_dict()))
    cached = read_cached(entry)
    if cached is not None:
        return cached
    mesh = _tetrahedralize(p, points, triangles, options)
    write_cached(entry, mesh)
    return mesh


def _tetrahedralize(
    path: Path, points: NDArray[np.float64], triangles: NDArray[np.int64], options: TetrahedralizeOptions
) -> TetMesh:
    try:
        return tetrahedralize(
            points,
            triangles,
            edge_length=options.edge_length,
            epsilon=options.epsilon,
            backend=options.backend,
            label=str(path),
        )
    except GelatinaError as e:
        raise type(e)(f"{path}: {e}") from None
