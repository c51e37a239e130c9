"""``gelatina bench --mass``: the consistent against the lumped mass matrix, as a trade.

The lumped mass (each vertex's row sum on the diagonal) is cheaper to solve and lets an explicit
step be larger — the stiffest mode of a tet under lumped mass is lower — but its inertia is less
exact: a coarse mesh's waves travel at the wrong speed, so the motion itself differs from the
consistent-mass model's, however small the step. The two errors are measured apart:

- *integration error*: each run against a converged run of the same mass model (dopri5, rtol
  1e-10): what the tolerance controls;
- *model error*: each run against the converged consistent-mass run: what a user of the
  consistent model's physics sees — for the lumped model this stays at the two models'
  difference as the tolerance tightens.

Scenes: the benchmark torus without self-collision (as the implicit benchmarks), 1.8 s at 60 fps,
and a soft cantilever beam (1 m × 0.1 m × 0.1 m, 20 × 2 × 2 cells, E = 10 MPa, clamped at x = 0)
sagging under gravity for 0.5 s. Errors are RMS over frames and vertices, relative to the RMS
motion of the reference; the beam also reports its tip's lowest point.
"""

from __future__ import annotations

import statistics
from typing import Any

import numpy as np
from rich.console import Console
from rich.markup import escape
from rich.table import Table

from gelatina.bench import timed_run
from gelatina.material import Material
from gelatina.mesh import box
from gelatina.scene import Scene

__all__ = ["mass_benchmarks"]

#: Tolerances compared (atol = rtol × `gelatina.bench.ATOL_PER_RTOL` [m, m/s]).
RTOLS = (1e-3, 1e-4, 1e-6)
#: The converged references.
REFERENCE_RTOL = 1e-10
#: The beam: size [m], cells, Young's modulus [Pa], simulated seconds.
BEAM_SIZE = (1.0, 0.1, 0.1)
BEAM_CELLS = (20, 2, 2)
BEAM_YOUNG = 1e7
BEAM_SECONDS = 0.5


def _torus(mass: str) -> Scene:
    from gelatina.bench import benchmark_torus_scene

    scene = benchmark_torus_scene()
    scene.mass = mass
    scene.disable_collision("torus")
    return scene


def _beam(mass: str) -> Scene:
    scene = Scene(mass=mass)
    mesh = box(size=BEAM_SIZE, cells=BEAM_CELLS).translated((BEAM_SIZE[0] / 2, 0.0, 0.0))
    body = scene.add_body(mesh, Material("neo-hookean", young=BEAM_YOUNG, poisson=0.3, density=1000.0), name="beam")
    scene.pin(body, [int(i) for i in np.flatnonzero(mesh.vertices[:, 0] == 0.0)])
    return scene


def _run(scene: Scene, duration: float, rtol: float, repeats: int, integrator: str = "rkf45") -> tuple[float, Any]:
    model = scene.build()
    walls, rec = [], None
    for _ in range(max(1, repeats)):
        wall, rec = timed_run(scene, model, duration, integrator, rtol)
        walls.append(wall)
    return statistics.median(walls), rec


def _error(x: np.ndarray, reference: np.ndarray) -> float:
    motion = np.sqrt(np.mean(np.sum((reference - reference[0]) ** 2, axis=2)))
    return float(np.sqrt(np.mean(np.sum((x - reference) ** 2, axis=2))) / motion)


def mass_benchmarks(*, quick: bool, repeats: int, console: Console) -> dict[str, Any]:
    """Runs both scenes with both mass models at each tolerance; prints and returns the rows:
    (scene, mass, rtol, wall [s], steps, rejected, mean step [s], integration error, model
    error, lowest point [m])."""
    rows: list[tuple[Any, ...]] = []
    rtols = RTOLS[:2] if quick else RTOLS
    for name, make, duration in (("torus", _torus, 1.8), ("beam", _beam, BEAM_SECONDS)):
        references = {
            mass: _run(make(mass), duration, REFERENCE_RTOL, 1, integrator="dopri5")[1].positions
            for mass in ("consistent", "lumped")
        }
        for mass in ("consistent", "lumped"):
            for rtol in rtols:
                wall, rec = _run(make(mass), duration, rtol, 1 if quick else repeats)
                steps = int(rec.stats["steps"])
                rows.append(
                    (
                        name,
                        mass,
                        rtol,
                        wall,
                        steps,
                        int(rec.stats["rejected"]),
                        duration / steps,
                        _error(rec.positions, references[mass]),
                        _error(rec.positions, references["consistent"]),
                        float(rec.positions[..., 2].min()),
                    )
                )
    t = Table(title="mass matrix: consistent against lumped (rkf45; errors relative to the reference's motion)")
    for col in (
        "scene",
        "mass",
        "rtol",
        "wall [s]",
        "steps",
        "rejected",
        "mean step [s]",
        "integration error",
        "model error (vs consistent)",
        "lowest z [m]",
    ):
        t.add_column(escape(col), justify="right")
    for scene, mass, rtol, wall, steps, rejected, step, integration, model, lowest in rows:
        t.add_row(
            scene,
            mass,
            f"{rtol:g}",
            f"{wall:.3f}",
            str(steps),
            str(rejected),
            f"{step:.2e}",
            f"{integration:.1e}",
            f"{model:.1e}",
            f"{lowest:.4f}",
        )
    console.print(t)
    return {"mass": rows}
