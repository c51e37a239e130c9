"""VTK for ParaView: one .vtu per frame (tets, with per-tet strain energy density) and a .pvd
collection that gives each file its time."""

from __future__ import annotations

from pathlib import Path
from xml.sax.saxutils import quoteattr

import meshio
import numpy as np

from gelatina.recording import Recording

__all__ = ["write"]


def write(recording: Recording, path: Path) -> list[Path]:
    """Writes ``path`` (a .pvd) and ``<stem>_NNNN.vtu`` beside it."""
    path = path.with_suffix(".pvd")
    path.parent.mkdir(parents=True, exist_ok=True)
    written = []
    entries = []
    body_id = np.zeros(recording.tets.shape[0], dtype=np.int32)
    for i, b in enumerate(recording.bodies):
        body_id[b.tet_start : b.tet_start + b.tet_count] = i
    for k in range(recording.frame_count):
        vtu = path.with_name(f"{path.stem}_{k:04d}.vtu")
        cell_data = {"body": [body_id]}
        if recording.energy_density is not None:
            cell_data["strain_energy_density"] = [recording.energy_density[k]]
        meshio.write(vtu, meshio.Mesh(recording.positions[k], [("tetra", recording.tets)], cell_data=cell_data))
        entries.append(f'    <DataSet timestep="{recording.times[k]:.9g}" part="0" file={quoteattr(vtu.name)}/>')
        written.append(vtu)
    path.write_text(
        '<?xml version="1.0"?>\n<VTKFile type="Collection" version="0.1">\n  <Collection>\n'
        + "\n".join(entries)
        + "\n  </Collection>\n</VTKFile>\n"
    )
    return [path, *written]
