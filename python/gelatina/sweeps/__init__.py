"""Parameter sweeps: one scene run over a grid, a zip or random draws of its parameters, on a
local process pool or on Ray, each run a crash-safe recording, the whole summarized in a table.

>>> import gelatina as gel
>>> result = gel.sweep("examples/torus.toml",                                  # doctest: +SKIP
...     {"materials.torus.young": [1e5, 2e5], "simulation.rtol": [1e-3, 1e-4]},
...     output="torus-sweep", metrics=["lowest_point"])
>>> [row["status"] for row in result.rows]                                     # doctest: +SKIP
['complete', 'complete', 'complete', 'complete']

Layout of the output folder: ``sweep.json`` (the plan: parameters, points, the scene's hash),
``runs/run-NNNN.toml`` (each point's complete scene file; ``gelatina run`` runs it alone) and
``runs/run-NNNN.h5`` (its recording), ``summary.csv`` and ``summary.parquet``. Running the same
sweep again skips the runs that are complete and resumes the ones a stop left (their checkpoints);
a different sweep into the same folder is refused, and ``overwrite`` starts every run again.
"""

from __future__ import annotations

import hashlib
import json
import shutil
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from gelatina import toml_text
from gelatina.errors import GelatinaError
from gelatina.sweeps.executors import LocalPool, RayCluster
from gelatina.sweeps.metrics import BUILTIN, Metric, resolve
from gelatina.sweeps.plan import MODES, Range, apply, base_document, parse_set, points
from gelatina.sweeps.summary import write
from gelatina.sweeps.task import COMPLETE, PointTask

__all__ = ["BUILTIN", "MODES", "Range", "SweepResult", "parse_set", "sweep"]

#: The plan file's format, checked when a sweep goes on in a folder.
PLAN_FORMAT = "gelatina-sweep"
PLAN_VERSION = 1

#: Called with each finished run's row, and the counts so far (done, total).
OnRun = Callable[[dict[str, Any], int, int], None]


@dataclass
class SweepResult:
    """A finished sweep: its rows (one per run, by run index), the folder and the summary files."""

    folder: Path
    parameters: list[str]
    rows: list[dict[str, Any]] = field(default_factory=list)
    files: list[Path] = field(default_factory=list)

    @property
    def failed(self) -> list[dict[str, Any]]:
        return [r for r in self.rows if r["status"] != COMPLETE]

    def _repr_html_(self) -> str:
        from gelatina.notebook import sweep_html

        return sweep_html(self)


def sweep(
    scene: Any,
    parameters: Mapping[str, Sequence[Any] | Range],
    *,
    output: str | Path,
    mode: str = "grid",
    samples: int | None = None,
    seed: int = 0,
    workers: int | None = None,
    ray: str | None = None,
    metrics: Sequence[str | Metric] = (),
    overwrite: bool = False,
    on_run: OnRun | None = None,
) -> SweepResult:
    """Runs `scene` (a :class:`gelatina.Scene` or a scene file's path) at every point of
    `parameters` (path → list of values, or a :class:`Range` drawn `samples` times with `seed`;
    lists combined by `mode`: ``grid`` or ``zip``), `workers` at a time in local processes, or as
    Ray tasks with ``ray="auto"`` (a local Ray instance) or a cluster's address. Each run writes
    ``runs/run-NNNN.h5`` under `output`; the summary (``summary.csv``, ``summary.parquet``) has
    the parameters, status, frames, steps, rejected steps, wall time, the energy audit's drift and
    each of `metrics` (built-in names — lowest_point, final_centre, max_strain_energy,
    final_kinetic_energy —, ``module:function`` or functions of the recording). A sweep run again
    into the same folder skips complete runs and resumes interrupted ones. `on_run(row, done,
    total)` is called as each run finishes; by default a notebook cell shows the sweep's
    progress."""
    folder = Path(output)
    base = base_document(scene)
    plan_points = points(parameters, mode=mode, samples=samples, seed=seed)
    names = list(parameters)
    for spec in metrics:
        resolve(spec)  # an unknown metric is refused before anything runs
    plan = {
        "format": PLAN_FORMAT,
        "version": PLAN_VERSION,
        "scene_sha256": hashlib.sha256(toml_text.dumps(base).encode()).hexdigest(),
        "parameters": {p: (str(v) if isinstance(v, Range) else list(v)) for p, v in parameters.items()},
        "mode": mode,
        "samples": samples,
        "seed": seed,
        "points": plan_points,
    }
    runs = _prepare(folder, plan, overwrite)
    executor: LocalPool | RayCluster = LocalPool(workers) if ray is None else RayCluster(ray, workers)
    tasks = []
    for k, point in enumerate(plan_points):
        tasks.append(_task(k, point, base, runs, tuple(metrics), executor.threads_per_run()))
    result = SweepResult(folder, names)

    def finished(row: dict[str, Any]) -> None:
        # The recording relative to the folder, so the summary stays true when the folder moves.
        row["recording"] = str(Path(row["recording"]).relative_to(runs.resolve().parent))
        result.rows.append(row)
        result.files = write(folder, names, result.rows)
        if on_run is not None:
            on_run(row, len(result.rows), len(tasks))

    if on_run is None:
        from gelatina.notebook import SweepProgress, in_notebook

        on_run = SweepProgress() if in_notebook() else None
    executor.run(tasks, finished)
    result.rows.sort(key=lambda r: int(r["run"]))
    return result


def _prepare(folder: Path, plan: dict[str, Any], overwrite: bool) -> Path:
    """The runs folder, after checking that a sweep already there is this one (or clearing it)."""
    plan_file = folder / "sweep.json"
    text = json.dumps(plan, indent=1, sort_keys=True) + "\n"
    if overwrite:
        shutil.rmtree(folder / "runs", ignore_errors=True)
    elif plan_file.exists():
        try:
            old = json.loads(plan_file.read_text(encoding="utf-8"))
        except (OSError, ValueError) as e:
            raise GelatinaError(f"{plan_file}: cannot read the sweep's plan ({e}); use another folder") from None
        if old != json.loads(text):
            differs = [k for k in plan if old.get(k) != json.loads(text)[k]]
            raise GelatinaError(
                f"{folder} holds another sweep (its {', '.join(differs)} differ); "
                "write to another folder, or pass overwrite (--overwrite) to replace it"
            )
    runs = folder / "runs"
    runs.mkdir(parents=True, exist_ok=True)
    plan_file.write_text(text, encoding="utf-8")
    return runs


def _task(
    k: int, point: dict[str, Any], base: dict[str, Any], runs: Path, metrics: tuple[Any, ...], threads: int
) -> PointTask:
    """The point's scene file (written, checked) and its task."""
    from gelatina.scene_file import parse_scene

    name = f"run-{k:04d}"
    document = apply(base, point)
    document.setdefault("simulation", {})["output"] = f"{name}.h5"
    text = toml_text.dumps(document)
    scene_file = runs / f"{name}.toml"
    shown = ", ".join(f"{p}={v}" for p, v in point.items())
    try:
        parse_scene(text, scene_file)
    except GelatinaError as e:
        raise GelatinaError(f"run {k} ({shown}): {e}") from None
    if not scene_file.exists() or scene_file.read_text(encoding="utf-8") != text:
        scene_file.write_text(text, encoding="utf-8")
    return PointTask(k, str(scene_file.resolve()), str((runs / f"{name}.h5").resolve()), dict(point), metrics, threads)
