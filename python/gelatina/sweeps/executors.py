"""Where a sweep's runs run: a local process pool (the default), or Ray — a local instance it
starts, or a cluster at an address — one task per run, rows handed back as runs finish.

A worker that dies (killed, out of memory, its machine gone) loses nothing written: its run's
recording is crash-safe, and the run goes again and resumes from its last checkpoint (Ray retries
the task; the pool is restarted for the runs not finished). A run whose worker died
:data:`MAX_ATTEMPTS` times is reported failed.
"""

from __future__ import annotations

import multiprocessing
import os
from collections import Counter
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path
from typing import Any

from gelatina.errors import GelatinaError
from gelatina.sweeps.task import FAILED, PointTask, run_point

__all__ = ["MAX_ATTEMPTS", "LocalPool", "RayCluster"]

#: Times a run is started before a dying worker makes it count as failed.
MAX_ATTEMPTS = 3

OnRow = Callable[[dict[str, Any]], None]


def _lost(task: PointTask, why: str) -> dict[str, Any]:
    return {"run": task.index, **task.parameters, "status": FAILED, "error": why, "recording": task.recording}


class LocalPool:
    """Runs on this machine, `workers` at a time, each in its own process (spawned, not forked:
    the engine's threads and HDF5 do not survive a fork)."""

    def __init__(self, workers: int | None = None) -> None:
        self.workers = max(1, workers or os.cpu_count() or 1)

    def threads_per_run(self) -> int:
        return max(1, (os.cpu_count() or 1) // self.workers)

    def run(self, tasks: Sequence[PointTask], on_row: OnRow) -> None:
        remaining = {t.index: t for t in tasks}
        deaths: Counter[int] = Counter()
        while remaining:
            broken = False
            context = multiprocessing.get_context("spawn")
            with ProcessPoolExecutor(max_workers=min(self.workers, len(remaining)), mp_context=context) as pool:
                futures = {pool.submit(run_point, t): t for t in remaining.values()}
                for future in as_completed(futures):
                    task = futures[future]
                    try:
                        row = future.result()
                    except BrokenProcessPool:
                        broken = True
                        continue
                    except Exception as e:  # the worker raised: report it in the run's row
                        row = _lost(task, f"{type(e).__name__}: {e}")
                    remaining.pop(task.index, None)
                    on_row(row)
            if broken:
                # A worker died. The runs it may have been running have started files; runs never
                # started have none, and go again without counting.
                for index, task in list(remaining.items()):
                    if Path(task.recording).exists():
                        deaths[index] += 1
                        if deaths[index] >= MAX_ATTEMPTS:
                            remaining.pop(index)
                            on_row(_lost(task, f"its worker died {MAX_ATTEMPTS} times"))


class RayCluster:
    """Runs as Ray tasks: ``address="auto"`` starts a local Ray instance (or joins the one
    ``RAY_ADDRESS`` names), another address joins that cluster. Each run is one task of one CPU;
    the recordings are written where the tasks run, so on a cluster the output folder must be on a
    file system every node shares."""

    def __init__(self, address: str = "auto", workers: int | None = None) -> None:
        self.address = address
        self.workers = workers

    def threads_per_run(self) -> int:
        return 1

    def run(self, tasks: Sequence[PointTask], on_row: OnRow) -> None:
        try:
            import ray
        except ImportError:
            raise GelatinaError("running a sweep on Ray needs Ray: pip install 'gelatina[sweep]'") from None
        started_here = not ray.is_initialized()
        if started_here:
            options: dict[str, Any] = {"log_to_driver": False, "include_dashboard": False}
            if self.address != "auto":
                options["address"] = self.address
            elif self.workers:
                options["num_cpus"] = self.workers
            ray.init(**options)
        try:
            remote = ray.remote(num_cpus=1, max_retries=MAX_ATTEMPTS - 1)(run_point)
            pending = {remote.remote(t): t for t in tasks}
            while pending:
                done, _ = ray.wait(list(pending), num_returns=1)
                for ref in done:
                    task = pending.pop(ref)
                    try:
                        row = ray.get(ref)
                    except ray.exceptions.RayError as e:
                        row = _lost(task, f"{type(e).__name__}: {str(e).splitlines()[0] if str(e) else ''}")
                    on_row(row)
        finally:
            if started_here:
                ray.shutdown()
