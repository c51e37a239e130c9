"""OBJ sequence: the surface of every body at each frame (its render surface, or its simulation
surface with ``surface="simulation"``), one .obj per frame (``<stem>_NNNN.obj``), one ``o``
group per body."""

from __future__ import annotations

from pathlib import Path

from gelatina.export.surfaces import body_surfaces
from gelatina.recording import Recording

__all__ = ["write"]


def write(recording: Recording, path: Path, *, surface: str = "render") -> list[Path]:
    """Writes ``<stem>_NNNN.obj`` beside `path` for every frame."""
    path.parent.mkdir(parents=True, exist_ok=True)
    surfaces = body_surfaces(recording, surface)
    written = []
    for k in range(recording.frame_count):
        out = path.with_name(f"{path.stem}_{k:04d}.obj")
        lines = [f"# gelatina frame {k}, t = {recording.times[k]:.9g} s"]
        offset = 1
        for s in surfaces:
            lines.append(f"o {s.name}")
            lines.extend(f"v {p[0]:.9g} {p[1]:.9g} {p[2]:.9g}" for p in s.positions[k])
            lines.extend(f"f {a + offset} {b + offset} {c + offset}" for a, b, c in s.faces)
            offset += s.positions.shape[1]
        out.write_text("\n".join(lines) + "\n")
        written.append(out)
    return written
