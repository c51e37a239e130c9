"""Per-body surface meshes of a recording, with local vertex numbering."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from gelatina.recording import Recording

__all__ = ["BodySurface", "body_surfaces"]


@dataclass(frozen=True)
class BodySurface:
    """The boundary of one body: its surface vertices (global indices) and triangles over them."""

    name: str
    #: Global indices of the body's surface vertices, (s,).
    vertices: NDArray[np.int64]
    #: Outward triangles in local indices into `vertices`, (f, 3).
    faces: NDArray[np.int64]

    def positions(self, recording: Recording) -> NDArray[np.float64]:
        """Surface vertex positions at every frame [m], (F, s, 3)."""
        return recording.positions[:, self.vertices]


def body_surfaces(recording: Recording) -> list[BodySurface]:
    """Splits the recording's surface by body."""
    faces = recording.surface_faces
    out = []
    for b in recording.bodies:
        inside = (faces[:, 0] >= b.vertex_start) & (faces[:, 0] < b.vertex_start + b.vertex_count)
        body_faces = faces[inside]
        used, local = np.unique(body_faces, return_inverse=True)
        out.append(BodySurface(b.name, used.astype(np.int64), local.reshape(-1, 3).astype(np.int64)))
    return out
