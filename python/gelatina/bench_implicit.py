"""The implicit methods' benchmarks (``gelatina bench``, docs/benchmarks.md "Implicit
integration"): the benchmark torus (accuracy against a converged run, and wall time), the rubber
bunny dropped on a floor (wall time per simulated second, lowest vertex), and a clamped
100k-tet beam at frame-rate steps (time per step, Newton iterations, factorization time and
memory, Cholesky against PCG). Medians of several runs; the bunny needs the shared data."""

from __future__ import annotations

import statistics
import time
from pathlib import Path
from typing import Any

import numpy as np
from rich.console import Console
from rich.markup import escape
from rich.table import Table

from gelatina.material import Material
from gelatina.mesh import box, load
from gelatina.scene import Scene

__all__ = ["bunny_scene", "implicit_benchmarks"]

#: The shared data's bunny (../shared/data/meshes/bunny.msh: 4,670 vertices, 19,379 tets).
BUNNY = Path(__file__).resolve().parents[3] / "shared" / "data" / "meshes" / "bunny.msh"
#: The torus runs compared with the converged one (rtol 1e-10): (integrator, settings).
TORUS_CASES: tuple[tuple[str, dict[str, float]], ...] = (
    ("tr-bdf2", {"rtol": 1e-2, "atol": 1e-5}),
    ("tr-bdf2", {"rtol": 3e-2, "atol": 3e-5}),
    ("tr-bdf2", {"rtol": 1e-3, "atol": 1e-6}),
    ("implicit-euler", {"fixed_step": 1 / 60, "rtol": 1e-3, "atol": 1e-6}),
    ("implicit-euler", {"fixed_step": 1 / 240, "rtol": 1e-3, "atol": 1e-6}),
    ("bdf2", {"fixed_step": 1 / 60, "rtol": 1e-3, "atol": 1e-6}),
    ("bdf2", {"fixed_step": 1 / 240, "rtol": 1e-3, "atol": 1e-6}),
    ("rkf45", {"rtol": 1e-4, "atol": 1e-7}),
)
#: The bunny runs: backward Euler at one and two steps per frame.
BUNNY_CASES: tuple[tuple[str, dict[str, float]], ...] = (
    ("implicit-euler", {"fixed_step": 1 / 60, "rtol": 1e-3, "atol": 1e-6}),
    ("implicit-euler", {"fixed_step": 1 / 120, "rtol": 1e-3, "atol": 1e-6}),
)
#: Cells of the clamped beam (6 tets each): 99,840 tets.
BEAM_CELLS = (80, 16, 13)


def _torus_scene() -> Scene:
    from gelatina.bench import benchmark_torus_scene

    scene = benchmark_torus_scene()
    # Without self-collision, as when these figures were first taken: every run here, the
    # converged reference included, lets the ring pass through itself (the contact
    # benchmarks are `gelatina bench --contact`).
    scene.disable_collision("torus")
    return scene


def bunny_scene() -> Scene:
    """The Stanford bunny scaled to 20 cm, rubber (E = 1 MPa, ν = 0.45, ρ = 1100 kg/m³), 5 cm
    above a floor with friction 0.5, falling under gravity (−y, the mesh's up)."""
    mesh = load(BUNNY)
    v = mesh.vertices
    mesh = mesh.scaled(0.2 / float((v.max(0) - v.min(0)).max()))
    v = mesh.vertices
    mesh = mesh.translated((-float(v[:, 0].mean()), 0.05 - float(v[:, 1].min()), -float(v[:, 2].mean())))
    scene = Scene(gravity=(0.0, -9.81, 0.0))
    body = scene.add_body(mesh, Material("neo-hookean", young=1e6, poisson=0.45, density=1100.0), name="bunny")
    scene.disable_collision(body)
    scene.add_plane(point=(0.0, 0.0, 0.0), normal=(0.0, 1.0, 0.0), friction=0.5)
    return scene


def _beam_scene() -> Scene:
    mesh = box(size=tuple(c * 0.1 for c in BEAM_CELLS), cells=BEAM_CELLS)  # type: ignore[arg-type]
    mesh = mesh.translated(-mesh.vertices.min(axis=0))
    scene = Scene(gravity=(0.0, 0.0, -9.81))
    body = scene.add_body(mesh, Material("neo-hookean", young=1e7, poisson=0.3), name="beam")
    scene.disable_collision(body)
    from gelatina import select

    scene.pin(body, select.box(min=(-1e-6, -1.0, -1.0), max=(1e-6, 100.0, 100.0)))
    return scene


def _timed(scene: Scene, repeats: int, **kwargs: Any) -> tuple[float, Any]:
    model = kwargs.pop("model")
    walls, rec = [], None
    for _ in range(max(1, repeats)):
        start = time.perf_counter()
        rec = scene.simulate(progress=False, model=model, store_velocities=False, store_energy_density=False, **kwargs)
        walls.append(time.perf_counter() - start)
    return statistics.median(walls), rec


def implicit_benchmarks(*, quick: bool, repeats: int, console: Console) -> dict[str, Any]:
    """Runs the implicit benchmarks, prints their tables, returns the figures."""
    results: dict[str, Any] = {}
    scene = _torus_scene()
    model = scene.build()
    _, reference = _timed(scene, 1, model=model, duration=1.8, fps=60, integrator="dopri5", rtol=1e-10, atol=1e-13)
    motion = np.sqrt(np.mean(np.sum((reference.positions - reference.positions[0]) ** 2, axis=2)))
    rows: list[tuple[Any, ...]] = []
    for integrator, settings in TORUS_CASES[:2] if quick else TORUS_CASES:
        wall, rec = _timed(scene, repeats, model=model, duration=1.8, fps=60, integrator=integrator, **settings)
        error = np.sqrt(np.mean(np.sum((rec.positions - reference.positions) ** 2, axis=2))) / motion
        s = rec.stats
        rows.append(
            (integrator, settings, wall, error, s["steps"], s["rejected"], s["newton_iterations"], s["factorizations"])
        )
    results["torus"] = rows
    t = Table(title=f"implicit: benchmark torus without self-collision, 1.8 s at 60 fps (median of {repeats})")
    for col in ("integrator", "settings", "wall (ms)", "RMS error", "steps", "rejected", "Newton", "factorizations"):
        t.add_column(escape(col), justify="right")
    for integrator, settings, wall, error, steps, rejected, newton, factorizations in rows:
        label = ", ".join(f"{k}={v:.3g}" for k, v in settings.items() if k != "atol")
        t.add_row(
            integrator,
            label,
            f"{wall * 1e3:.1f}",
            f"{error:.2e}",
            str(steps),
            str(rejected),
            str(newton),
            str(factorizations),
        )
    console.print(t)
    if BUNNY.exists():
        scene = bunny_scene()
        model = scene.build()
        duration = 0.25 if quick else 1.0
        bunny_rows: list[tuple[Any, ...]] = []
        for integrator, settings in BUNNY_CASES[:1] if quick else BUNNY_CASES:
            wall, rec = _timed(scene, 1, model=model, duration=duration, fps=60, integrator=integrator, **settings)
            s = rec.stats
            lowest = float(rec.positions[:, :, 1].min())
            bunny_rows.append(
                (
                    integrator,
                    settings["fixed_step"],
                    wall / duration,
                    lowest,
                    s["newton_iterations"],
                    s["factorizations"],
                    s["newton_seconds"],
                )
            )
        results["bunny"] = bunny_rows
        t = Table(title=f"implicit: rubber bunny (19,379 tets) dropped on a floor, {duration:g} s")
        for col in (
            "integrator",
            "dt (s)",
            "wall per simulated s (s)",
            "lowest vertex (m)",
            "Newton",
            "factorizations",
            "assembly / factor / solve / line search (s)",
        ):
            t.add_column(escape(col), justify="right")
        for integrator, dt, per_second, lowest, newton, factorizations, phases in bunny_rows:
            split = " / ".join(f"{phases[p]:.2f}" for p in ("assembly", "factor", "solve", "line_search"))
            t.add_row(
                integrator,
                f"1/{round(1 / dt)}",
                f"{per_second:.2f}",
                f"{lowest:.2e}",
                str(newton),
                str(factorizations),
                split,
            )
        console.print(t)
    else:
        console.print(f"bunny benchmark skipped: no mesh at {BUNNY}")
    if not quick:
        scene = _beam_scene()
        model = scene.build()
        beam_rows: list[tuple[Any, ...]] = []
        for solver, steps in (("cholesky", 4), ("pcg", 2)):
            wall, rec = _timed(
                scene,
                1,
                model=model,
                duration=steps / 60,
                fps=60,
                integrator="implicit-euler",
                rtol=1e-3,
                atol=1e-6,
                linear_solver=solver,
            )
            s = rec.stats
            beam_rows.append(
                (
                    solver,
                    wall / steps,
                    s["newton_iterations"] / steps,
                    s["factorizations"],
                    s["newton_seconds"]["factor"],
                    s.get("factor_nnz", 0),
                )
            )
        results["beam"] = beam_rows
        t = Table(
            title=f"implicit: clamped beam of {model.tet_count:,} tets ({model.vertex_count:,} vertices), "
            "E = 1e7 Pa, backward Euler at 60 fps"
        )
        for col in (
            "linear solver",
            "time per step (s)",
            "Newton per step",
            "factorizations",
            "factorization time (s)",
            "nnz(L)",
        ):
            t.add_column(escape(col), justify="right")
        for solver, per_step, newton, factorizations, factor, nnz in beam_rows:
            t.add_row(solver, f"{per_step:.3f}", f"{newton:.1f}", str(factorizations), f"{factor:.2f}", f"{nnz:,}")
        console.print(t)
    return results
