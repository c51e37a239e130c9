"""USD (usd-core): per body under /World, a Mesh prim of its render surface (or its simulation
surface) and a TetMesh prim of its tets (``<body>_volume``, with its boundary faces), with
time-sampled points, velocities (motion blur) and extents at the recording's frame rate (time
code k is frame k), Z up, metres. When the recording holds strain energy density, the surface
carries it as a displayColor primvar (the viewer's log ramp) and the TetMesh as a per-tet
``primvars:strainEnergyDensity`` [J/m³].

Velocities are the recording's where it stored them, else central differences of the frames
(one-sided at the ends), mapped to render vertices through the same weights as positions.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from gelatina.export import require
from gelatina.export.surfaces import body_surfaces
from gelatina.recording import Recording
from gelatina.viewer.colouring import EnergyColouring

__all__ = ["VOLUME_SUFFIX", "prim_name", "write"]

#: A body's TetMesh prim is named after it with this suffix.
VOLUME_SUFFIX = "_volume"


def prim_name(name: str) -> str:
    """A valid USD prim name for a body name."""
    clean = re.sub(r"[^A-Za-z0-9_]", "_", name)
    return clean if clean and not clean[0].isdigit() else f"_{clean}"


def frame_velocities(recording: Recording) -> NDArray[np.float64]:
    """Vertex velocities at every frame [m/s], (F, n, 3): stored, or differenced from positions."""
    if recording.velocities is not None:
        return recording.velocities
    x, t = recording.positions, recording.times
    if len(t) < 2:
        return np.zeros_like(x)
    return np.gradient(x, t, axis=0)


def _vec3f_array(vt: Any, a: NDArray[np.float64]) -> Any:
    return vt.Vec3fArray.FromNumpy(np.ascontiguousarray(a, dtype=np.float32))


def _extent(gf: Any, vt: Any, x: NDArray[np.float64]) -> Any:
    lo, hi = x.min(axis=0), x.max(axis=0)
    return vt.Vec3fArray([gf.Vec3f(*map(float, lo)), gf.Vec3f(*map(float, hi))])


def write(recording: Recording, path: Path, *, surface: str = "render", volumes: bool = True) -> list[Path]:
    """Writes a .usd/.usda/.usdc stage."""
    require("pxr", "usd-core")
    from pxr import Gf, Sdf, Usd, UsdGeom, Vt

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
    frames = recording.frame_count
    velocities = frame_velocities(recording)
    density = recording.energy_density
    render = recording.render
    for i, s in enumerate(body_surfaces(recording, surface)):
        b = recording.bodies[i]
        mesh = UsdGeom.Mesh.Define(stage, f"/World/{prim_name(s.name)}")
        mesh.CreateFaceVertexCountsAttr(Vt.IntArray([3] * len(s.faces)))
        mesh.CreateFaceVertexIndicesAttr(Vt.IntArray(s.faces.ravel().tolist()))
        mesh.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
        mesh.CreateOrientationAttr(UsdGeom.Tokens.rightHanded)
        if s.embedded:
            v0, nv = int(render.body_vertex_start[i]), int(render.body_vertex_count[i])
            vertices, weights = render.vertices[v0 : v0 + nv], render.weights[v0 : v0 + nv]
        else:
            assert s.vertices is not None
            vertices, weights = s.vertices[:, None], np.ones((len(s.vertices), 1))
        surface_velocity = np.einsum("rk,frkc->frc", weights, velocities[:, vertices])
        colouring = EnergyColouring(recording.tets, vertices, density, weights) if density is not None else None
        points, vel, extent = mesh.CreatePointsAttr(), mesh.CreateVelocitiesAttr(), mesh.CreateExtentAttr()
        colour = mesh.CreateDisplayColorPrimvar(UsdGeom.Tokens.vertex) if colouring is not None else None
        for k in range(frames):
            code = Usd.TimeCode(k)
            points.Set(_vec3f_array(Vt, s.positions[k]), code)
            vel.Set(_vec3f_array(Vt, surface_velocity[k]), code)
            extent.Set(_extent(Gf, Vt, s.positions[k]), code)
            if colour is not None and colouring is not None:
                colour.Set(_vec3f_array(Vt, colouring.colours(k) / 255.0), code)
        mesh.GetPrim().SetCustomDataByKey("gelatina:body", s.name)
        if not volumes:
            continue
        tet = UsdGeom.TetMesh.Define(stage, f"/World/{prim_name(s.name)}{VOLUME_SUFFIX}")
        local = recording.tets[b.tet_start : b.tet_start + b.tet_count] - b.vertex_start
        tet.CreateTetVertexIndicesAttr(Vt.Vec4iArray.FromNumpy(np.ascontiguousarray(local, dtype=np.int32)))
        faces = recording.surface_faces
        inside = (faces[:, 0] >= b.vertex_start) & (faces[:, 0] < b.vertex_start + b.vertex_count)
        tet.CreateSurfaceFaceVertexIndicesAttr(
            Vt.Vec3iArray.FromNumpy(np.ascontiguousarray(faces[inside] - b.vertex_start, dtype=np.int32))
        )
        tet.CreateOrientationAttr(UsdGeom.Tokens.rightHanded)
        span = slice(b.vertex_start, b.vertex_start + b.vertex_count)
        tpoints, tvel, textent = tet.CreatePointsAttr(), tet.CreateVelocitiesAttr(), tet.CreateExtentAttr()
        energy = None
        if density is not None:
            energy = UsdGeom.PrimvarsAPI(tet.GetPrim()).CreatePrimvar(
                "strainEnergyDensity", Sdf.ValueTypeNames.FloatArray, UsdGeom.Tokens.uniform
            )
        for k in range(frames):
            code = Usd.TimeCode(k)
            x = recording.positions[k, span]
            tpoints.Set(_vec3f_array(Vt, x), code)
            tvel.Set(_vec3f_array(Vt, velocities[k, span]), code)
            textent.Set(_extent(Gf, Vt, x), code)
            if energy is not None and density is not None:
                energy.Set(
                    Vt.FloatArray.FromNumpy(np.ascontiguousarray(density[k, b.tet_start : b.tet_start + b.tet_count])),
                    code,
                )
        tet.GetPrim().SetCustomDataByKey("gelatina:body", s.name)
    stage.GetRootLayer().Save()
    return [path]
