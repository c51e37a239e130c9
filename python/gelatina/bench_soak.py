"""`gelatina bench --soak`: a long run whose resident memory is sampled, to show it stays flat.

The benchmark torus (480 tets, self-collision on) swings and falls for as many steps as asked,
written to a recording (so the frames do not pile up in memory); resident memory is read from
``/proc/self/statm`` at every frame. A leak shows as growth after the first frames (allocators
settle in the first seconds); the figure reported is the growth from the first tenth of the run
to its end.
"""

from __future__ import annotations

import os
import tempfile
import time
from pathlib import Path

from rich.console import Console

from gelatina.bench import benchmark_torus_scene

__all__ = ["soak"]

#: Frames per simulated second of the soak run, and its simulated seconds per 1,000 steps (the
#: torus at rtol 1e-6 took 1,565 steps per simulated second over 40 s, falling and touching itself).
SOAK_FPS = 10.0
SECONDS_PER_KILOSTEP = 0.64
#: Page size for /proc/self/statm's counts.
PAGE_BYTES = os.sysconf("SC_PAGE_SIZE")


def resident_bytes() -> int:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * PAGE_BYTES


def soak(steps: int, console: Console) -> dict[str, float]:
    """Runs about `steps` steps; prints and returns the memory figures."""
    scene = benchmark_torus_scene()
    duration = steps / 1000.0 * SECONDS_PER_KILOSTEP
    samples: list[tuple[int, int]] = []

    def sample(frame: int, frame_count: int, t: float, stats: dict[str, float]) -> None:
        samples.append((int(stats["steps"]), resident_bytes()))

    with tempfile.TemporaryDirectory() as folder:
        start = time.perf_counter()
        rec = scene.simulate(
            duration=duration, fps=SOAK_FPS, output=Path(folder) / "soak.h5", store_velocities=False, progress=sample
        )
        wall = time.perf_counter() - start
    tenth = samples[len(samples) // 10]
    last = samples[-1]
    peak = max(r for _, r in samples)
    figures = {
        "steps": float(rec.stats["steps"]),
        "frames": float(rec.frame_count),
        "wall_seconds": wall,
        "rss_at_tenth_mb": tenth[1] / 1e6,
        "rss_end_mb": last[1] / 1e6,
        "rss_peak_mb": peak / 1e6,
        "growth_after_tenth_mb": (last[1] - tenth[1]) / 1e6,
    }
    console.print(
        f"soak: {figures['steps']:.0f} steps ({figures['frames']:.0f} frames, {duration:g} s simulated) in "
        f"{wall:.1f} s; resident memory {figures['rss_at_tenth_mb']:.1f} MB after a tenth (step {tenth[0]}), "
        f"{figures['rss_end_mb']:.1f} MB at the end, peak {figures['rss_peak_mb']:.1f} MB: growth "
        f"{figures['growth_after_tenth_mb']:+.2f} MB over the last nine tenths"
    )
    return figures
