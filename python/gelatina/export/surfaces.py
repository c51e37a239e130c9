"""Per-body surface meshes of a recording, with local vertex numbering: each body's render
surface (its own, carried by the tets, or else its simulation surface), or its simulation
surface on request."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from gelatina.errors import GelatinaError
from gelatina.recording import Recording

__all__ = ["SURFACE_CHOICES", "BodySurface", "body_surfaces"]

#: Which surface exporters and the viewer show: the render surface (the default) or the
#: simulation mesh's boundary.
SURFACE_CHOICES = ("render", "simulation")


@dataclass(frozen=True)
class BodySurface:
    """The surface of one body: triangles over its own vertices, and their positions."""

    name: str
    #: Outward triangles in local indices, (f, 3).
    faces: NDArray[np.int64]
    #: Vertex positions at every frame [m], (F, s, 3).
    positions: NDArray[np.float64]
    #: The global mesh vertex of each surface vertex when the surface is the simulation
    #: surface, (s,); None for an embedded render surface.
    vertices: NDArray[np.int64] | None
    #: Whether this is a render surface carried by the tets.
    embedded: bool = False


def body_surfaces(recording: Recording, surface: str = "render") -> list[BodySurface]:
    """Splits the recording's surfaces by body: render surfaces (``surface="render"``, where a
    body has none its simulation surface) or the simulation surfaces (``"simulation"``)."""
    if surface not in SURFACE_CHOICES:
        raise GelatinaError(f"surface = {surface!r} is invalid: use one of {', '.join(map(repr, SURFACE_CHOICES))}")
    render = recording.render
    out = []
    for i, b in enumerate(recording.bodies):
        if surface == "render" and render.embedded[i]:
            v0, nv = int(render.body_vertex_start[i]), int(render.body_vertex_count[i])
            f0, nf = int(render.body_face_start[i]), int(render.body_face_count[i])
            positions = recording.render_positions[:, v0 : v0 + nv]
            out.append(BodySurface(b.name, render.faces[f0 : f0 + nf] - v0, positions, None, embedded=True))
            continue
        faces = recording.surface_faces
        inside = (faces[:, 0] >= b.vertex_start) & (faces[:, 0] < b.vertex_start + b.vertex_count)
        used, local = np.unique(faces[inside], return_inverse=True)
        used = used.astype(np.int64)
        out.append(BodySurface(b.name, local.reshape(-1, 3).astype(np.int64), recording.positions[:, used], used))
    return out
