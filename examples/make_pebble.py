"""Writes examples/pebble.obj, the surface the pebble example tetrahedralizes: a flattened,
lumpy ellipsoid (an icosphere of 1,280 triangles, scaled and pushed in and out along its
normals by a few smooth bumps), 14 cm across. Deterministic: rerunning gives the same file.

    .venv/bin/python examples/make_pebble.py
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import trimesh

#: Half-axes of the ellipsoid [m] and the bumps' amplitude (fraction of the radius).
HALF_AXES = np.array([0.07, 0.05, 0.035])
BUMP = 0.08


def pebble() -> trimesh.Trimesh:
    sphere = trimesh.creation.icosphere(subdivisions=3, radius=1.0)
    u = sphere.vertices
    bumps = 1.0 + BUMP * (np.sin(3 * u[:, 0] + 1.0) * np.cos(2 * u[:, 1]) + 0.5 * np.sin(4 * u[:, 2] + 2 * u[:, 0]))
    return trimesh.Trimesh(u * bumps[:, None] * HALF_AXES, sphere.faces, process=False)


if __name__ == "__main__":
    out = Path(__file__).with_name("pebble.obj")
    mesh = pebble()
    lines = ["# gelatina examples/make_pebble.py: a lumpy ellipsoid, metres"]
    lines += [f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in mesh.vertices]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in mesh.faces]
    out.write_text("\n".join(lines) + "\n")
    print(f"wrote {out}: {len(mesh.vertices)} vertices, {len(mesh.faces)} triangles, watertight {mesh.is_watertight}")
