"""USD (usd-core): one mesh prim per body under /World, with time-sampled points at the
recording's frame rate (time code k is frame k), Z up, metres."""

from __future__ import annotations

import re
from pathlib import Path

from gelatina.export import require
from gelatina.export.surfaces import body_surfaces
from gelatina.recording import Recording

__all__ = ["prim_name", "write"]


def prim_name(name: str) -> str:
    """A valid USD prim name for a body name."""
    clean = re.sub(r"[^A-Za-z0-9_]", "_", name)
    return clean if clean and not clean[0].isdigit() else f"_{clean}"


def write(recording: Recording, path: Path) -> list[Path]:
    """Writes a .usd/.usda/.usdc stage."""
    require("pxr", "usd-core")
    from pxr import Gf, Usd, UsdGeom, Vt

    path.parent.mkdir(parents=True, exist_ok=True)
    stage = Usd.Stage.CreateNew(str(path))
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.z)
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    stage.SetTimeCodesPerSecond(recording.fps)
    stage.SetFramesPerSecond(recording.fps)
    stage.SetStartTimeCode(0)
    stage.SetEndTimeCode(recording.frame_count - 1)
    world = UsdGeom.Xform.Define(stage, "/World")
    stage.SetDefaultPrim(world.GetPrim())
    for s in body_surfaces(recording):
        mesh = UsdGeom.Mesh.Define(stage, f"/World/{prim_name(s.name)}")
        mesh.CreateFaceVertexCountsAttr(Vt.IntArray([3] * len(s.faces)))
        mesh.CreateFaceVertexIndicesAttr(Vt.IntArray(s.faces.ravel().tolist()))
        mesh.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
        mesh.CreateOrientationAttr(UsdGeom.Tokens.rightHanded)
        points = mesh.CreatePointsAttr()
        positions = s.positions(recording)
        for k in range(recording.frame_count):
            points.Set(Vt.Vec3fArray.FromNumpy(positions[k].astype("float32")), Usd.TimeCode(k))
        lo, hi = positions.min(axis=(0, 1)), positions.max(axis=(0, 1))
        mesh.CreateExtentAttr(Vt.Vec3fArray([Gf.Vec3f(*map(float, lo)), Gf.Vec3f(*map(float, hi))]))
        mesh.GetPrim().SetCustomDataByKey("gelatina:body", s.name)
    stage.GetRootLayer().Save()
    return [path]
