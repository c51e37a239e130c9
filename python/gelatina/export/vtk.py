"""VTK for ParaView: one .vtu per frame of the tets (with each tet's body, material and strain
energy density), one .vtu per frame of the bodies' render surfaces (part 1; the simulation
surfaces with ``surface="simulation"``), and a .pvd collection that gives each file its time."""

from __future__ import annotations

from pathlib import Path
from xml.sax.saxutils import quoteattr

import meshio
import numpy as np

from gelatina.export.surfaces import body_surfaces
from gelatina.recording import Recording

__all__ = ["write"]


def write(recording: Recording, path: Path, *, surface: str = "render") -> list[Path]:
    """Writes ``path`` (a .pvd), ``<stem>_NNNN.vtu`` (tets) and ``<stem>_surface_NNNN.vtu``
    beside it."""
    path = path.with_suffix(".pvd")
    path.parent.mkdir(parents=True, exist_ok=True)
    written = []
    entries = []
    body_id = np.zeros(recording.tets.shape[0], dtype=np.int32)
    for i, b in enumerate(recording.bodies):
        body_id[b.tet_start : b.tet_start + b.tet_count] = i
    surfaces = body_surfaces(recording, surface)
    offsets = np.cumsum([0] + [s.positions.shape[1] for s in surfaces])
    surface_faces = np.concatenate([s.faces + o for s, o in zip(surfaces, offsets, strict=False)])
    surface_body = np.concatenate([np.full(len(s.faces), i, np.int32) for i, s in enumerate(surfaces)])
    for k in range(recording.frame_count):
        vtu = path.with_name(f"{path.stem}_{k:04d}.vtu")
        cell_data = {"body": [body_id], "material": [recording.tet_material.astype(np.int32)]}
        if recording.energy_density is not None:
            cell_data["strain_energy_density"] = [recording.energy_density[k]]
        meshio.write(vtu, meshio.Mesh(recording.positions[k], [("tetra", recording.tets)], cell_data=cell_data))
        entries.append(f'    <DataSet timestep="{recording.times[k]:.9g}" part="0" file={quoteattr(vtu.name)}/>')
        written.append(vtu)
        shell = path.with_name(f"{path.stem}_surface_{k:04d}.vtu")
        points = np.concatenate([s.positions[k] for s in surfaces])
        meshio.write(shell, meshio.Mesh(points, [("triangle", surface_faces)], cell_data={"body": [surface_body]}))
        entries.append(f'    <DataSet timestep="{recording.times[k]:.9g}" part="1" file={quoteattr(shell.name)}/>')
        written.append(shell)
    path.write_text(
        '<?xml version="1.0"?>\n<VTKFile type="Collection" version="0.1">\n  <Collection>\n'
        + "\n".join(entries)
        + "\n  </Collection>\n</VTKFile>\n"
    )
    return [path, *written]
