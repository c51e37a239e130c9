"""What collision detection costs the explicit path (``gelatina bench --collision``): the benchmark
torus with its self-collision on (the default) and off, before the ring first touches itself
(the first 0.85 s: the same steps either way, so the difference is the cost of detection) and
over the whole 1.8 s; and the examples that land on something, each with its own settings.
Each figure is the median of the repeats, on and off run alternately so that the machine's
drift falls on both."""

from __future__ import annotations

import os
import statistics
import tempfile
import time
from typing import Any

from rich.console import Console
from rich.markup import escape
from rich.table import Table

from gelatina.bench import EXAMPLES, benchmark_torus_scene, timed_run

__all__ = ["collision_benchmarks"]

#: Simulated time before the benchmark torus first touches itself [s] (first contact at
#: t = 0.88 s, frame 53).
BEFORE_CONTACT = 0.85
#: The whole benchmark run [s].
WHOLE_RUN = 1.8
#: Tolerances of the torus rows (atol = rtol × 1e-3).
TOLERANCES = (1e-3, 1e-4, 1e-6)
#: The examples that land on a floor, an incline or each other, and the one with self-contact.
LANDING_EXAMPLES = ("drop", "incline", "pebble", "stack", "torus_floor", "torus")


def _torus_rows(repeats: int, duration: float, tolerances: tuple[float, ...]) -> list[dict[str, Any]]:
    scenes = {}
    for self_collision in (True, False):
        scene = benchmark_torus_scene()
        if not self_collision:
            scene.disable_collision("torus")
        scenes[self_collision] = (scene, scene.build())
    rows = []
    for rtol in tolerances:
        walls: dict[bool, list[float]] = {True: [], False: []}
        stats: dict[bool, dict[str, Any]] = {}
        for _ in range(repeats):
            for self_collision, (scene, model) in scenes.items():
                wall, rec = timed_run(scene, model, duration, "rkf45", rtol)
                walls[self_collision].append(wall)
                stats[self_collision] = rec.stats
        on, off = (statistics.median(walls[k]) for k in (True, False))
        rows.append(
            {
                "rtol": rtol,
                "on_s": on,
                "off_s": off,
                "overhead": on / off - 1.0,
                "collision_s": stats[True]["collision_seconds"],
                "steps_on": stats[True]["steps"],
                "steps_off": stats[False]["steps"],
                "pair_searches": stats[True]["pair_searches"],
            }
        )
    return rows


def _landing_rows(repeats: int, names: tuple[str, ...]) -> list[dict[str, Any]]:
    from gelatina.scene import Scene

    rows = []
    with tempfile.TemporaryDirectory() as folder:
        for name in names:
            scene = Scene.from_toml(EXAMPLES / f"{name}.toml")
            model = scene.build()
            settings = scene.settings.resolved(model).replace(output=os.path.join(folder, f"{name}.h5"), overwrite=True)
            walls, collisions = [], []
            for _ in range(repeats):
                start = time.perf_counter()
                rec = scene.simulate(settings=settings, model=model, progress=False)
                walls.append(time.perf_counter() - start)
                collisions.append(rec.stats["collision_seconds"])
            s = rec.stats
            rows.append(
                {
                    "example": name,
                    "wall_s": statistics.median(walls),
                    "collision_s": statistics.median(collisions),
                    "steps": s["steps"],
                    "rejected": s["rejected"],
                    "pair_searches": s["pair_searches"],
                }
            )
    return rows


def collision_benchmarks(*, quick: bool, repeats: int, console: Console) -> dict[str, Any]:
    """Runs the tables (quick: one tolerance, the two shortest examples) and returns them."""
    tolerances = TOLERANCES[:1] if quick else TOLERANCES
    results: dict[str, Any] = {
        "before_contact": _torus_rows(repeats, BEFORE_CONTACT, tolerances),
        "whole": _torus_rows(repeats, WHOLE_RUN, tolerances),
        "landing": _landing_rows(repeats, ("incline", "torus") if quick else LANDING_EXAMPLES),
    }
    for key, title in (
        ("before_contact", f"benchmark torus, first {BEFORE_CONTACT:g} s (no contact yet)"),
        ("whole", f"benchmark torus, whole {WHOLE_RUN:g} s (self-contact from 0.88 s)"),
    ):
        t = Table(title=f"{title}, rkf45, self-collision on and off (median of {repeats})")
        for col in ("rtol", "on [ms]", "off [ms]", "overhead", "collision code [ms]", "steps on / off", "searches"):
            t.add_column(escape(col), justify="right")
        for r in results[key]:
            t.add_row(
                f"{r['rtol']:g}",
                f"{r['on_s'] * 1e3:.1f}",
                f"{r['off_s'] * 1e3:.1f}",
                f"{100 * r['overhead']:+.0f} %",
                f"{r['collision_s'] * 1e3:.1f}",
                f"{r['steps_on']} / {r['steps_off']}",
                str(r["pair_searches"]),
            )
        console.print(t)
    t = Table(title=f"examples that land, each with its own settings (median of {repeats})")
    for col in ("example", "wall [s]", "collision [s]", "steps", "rejected", "pair searches"):
        t.add_column(escape(col), justify="right")
    for r in results["landing"]:
        t.add_row(
            r["example"],
            f"{r['wall_s']:.3f}",
            f"{r['collision_s']:.3f}",
            str(r["steps"]),
            str(r["rejected"]),
            str(r["pair_searches"]),
        )
    console.print(t)
    return results
