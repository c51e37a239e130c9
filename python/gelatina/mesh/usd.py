"""Tet meshes from USD: ``UsdGeom.TetMesh`` prims (usd-core), read at their first time sample
or their default value, in world space."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from gelatina.errors import GelatinaError
from gelatina.mesh.tet_mesh import TetMesh

__all__ = ["USD_SUFFIXES", "read_usd_tet_meshes"]

#: File name endings read as USD stages.
USD_SUFFIXES = (".usd", ".usda", ".usdc", ".usdz")


def read_usd_tet_meshes(path: Path) -> dict[str, TetMesh]:
    """Every TetMesh prim of the stage at `path`: prim path → mesh (world coordinates)."""
    from gelatina.export import require

    require("pxr", "usd-core")
    from pxr import Usd, UsdGeom

    stage = Usd.Stage.Open(str(path))
    if stage is None:
        raise GelatinaError(f"{path}: cannot open as a USD stage")
    meters = UsdGeom.GetStageMetersPerUnit(stage)
    out: dict[str, TetMesh] = {}
    for prim in stage.Traverse():
        if not prim.IsA(UsdGeom.TetMesh):
            continue
        tet_mesh = UsdGeom.TetMesh(prim)
        points_attr = tet_mesh.GetPointsAttr()
        samples = points_attr.GetTimeSamples()
        time = Usd.TimeCode(samples[0]) if samples else Usd.TimeCode.Default()
        points = np.asarray(points_attr.Get(time), dtype=np.float64)
        tets = np.asarray(tet_mesh.GetTetVertexIndicesAttr().Get(time), dtype=np.int64).reshape(-1, 4)
        world = np.asarray(UsdGeom.Xformable(prim).ComputeLocalToWorldTransform(time), dtype=np.float64)
        # USD matrices act on row vectors: x_world = [x, 1] M.
        x = (np.c_[points, np.ones(len(points))] @ world)[:, :3] * meters
        try:
            out[str(prim.GetPath())] = TetMesh(x, tets)
        except GelatinaError as e:
            raise GelatinaError(f"{path}: TetMesh prim {prim.GetPath()}: {e}") from None
    return out
