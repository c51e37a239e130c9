"""``gelatina bench``: performance figures, as medians of several runs, with the machine's speed
measured in the same process (a memory-bandwidth triad before and after) so that figures taken
on a noisy shared machine can be compared as ratios.

The benchmark torus is fixed so other simulators can run the same scene: the paper's mesh (20
octagonal sections, 480 tets), major radius 1 m, tube radius 0.3 m, ring horizontal, gravity −z,
density 1000 kg/m³, E = 1e5 Pa, ν = 0.3, no viscosity, the outermost vertex of section 0 pinned,
1.8 s at 60 fps, consistent mass, frames kept in memory (no file).
"""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np
from rich.console import Console
from rich.markup import escape
from rich.table import Table

from gelatina import _core
from gelatina.material import Material
from gelatina.mesh import box, torus
from gelatina.model import Model
from gelatina.recording import Recording
from gelatina.scene import Scene

__all__ = ["benchmark_torus_scene", "run_benchmarks"]

#: Cells per axis of the box meshes (6 tets per cell) for the size sweep: ≈ 1k, 100k and 1M tets.
SIZE_CELLS = {"1k": (6, 6, 5), "100k": (26, 26, 25), "1M": (55, 55, 55)}
#: Boxes around the mass solvers' crossover (CHOLESKY_MAX_FREE_VERTICES = 8,000): 1,089, 4,335,
#: 7,497 and 14,196 vertices (the quick run: the first two).
CROSSOVER_CELLS = ((10, 10, 8), (16, 16, 14), (20, 20, 16), (25, 25, 20))
#: Megabytes per array of the bandwidth baseline (well beyond the caches).
STREAM_MEGABYTES = 64


#: The CCD benchmark's sample queries (../shared/data beside the project).
CCD_DATA = Path(__file__).resolve().parents[3] / "shared" / "data" / "ccd" / "wang2021"
#: The example scenes of the repository (the stacking benchmark runs examples/stack.toml).
EXAMPLES = Path(__file__).resolve().parents[2] / "examples"


def _median(f: Callable[[], float], repeats: int) -> float:
    return statistics.median(f() for _ in range(max(1, repeats)))


def benchmark_torus_scene() -> Scene:
    """The fixed benchmark torus (see the module docstring)."""
    scene = Scene(gravity=(0.0, 0.0, -9.81))
    body = scene.add_body(torus(), Material("liesenfeld-stolfi", young=1e5, poisson=0.3, density=1000.0), name="torus")
    scene.pin(body, [0])
    return scene


#: atol of the benchmark runs, per unit of rtol [m, m/s].
ATOL_PER_RTOL = 1e-3


def timed_run(scene: Scene, model: Model, duration: float, integrator: str, rtol: float) -> tuple[float, Recording]:
    """One benchmark run of `scene` (atol = rtol × 1e-3, 60 fps, positions only, no progress):
    its wall time [s] and recording."""
    start = time.perf_counter()
    rec = scene.simulate(
        duration,
        60,
        integrator=integrator,
        rtol=rtol,
        atol=rtol * ATOL_PER_RTOL,
        model=model,
        progress=False,
        store_velocities=False,
        store_energy_density=False,
    )
    return time.perf_counter() - start, rec


def _box_model(cells: tuple[int, int, int], mass_solver: str = "auto") -> Model:
    scene = Scene(gravity=(0.0, 0.0, -9.81), mass_solver=mass_solver)
    mesh = box(size=tuple(float(c) * 0.1 for c in cells), cells=cells)  # type: ignore[arg-type]
    body = scene.add_body(mesh, Material("liesenfeld-stolfi", young=1e5, poisson=0.3), name="box")
    # Clamp the x = min face, as a cantilever.
    xmin = mesh.vertices[:, 0].min()
    scene.pin(body, [int(i) for i in (mesh.vertices[:, 0] == xmin).nonzero()[0]])
    return scene.build()


def _ccd_rows(repeats: int) -> list[tuple[str, int, float, int, int]]:
    """Queries per second on one thread, misses and false positives, per kind."""
    from gelatina.collision import ccd_edge_edge, ccd_vertex_face, read_benchmark

    if not CCD_DATA.is_dir():
        return []
    rows = []
    for kind, (q, truth) in read_benchmark(CCD_DATA).items():
        per_pass = _median(partial(_core.bench_ccd, kind, q, 20), repeats)
        hit, _ = (ccd_vertex_face if kind == "vertex-face" else ccd_edge_edge)(q)
        rows.append((kind, len(q), len(q) / per_pass, int(np.sum(truth & ~hit)), int(np.sum(~truth & hit))))
    return rows


#: Simulated seconds of the stacking scene in a quick (smoke-test) run: the first landings.
QUICK_STACK_SECONDS = 0.25


def _stack_row(repeats: int, duration: float | None = None) -> tuple[float, float, float, int, int]:
    """The stacking example (five cubes on the floor, its 3 s or `duration`): wall time per
    simulated second, the share of it spent on collisions (detection, impacts, contact forces),
    steps and rejections."""
    from gelatina.scene import Scene

    scene = Scene.from_toml(EXAMPLES / "stack.toml")
    model = scene.build()
    duration = scene.settings.duration if duration is None else duration
    shares: list[float] = []
    stats: dict[str, Any] = {}

    def once() -> float:
        start = time.perf_counter()
        rec = scene.simulate(
            duration,
            settings=scene.settings.in_memory(),
            model=model,
            progress=False,
            store_velocities=False,
            store_energy_density=False,
        )
        elapsed = time.perf_counter() - start
        shares.append(rec.stats["collision_seconds"] / elapsed)
        stats.update(rec.stats)
        return elapsed

    wall = _median(once, repeats)
    return wall / duration, statistics.median(shares), duration, int(stats["steps"]), int(stats["rejected"])


def _loop_and_solve_times(m: Model, quick: bool, repeats: int) -> tuple[list[float], list[float], float, float]:
    """Seconds per force loop on 1 and 2 threads by the lane kernel (what runs use) and by the
    per-tet reference — alternated thread count by thread count, so that drift in the machine's
    speed falls on both — then seconds and iterations per mass solve (medians of `repeats`)."""
    k = m.tet_count
    evaluations = max(3, int(2e7 // k)) if not quick else max(2, int(2e6 // k))
    lanes, per_tet = [], []
    for threads in (1, 2):
        lanes.append(_median(partial(_core.bench_force_loop, m._core, evaluations, threads, "lanes"), repeats))
        per_tet.append(_median(partial(_core.bench_force_loop, m._core, evaluations, threads, "per-tet"), repeats))
    solves = [_core.bench_mass_solve(m._core, max(2, evaluations // 4)) for _ in range(max(1, repeats))]
    return lanes, per_tet, statistics.median(s for s, _ in solves), solves[-1][1]


def _force_kernel_table(rows: list[tuple[str, float, float, float, float, int]]) -> Table:
    """Rows of (size, lanes 1 thread, lanes 2 threads, per-tet 1, per-tet 2 [ns/tet], lanes)."""
    t = Table(title="force kernels: SIMD lanes (what runs use) against the per-tet reference")
    for col in ("size", "lanes", "per-tet 1 thread [ns/tet]", "lanes 1 thread", "per-tet 2 threads", "lanes 2 threads"):
        t.add_column(escape(col), justify="right")
    for label, ns1, ns2, ref1, ref2, lanes in rows:
        t.add_row(
            label,
            str(lanes),
            f"{ref1:.1f}",
            f"{ns1:.1f} ({ref1 / ns1:.2f}x)",
            f"{ref2:.1f}",
            f"{ns2:.1f} ({ref2 / ns2:.2f}x)",
        )
    return t


def _solver_crossover_table(quick: bool, repeats: int) -> Table:
    """Both mass solvers on the boxes around their crossover (medians of `repeats`, solves of
    drifting forces as `_loop_and_solve_times` times them): where `mass_solver = "auto"` should
    switch."""
    t = Table(title="mass solvers around their crossover (solves of drifting forces, 2 threads)")
    for col in ("vertices", "tets", "cholesky [ms]", "chebyshev [ms]", "iterations", "faster", "auto picks"):
        t.add_column(escape(col), justify="right")
    for cells in CROSSOVER_CELLS[: 2 if quick else None]:
        times, iterations = {}, {}
        for solver in ("cholesky", "chebyshev"):
            m = _box_model(cells, solver)
            evaluations = max(2, int(2e7 // m.tet_count) // 4) if not quick else 2
            solves = [_core.bench_mass_solve(m._core, evaluations) for _ in range(max(1, repeats))]
            times[solver] = statistics.median(s for s, _ in solves)
            iterations[solver] = solves[-1][1]
        auto = _box_model(cells)._core.mass_solve_method
        t.add_row(
            f"{m.vertex_count:,}",
            f"{m.tet_count:,}",
            f"{times['cholesky'] * 1e3:.3f}",
            f"{times['chebyshev'] * 1e3:.3f}",
            f"{iterations['chebyshev']:.1f}",
            min(times, key=times.__getitem__),
            auto,
        )
    return t


def force_kernel_benchmarks(*, quick: bool, repeats: int, console: Console) -> None:
    """`gelatina bench --forces`: the force loop by both kernels on the size sweep's boxes, the
    mass solve against it, and both mass solvers around their crossover."""
    before = [_core.bench_stream(STREAM_MEGABYTES, 5, threads) for threads in (1, 2)]
    rows, solves = [], Table(title="mass solve against the force loop (lanes, 2 threads)")
    for col in ("size", "mass solver", "solve [ms]", "iterations", "force loop [ms]", "solve / force loop"):
        solves.add_column(escape(col), justify="right")
    for label, cells in SIZE_CELLS.items():
        if quick and label == "1M":
            continue
        m = _box_model(cells)
        lanes, per_tet, solve, iterations = _loop_and_solve_times(m, quick, repeats)
        ns = [s / m.tet_count * 1e9 for s in (*lanes, *per_tet)]
        rows.append((label, ns[0], ns[1], ns[2], ns[3], _core.force_kernel_lanes()))
        solves.add_row(
            label,
            m._core.mass_solve_method,
            f"{solve * 1e3:.3f}",
            f"{iterations:.1f}",
            f"{lanes[1] * 1e3:.3f}",
            f"{solve / lanes[1]:.2f}",
        )
    crossover = _solver_crossover_table(quick, repeats)
    after = [_core.bench_stream(STREAM_MEGABYTES, 5, threads) for threads in (1, 2)]
    console.print(_force_kernel_table(rows))
    console.print(solves)
    console.print(crossover)
    console.print(
        f"machine baseline (triad): {before[0] / 1e9:.1f} / {before[1] / 1e9:.1f} GB/s on 1 / 2 threads before, "
        f"{after[0] / 1e9:.1f} / {after[1] / 1e9:.1f} after"
    )


def run_benchmarks(
    *, quick: bool = False, repeats: int = 5, console: Console | None = None, only_implicit: bool = False
) -> dict[str, Any]:
    """Runs every benchmark (or only the implicit methods'), prints tables, and returns the figures."""
    from gelatina.bench_implicit import implicit_benchmarks

    console = console or Console(width=200)
    repeats = 2 if quick else repeats
    if only_implicit:
        return {"implicit": implicit_benchmarks(quick=quick, repeats=repeats, console=console)}
    results: dict[str, Any] = {}
    stream_before = [_core.bench_stream(STREAM_MEGABYTES, 5, threads) for threads in (1, 2)]

    # The torus run, end to end (model already built: that is timed separately below).
    scene = benchmark_torus_scene()
    model = scene.build()
    torus_rows = []
    for integrator in ("rkf45", "dopri5"):
        for rtol in (1e-4, 1e-6):
            stats: dict[str, Any] = {}

            def once(integrator: str = integrator, rtol: float = rtol, stats: dict[str, Any] = stats) -> float:
                elapsed, rec = timed_run(scene, model, 1.8, integrator, rtol)
                stats.update(rec.stats, drift=rec.energy.relative_drift)
                return elapsed

            wall = _median(once, repeats)
            torus_rows.append((integrator, rtol, wall, stats["steps"], stats["rejected"], stats["drift"]))
    results["torus"] = torus_rows

    # Model build (mass assembly + sparse Cholesky) and per-evaluation costs by size.
    size_rows = []
    sizes = {k: v for k, v in SIZE_CELLS.items() if not (quick and k == "1M")}
    for label, cells in sizes.items():
        build_times = []
        for _ in range(1 if label == "1M" else repeats):
            start = time.perf_counter()
            m = _box_model(cells)
            build_times.append(time.perf_counter() - start)
        k = m.tet_count
        per_thread, per_tet, solve, iterations = _loop_and_solve_times(m, quick, repeats)
        size_rows.append(
            (
                label,
                k,
                m.vertex_count,
                statistics.median(build_times),
                per_thread[0] / k * 1e9,
                per_thread[1] / k * 1e9,
                solve,
                solve / per_thread[1],
                m._core.mass_solve_method,
                m._core.mass_factor_nnz,
                iterations,
                per_tet[0] / k * 1e9,
                per_tet[1] / k * 1e9,
                _core.force_kernel_lanes(),
            )
        )
    results["sizes"] = size_rows
    results["ccd"] = _ccd_rows(repeats)
    results["stack"] = _stack_row(1, QUICK_STACK_SECONDS) if quick else _stack_row(repeats)
    stream_after = [_core.bench_stream(STREAM_MEGABYTES, 5, threads) for threads in (1, 2)]
    results["stream"] = (stream_before, stream_after)

    t = Table(title=f"benchmark torus, 1.8 s at 60 fps (median of {repeats})")
    for col in ("integrator", "rtol", "wall [s]", "steps", "rejected", "audit drift"):
        t.add_column(escape(col), justify="right")
    for integrator, rtol, wall, steps, rejected, drift in torus_rows:
        t.add_row(integrator, f"{rtol:g}", f"{wall:.4f}", str(steps), str(rejected), f"{drift:.1e}")
    console.print(t)
    t = Table(title="size sweep: box meshes, one face clamped, 6 tets per cell")
    for col in (
        "size",
        "tets",
        "vertices",
        "build+factorize [s]",
        "force loop 1 thread [ns/tet]",
        "2 threads [ns/tet]",
        "mass solve [s]",
        "solve / force loop",
        "mass solver",
        "nnz(L)",
        "solve iterations",
    ):
        t.add_column(escape(col), justify="right")
    for label, k, n, build, ns1, ns2, solve, ratio, method, nnz, iterations, *_ in size_rows:
        t.add_row(
            label,
            str(k),
            str(n),
            f"{build:.3f}",
            f"{ns1:.1f}",
            f"{ns2:.1f}",
            f"{solve:.2e}",
            f"{ratio:.2f}",
            method,
            str(nnz),
            f"{iterations:.1f}",
        )
    console.print(t)
    console.print(_force_kernel_table([(row[0], row[4], row[5], row[11], row[12], row[13]) for row in size_rows]))
    if results["ccd"]:
        t = Table(
            title=f"narrow-phase CCD on the Wang et al. 2021 sample ({CCD_DATA}), one thread, median of {repeats}"
        )
        for col in ("kind", "queries", "M queries/s", "missed (false negatives)", "false positives"):
            t.add_column(escape(col), justify="right")
        for kind, count, rate, fn, fp in results["ccd"]:
            t.add_row(kind, str(count), f"{rate / 1e6:.2f}", str(fn), f"{fp} ({fp / count:.1%})")
        console.print(t)
    else:
        console.print(f"CCD benchmark skipped: no query files under {CCD_DATA}")
    per_second, share, duration, steps, rejected = results["stack"]
    t = Table(title=f"stacking: examples/stack.toml, five cubes on the floor for {duration:g} s (median of runs)")
    for col in ("wall per simulated second [s]", "collision share", "steps", "rejected"):
        t.add_column(escape(col), justify="right")
    t.add_row(f"{per_second:.2f}", f"{share:.0%}", str(steps), str(rejected))
    console.print(t)
    results["implicit"] = implicit_benchmarks(quick=quick, repeats=repeats, console=console)
    (b1, b2), (a1, a2) = stream_before, stream_after
    console.print(
        f"machine baseline (triad over {STREAM_MEGABYTES} MB arrays): {b1 / 1e9:.1f} / {b2 / 1e9:.1f} GB/s "
        f"on 1 / 2 threads before, {a1 / 1e9:.1f} / {a2 / 1e9:.1f} GB/s after; a force-loop tet reads and writes "
        f"about 200 bytes, so the bandwidth bound is near {200 / b2 * 1e9:.1f} ns/tet on 2 threads"
    )
    return results
