"""One run of a sweep, as a worker (a local process or a Ray task) runs it: the point's scene
file, the recording it writes (resumed when a killed worker left it), its row of the summary."""

from __future__ import annotations

import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from gelatina.errors import DamagedRecordingError, GelatinaError

__all__ = ["COMPLETE", "FAILED", "PointTask", "run_point"]

#: A run's status in the summary.
COMPLETE = "complete"
FAILED = "failed"


@dataclass(frozen=True)
class PointTask:
    """What a worker needs: no objects of the parent, so it pickles small and runs anywhere the
    files can be reached (a local Ray instance, or a cluster with a shared file system)."""

    #: The point's index in the sweep.
    index: int
    #: Its scene file (written by the parent) and the recording it writes.
    scene_file: str
    recording: str
    #: The point's parameter values, path → value (for its row).
    parameters: dict[str, Any]
    #: Metrics: built-in names, ``module:function`` or picklable functions.
    metrics: tuple[Any, ...] = ()
    #: Engine threads for this run (RAYON_NUM_THREADS), so that workers share the cores.
    threads: int | None = None


def _set_aside(path: Path) -> Path:
    """Renames a damaged recording to ``NAME.damaged-K.h5`` (the first K free) and returns the
    new path."""
    for k in range(1, 1000):
        target = path.with_name(f"{path.stem}.damaged-{k}{path.suffix}")
        if not target.exists():
            path.rename(target)
            return target
    raise GelatinaError(f"{path}: damaged, and 999 damaged copies of it are already beside it")


def run_point(task: PointTask) -> dict[str, Any]:
    """Runs (or resumes, or only reads when complete) the point's recording and returns its row.
    A scene or engine error is reported in the row (status ``failed``); anything else — a killed
    worker — is the executor's to retry."""
    if task.threads is not None:
        # Before the engine's thread pool starts (the first parallel loop), not after.
        os.environ.setdefault("RAYON_NUM_THREADS", str(task.threads))
    from gelatina.scene import Scene
    from gelatina.sweeps.metrics import evaluate

    row: dict[str, Any] = {"run": task.index, **task.parameters}
    started = time.perf_counter()
    try:
        scene = Scene.from_toml(Path(task.scene_file))
        try:
            rec = scene.simulate(resume=task.recording, progress=False)
        except DamagedRecordingError:
            # A worker killed while HDF5 wrote the file's metadata (a broken pool stops every
            # worker): nothing in it can be resumed, so the run starts again; the damaged file
            # stays beside it for whoever wants to look.
            _set_aside(Path(task.recording))
            rec = scene.simulate(resume=task.recording, progress=False)
    except GelatinaError as e:
        return row | {"status": FAILED, "error": str(e), "recording": task.recording}
    st = rec.stats
    row |= {
        "status": COMPLETE,
        "frames": rec.frame_count,
        "steps": int(st.get("steps", 0)),
        "rejected": int(st.get("rejected", 0)),
        "wall_time": float(st.get("wall_time", time.perf_counter() - started)),
        "audit_drift": float(st.get("audit_drift", float("nan"))),
        "audit_relative_drift": float(st.get("audit_relative_drift", float("nan"))),
        "resumed_after_frame": int(st.get("resumed_after_frame", -1)),
    }
    row |= evaluate(task.metrics, rec)
    return row | {"error": "", "recording": task.recording}
