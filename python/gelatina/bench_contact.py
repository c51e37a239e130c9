"""Benchmarks of contact-rich scenes (``gelatina bench --contact``): three cubes of 135 tets
stacked on the floor for 2 s under the explicit impulses and under the implicit barrier, and the
rubber bunny dropped on the floor with self-contact on. Each run is checked with the exact
triangle–triangle test at every frame; the tables give wall time, steps, Newton's work, the
barrier's searches, CCD queries and pair Hessians, and where the time went."""

from __future__ import annotations

import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np
from rich.console import Console
from rich.markup import escape
from rich.table import Table

from gelatina.collision import intersecting_triangles
from gelatina.recording import Recording
from gelatina.scene import Scene
from gelatina.scene_file import load_scene

__all__ = ["contact_benchmarks", "cube_stack_scene"]

#: (integrator, settings) of the cube stack's runs; the explicit one is the reference.
STACK_CASES: tuple[tuple[str, dict[str, float]], ...] = (
    ("rkf45", {}),
    ("implicit-euler", {"fixed_step": 1 / 60}),
    ("implicit-euler", {"fixed_step": 1 / 120}),
    ("tr-bdf2", {"rtol": 1e-2, "atol": 1e-5}),
)


def cube_stack_scene() -> Scene:
    """The stacking example with three cubes of 3×3×3 cells (135 tets each), 2 s."""
    from gelatina.bench import EXAMPLES

    text = (EXAMPLES / "stack.toml").read_text()
    text = text.replace("cells = [1, 1, 1]", "cells = [3, 3, 3]").replace("duration = 3.0", "duration = 2.0")
    text = text[: text.index('[[bodies]]\nname = "cube 3"')]
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "stack3.toml"
        path.write_text(text)
        return load_scene(path)


def _intersecting_frames(rec: Recording) -> int:
    starts = np.array([b.vertex_start for b in rec.bodies])
    groups = np.searchsorted(starts, rec.surface_faces[:, 0], side="right") - 1
    return sum(
        len(intersecting_triangles(rec.positions[f], rec.surface_faces, groups)) > 0 for f in range(rec.frame_count)
    )


def _row(label: str, settings: dict[str, float], wall: float, rec: Recording) -> dict[str, Any]:
    s = rec.stats
    contact = s["barrier_contact"]
    return {
        "integrator": label,
        "settings": settings,
        "wall": wall,
        "steps": s["steps"],
        "rejected": s["rejected"],
        "newton": s["newton_iterations"],
        "factorizations": s["factorizations"],
        "newton_seconds": s["newton_seconds"],
        "collision_seconds": s["collision_seconds"],
        "contact": contact,
        "intersecting_frames": _intersecting_frames(rec),
        "frames": rec.frame_count,
    }


def _table(title: str, rows: list[dict[str, Any]], console: Console, per: float) -> None:
    t = Table(title=title)
    columns = (
        "integrator",
        "settings",
        "wall (s)",
        "per simulated s",
        "steps (rejected)",
        "Newton / factorizations",
        "searches / CCD queries / pair Hessians",
        "assembly / factor / solve / line search / contact (s)",
        "frames intersecting",
    )
    for col in columns:
        t.add_column(escape(col), justify="right")
    for r in rows:
        c, p = r["contact"], r["newton_seconds"]
        phases = " / ".join(f"{p[k]:.2f}" for k in ("assembly", "factor", "solve", "line_search"))
        t.add_row(
            r["integrator"],
            ", ".join(f"{k}={v:.3g}" for k, v in r["settings"].items()) or "file's",
            f"{r['wall']:.2f}",
            f"{r['wall'] / per:.2f}",
            f"{r['steps']} ({r['rejected']})",
            f"{r['newton']} / {r['factorizations']}",
            f"{c['contact_searches']} / {c['ccd_queries']} / {c['pair_hessians']}",
            f"{phases} / {r['collision_seconds']:.2f}",
            f"{r['intersecting_frames']} of {r['frames']}",
        )
    console.print(t)


def contact_benchmarks(*, quick: bool, console: Console) -> dict[str, Any]:
    """Runs the contact benchmarks once each (they take minutes: the explicit stack alone about
    one), prints their tables and returns the figures."""
    from gelatina.bench_implicit import BUNNY, bunny_scene

    results: dict[str, Any] = {}
    scene = cube_stack_scene()
    model = scene.build()
    duration = 0.5 if quick else scene.settings.duration
    rows = []
    for integrator, settings in STACK_CASES[1:2] if quick else STACK_CASES:
        start = time.perf_counter()
        rec = scene.simulate(
            duration,
            settings=scene.settings.in_memory(),
            model=model,
            progress=False,
            integrator=integrator,
            fixed_step=settings.get("fixed_step"),
            rtol=settings.get("rtol"),
            atol=settings.get("atol"),
        )
        rows.append(_row(integrator, settings, time.perf_counter() - start, rec))
    results["stack"] = rows
    _table(f"contact: three cubes of 135 tets stacked, {duration:g} s", rows, console, duration)
    if BUNNY.exists():
        scene = bunny_scene()
        scene.no_collisions.clear()
        model = scene.build()
        duration = 0.25 if quick else 1.0
        start = time.perf_counter()
        rec = scene.simulate(
            duration,
            60,
            settings=scene.settings.in_memory(),
            model=model,
            progress=False,
            integrator="implicit-euler",
            fixed_step=1 / 60,
        )
        bunny = [_row("implicit-euler", {"fixed_step": 1 / 60}, time.perf_counter() - start, rec)]
        results["bunny"] = bunny
        _table(
            f"contact: rubber bunny (19,379 tets, self-contact on) dropped on the floor, {duration:g} s",
            bunny,
            console,
            duration,
        )
    else:
        console.print(f"bunny benchmark skipped: no mesh at {BUNNY}")
    return results
