"""`gelatina bench --soak`: a long run whose resident memory is sampled, to show it stays flat.

By default the benchmark torus (480 tets, self-collision on) swings and falls; ``--soak-scene``
runs a scene file instead. The run is written to a recording (so the frames do not pile up in
memory) and stops after the steps asked for (``--soak STEPS``) or the wall time asked for
(``--soak-wall SECONDS``), whichever comes first. Resident memory is read from
``/proc/self/statm`` at every frame, and Python's own allocations are traced (tracemalloc), so
that growth can be told apart: in the Python heap (with the lines that allocated it) or outside
it (the engine, HDF5). A leak shows as growth after the first frames (allocators settle in the
first seconds); the figure reported is the growth from the first tenth of the run to its end.
"""

from __future__ import annotations

import array
import math
import os
import tempfile
import time
import tracemalloc
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from rich.console import Console

from gelatina.bench import benchmark_torus_scene
from gelatina.errors import GelatinaError

__all__ = ["soak"]

#: Frames per simulated second of the soak run.
SOAK_FPS = 10.0
#: Simulated seconds given to a soak: long enough for any step or wall budget (the run stops on
#: the budget, not on the duration).
SOAK_DURATION = 1e5
#: Page size for /proc/self/statm's counts.
PAGE_BYTES = os.sysconf("SC_PAGE_SIZE")
#: Python allocation sites listed by their growth.
TOP_SITES = 5


def resident_bytes() -> int:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * PAGE_BYTES


class BudgetSpentError(Exception):
    """Raised from the progress callback to end the soak."""


def _engine_only(scene: Any, progress: Any) -> None:
    """The scene's run without a recording: the engine stepped frame by frame, each frame's
    audit, reactions, contacts and impulses read as the run loop reads them."""
    from gelatina import _core

    model = scene.build()
    s = scene.settings.resolved(model)
    sim = _core.Simulator(model._core, s.integrator, s.rtol, s.atol, s.max_step, s.step, implicit=s.implicit_tuple())
    sim.set_stop_time(SOAK_DURATION)
    for k in range(round(SOAK_DURATION * SOAK_FPS) + 1):
        sim.advance_to(k / SOAK_FPS)
        sim.audit(), sim.constraints(), sim.contacts(), sim.impulses(), sim.positions()
        progress(k, 0, k / SOAK_FPS, sim.stats())


def soak(
    steps: int | None,
    console: Console,
    *,
    wall: float | None = None,
    scene_path: Path | None = None,
    engine_only: bool = False,
) -> dict[str, float]:
    """Runs until `steps` steps or `wall` seconds; prints and returns the memory figures. With
    `engine_only`, no recording is written (the engine's own memory)."""
    if steps is None and wall is None:
        raise GelatinaError("a soak needs a budget: --soak STEPS or --soak-wall SECONDS")
    if scene_path is None:
        scene = benchmark_torus_scene()
        name = "the benchmark torus"
    else:
        from gelatina.scene import Scene

        scene = Scene.from_toml(scene_path)
        name = str(scene_path)
    step_budget = math.inf if steps is None else steps
    wall_budget = math.inf if wall is None else wall
    # The samples themselves in compact arrays (24 B a frame): kept as Python tuples they were
    # most of the Python heap's growth over an hour's 152,000 frames.
    samples = _Samples()
    snapshots: list[tracemalloc.Snapshot] = []
    start = time.perf_counter()

    def sample(frame: int, frame_count: int, t: float, stats: dict[str, float]) -> None:
        done = int(stats["steps"])
        samples.add(done, resident_bytes(), tracemalloc.get_traced_memory()[0])
        if len(samples) == 20:
            snapshots.append(tracemalloc.take_snapshot())
        if done >= step_budget or time.perf_counter() - start >= wall_budget:
            snapshots.append(tracemalloc.take_snapshot())
            raise BudgetSpentError

    tracemalloc.start()
    simulated = 0.0
    with tempfile.TemporaryDirectory() as folder:
        try:
            if engine_only:
                name += " (engine only, no recording)"
                _engine_only(scene, sample)
            else:
                scene.simulate(
                    duration=SOAK_DURATION,
                    fps=SOAK_FPS,
                    output=Path(folder) / "soak.h5",
                    store_velocities=False,
                    progress=sample,
                )
        except BudgetSpentError:
            simulated = (len(samples) - 1) / SOAK_FPS
    wall_seconds = time.perf_counter() - start
    tracemalloc.stop()
    tenth, last = samples[len(samples) // 10], samples[-1]
    figures = {
        "steps": float(last[0]),
        "frames": float(len(samples)),
        "wall_seconds": wall_seconds,
        "rss_at_tenth_mb": tenth[1] / 1e6,
        "rss_end_mb": last[1] / 1e6,
        "rss_peak_mb": max(r for _, r, _ in samples) / 1e6,
        "growth_after_tenth_mb": (last[1] - tenth[1]) / 1e6,
        "python_growth_after_tenth_mb": (last[2] - tenth[2]) / 1e6,
    }
    console.print(
        f"soak of {name}: {last[0]} steps ({len(samples)} frames, {simulated:g} s simulated) in "
        f"{wall_seconds:.1f} s; resident memory {figures['rss_at_tenth_mb']:.1f} MB after a tenth (step "
        f"{tenth[0]}), {figures['rss_end_mb']:.1f} MB at the end, peak {figures['rss_peak_mb']:.1f} MB: growth "
        f"{figures['growth_after_tenth_mb']:+.2f} MB over the last nine tenths, of which Python's heap "
        f"{figures['python_growth_after_tenth_mb']:+.2f} MB"
    )
    if len(snapshots) == 2:
        console.print(f"Python allocation sites that grew most from frame 20 to the end (top {TOP_SITES}):")
        for stat in snapshots[1].compare_to(snapshots[0], "lineno")[:TOP_SITES]:
            console.print(f"  {stat}")
    console.print("resident memory by tenth of the run (MB): " + " ".join(_tenths(samples)))
    return figures


class _Samples:
    """Per frame: steps so far, resident bytes, Python's traced bytes (three int64 arrays)."""

    def __init__(self) -> None:
        self.columns = (array.array("q"), array.array("q"), array.array("q"))

    def add(self, steps: int, resident: int, traced: int) -> None:
        for column, value in zip(self.columns, (steps, resident, traced), strict=True):
            column.append(value)

    def __len__(self) -> int:
        return len(self.columns[0])

    def __getitem__(self, k: int) -> tuple[int, int, int]:
        steps, resident, traced = self.columns
        return steps[k], resident[k], traced[k]

    def __iter__(self) -> Iterator[tuple[int, int, int]]:
        return (self[k] for k in range(len(self)))


def _tenths(samples: _Samples) -> list[str]:
    return [f"{samples[min(len(samples) - 1, k * len(samples) // 10)][1] / 1e6:.1f}" for k in range(11)]
