"""The run loop: advance the engine to each frame time, audit, and record."""

from __future__ import annotations

import dataclasses
import math
import time
from functools import partial
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

from gelatina import _core
from gelatina.errors import GelatinaError
from gelatina.interruption import RunInterrupted, interruptible
from gelatina.recording import (
    ENERGY_KEYS,
    ENERGY_SCALE_FLOOR,
    STATUS_COMPLETE,
    STATUS_INTERRUPTED,
    EnergyAudit,
    Recording,
    RecordingWriter,
    ResumePoint,
    load,
    recording_status,
)
from gelatina.scene_geometry import Colliders, RenderSurfaces, TetMaterials
from gelatina.scene_writer import scene_text

if TYPE_CHECKING:
    from gelatina.model import Model
    from gelatina.scene import Scene
    from gelatina.settings import RunSettings

__all__ = ["Progress", "frame_times", "run", "run_static"]

#: Frame times within this fraction of a frame of the duration count as reaching it.
FRAME_TIME_SLACK = 1e-9
#: A frame's checkpoint is skipped while the last one took more than this fraction of the wall
#: time since it was written (the next frames' then go back to checkpointing).
CHECKPOINT_MAX_OVERHEAD = 0.05
#: The per-frame series the run's summary is computed from.
SUMMARY_SERIES = ("frames/constraint_drift", "frames/inverted_tets", *(f"energy/{k}" for k in ENERGY_KEYS))


class Progress(Protocol):
    """Receives one call per frame (for progress bars)."""

    def __call__(self, frame: int, frame_count: int, t: float, stats: dict[str, float]) -> None: ...


def frame_times(duration: float, fps: float) -> np.ndarray:
    """Frame times k / fps for k = 0 … floor(duration · fps): 1.8 s at 60 fps gives 109 frames."""
    if not (math.isfinite(duration) and duration > 0):
        raise GelatinaError(f"duration = {duration} is invalid: use a positive number of seconds")
    if not (math.isfinite(fps) and fps > 0):
        raise GelatinaError(f"fps = {fps} is invalid: use a positive number of frames per second")
    count = math.floor(duration * fps + FRAME_TIME_SLACK) + 1
    return np.arange(count, dtype=np.float64) / fps


def run(
    scene: Scene, model: Model, settings: RunSettings, *, progress: Progress | None = None, resume: bool = False
) -> Recording:
    """Simulates `model` as `settings` say and returns its recording (written frame by frame to
    ``settings.output`` when it is set); with ``settings.static``, solves for its static
    equilibrium instead (a one-frame recording). With `resume`, a recording already at
    ``settings.output`` left by a killed or interrupted run of the same scene and settings goes
    on from its last checkpoint, bit for bit as the uninterrupted run (a complete one is
    returned as it is, and a missing one is started)."""
    settings = settings.resolved(model)
    if resume and settings.output is None:
        raise GelatinaError("resume needs the recording to go on with: give the output file")
    resume = resume and Path(str(settings.output)).exists()
    if settings.static:
        # One frame: a complete one is kept, otherwise there is nothing to go on from.
        if resume and recording_status(Path(str(settings.output))) == STATUS_COMPLETE:
            return load(str(settings.output))
        return run_static(scene, model, settings.replace(overwrite=True) if resume else settings)
    times = frame_times(settings.duration, settings.fps)
    sim = _core.Simulator(
        model._core,
        settings.integrator,
        settings.rtol,
        settings.atol,
        settings.max_step,
        settings.step,
        step_control=settings.step_control.as_tuple(),
        implicit=settings.implicit_tuple(),
    )
    sim.set_stop_time(float(times[-1]))
    rec = _Recorder(scene, model, settings, float(times[-1]), resume=resume)
    if rec.point.complete:
        return load(rec.output)  # type: ignore[arg-type]
    try:
        if rec.point.words is not None:
            try:
                sim.restore(rec.point.words)
            except GelatinaError as e:
                raise GelatinaError(f"{settings.output}: cannot resume from its checkpoint: {e}") from None
        if resume:
            rec.go_on()
        with interruptible() as stop:
            for k in range(rec.point.frame + 1, len(times)):
                t = float(times[k])
                stop.call(partial(sim.advance_to, t))
                stats = sim.stats()
                rec.append(sim, t, stats)
                if progress is not None:
                    progress(k, len(times), t, stats)
                if stop.requested:
                    rec.checkpoint_last(sim)
                    break
    except BaseException:
        rec.abort()
        raise
    summary = _summary(sim.stats(), rec.running, wall=rec.wall(), events=len(model._core.event_times))
    if rec.point.frame >= 0:
        summary["resumed_after_frame"] = rec.point.frame
    if stop.requested:
        # Stopped by a signal after a whole frame (checkpointed): the file is closed, marked
        # interrupted.
        frames = rec.running.frames
        rec.finish(summary | {"interrupted": stop.signal_name}, status=STATUS_INTERRUPTED)
        raise RunInterrupted(str(stop.signal_name), frames, float(times[frames - 1]), settings.output)
    return rec.finish(summary)


def run_static(scene: Scene, model: Model, settings: RunSettings) -> Recording:
    """The static equilibrium of `model` under its loads (docs/physics.md §8.5) as a one-frame
    recording: positions, reactions at pinned and prescribed vertices, and the energies there;
    its summary has the residual force, the load steps and Newton's iterations."""
    rec = _Recorder(scene, model, settings, 0.0, static=True)
    try:
        solution = _core.solve_static(model._core, implicit=settings.implicit_tuple())
        # A simulator standing at the equilibrium gives the frame's audit and series.
        sim = _core.Simulator(model._core, "rkf45", x=solution["x"])
        stats = sim.stats()
        rec.append(sim, 0.0, stats, reactions=np.asarray(solution["reactions"]))
    except BaseException:
        rec.abort()
        raise
    summary = _summary(stats, rec.running, wall=rec.wall(), events=0)
    summary |= {
        "static": True,
        "residual": float(solution["residual"]),
        "load_scale": float(solution["load_scale"]),
        "load_steps": int(solution["load_steps"]),
        "newton_iterations": int(solution["newton_iterations"]),
    }
    return rec.finish(summary)


class _Recorder:
    """Collects a run's frames: into the HDF5 file as they come when the settings name one, and
    in memory otherwise (with a file, only what the summary needs stays in memory, and the
    engine's checkpoint is stored after each frame, unless writing checkpoints would take more
    than :data:`CHECKPOINT_MAX_OVERHEAD` of the run's time; then after fewer frames, always after
    the last). With `resume`, the file at the output goes on from its last checkpoint."""

    def __init__(
        self,
        scene: Scene,
        model: Model,
        settings: RunSettings,
        duration: float,
        *,
        static: bool = False,
        resume: bool = False,
    ) -> None:
        self.model, self.settings = model, settings
        self.attrs: dict[str, Any] = {
            # The complete scene, self-contained (meshes inline) with this run's settings, so
            # that `gelatina run --from` reruns it; and the text it was read from, if any.
            "scene": scene_text(scene, settings=settings.replace(output=None), allow_incomplete=True),
            "scene_source": scene.source_text or "",
            "fps": float(settings.fps),
            "duration": duration,
            "integrator": "static" if static else settings.integrator,
            "rtol": float(settings.rtol),
            "atol": float(settings.atol),
            "fixed_step": float(settings.step) if settings.step is not None and not static else float("nan"),
            "mass": scene.mass,
            "gravity": np.asarray(scene.gravity, dtype=np.float64),
            "scene_fingerprint": model.fingerprint or "",
            "settings_fingerprint": _settings_fingerprint(settings),
        }
        self.render = RenderSurfaces.of_scene(scene)
        self.materials = TetMaterials.of_scene(scene)
        self.colliders = Colliders.of_scene(scene)
        self.reaction_vertices = model.reaction_vertices
        self.constraint_names = model.constraint_names
        self.constraint_vertices = model._core.constraint_vertices
        # Contacts and impulses are recorded whenever anything can collide, draining the
        # simulator's impulse list at every frame.
        self.collides = model._core.detects_collisions
        self.output = None if settings.output is None else Path(settings.output)
        self.writer: RecordingWriter | None = None
        self.point = ResumePoint(frame=-1, words=None)
        #: Every frame's values, for a run kept in memory (its recording); none with a file.
        self.series: dict[str, list[Any]] = {}
        self.running = _RunningSummary()
        self._checkpoint_cost = 0.0
        self._checkpoint_end = time.perf_counter()
        self._checkpointed = -1
        if self.output is not None and resume:
            self.writer, self.point = RecordingWriter.reopen(
                self.output, self.attrs | {"gelatina_version": _core.__version__}
            )
            if self.writer is not None:
                self._read_series(self.writer.file, self.point.frame + 1)
        elif self.output is not None:
            self.writer = RecordingWriter(
                self.output,
                rest_positions=model.rest_positions,
                tets=model.tets,
                surface_faces=model.surface_faces,
                pinned=model.pinned_vertices,
                bodies=model._core.bodies,
                attrs=self.attrs,
                reaction_vertices=self.reaction_vertices,
                constraint_names=self.constraint_names,
                constraint_vertices=self.constraint_vertices,
                store_velocities=settings.store_velocities,
                store_energy_density=settings.store_energy_density,
                render=self.render,
                materials=self.materials,
                colliders=self.colliders,
                overwrite=settings.overwrite,
            )
        self.start = time.perf_counter()

    def go_on(self) -> None:
        """A resumed file starts taking frames again (see RecordingWriter.go_on)."""
        assert self.writer is not None
        self.writer.go_on()

    def _read_series(self, f: Any, count: int) -> None:
        """The summary's running values over the frames a resumed file keeps."""
        series = {name: f[name][:count] if name in f else np.zeros((count, 0)) for name in SUMMARY_SERIES}
        for k in range(count):
            self.running.add({name: values[k] for name, values in series.items()})

    def wall(self) -> float:
        return time.perf_counter() - self.start

    def append(self, sim: Any, t: float, stats: dict[str, Any], *, reactions: np.ndarray | None = None) -> None:
        model, settings = self.model, self.settings
        audit = sim.audit()
        if self.reaction_vertices or self.constraint_names:
            frame_reactions, constraint_forces, constraint_drift = sim.constraints()
        else:
            frame_reactions, constraint_forces, constraint_drift = np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0)
        if reactions is not None:
            frame_reactions = reactions
        frame: dict[str, Any] = {}
        if self.collides:
            frame["contacts"] = sim.contacts()
            frame["impulses"] = sim.impulses()
        positions = sim.positions()
        frame |= {
            "frames/time": t,
            "frames/positions": positions,
            "frames/reactions": frame_reactions,
            "frames/constraint_forces": constraint_forces,
            "frames/constraint_drift": constraint_drift,
            "frames/steps": int(stats["steps"]),
            "frames/rejected": int(stats["rejected"]),
            "frames/step_size": float(stats["last_step"]),
            "frames/inverted_tets": model._core.inverted_tet_count(positions),
        }
        if settings.store_velocities:
            frame["frames/velocities"] = sim.velocities()
        if settings.store_energy_density:
            frame["frames/energy_density"] = model.energy_density(positions).astype(np.float32)
        for key in ENERGY_KEYS:
            frame[f"energy/{key}"] = audit[key]
        if self.writer is not None:
            self.writer.append(frame)
        self.running.add(frame)
        if self.writer is None:
            for name in frame:
                self.series.setdefault(name, []).append(frame[name])
        if self.writer is not None and reactions is None:
            self._checkpoint(sim, force=False)

    def checkpoint_last(self, sim: Any) -> None:
        """The checkpoint of the last frame written, if it was skipped (a run stopped there)."""
        if self.writer is not None and self._checkpointed != self.writer.frame_count - 1:
            self._checkpoint(sim, force=True)

    def _checkpoint(self, sim: Any, *, force: bool) -> None:
        """The engine's checkpoint after the frame just written, unless the last one took more
        than CHECKPOINT_MAX_OVERHEAD of the time since (or `force`)."""
        assert self.writer is not None
        started = time.perf_counter()
        if not force and self._checkpoint_cost > CHECKPOINT_MAX_OVERHEAD * (started - self._checkpoint_end):
            return
        frame = self.writer.frame_count - 1
        self.writer.checkpoint(frame, sim.checkpoint())
        self._checkpointed = frame
        self._checkpoint_end = time.perf_counter()
        self._checkpoint_cost = self._checkpoint_end - started

    def abort(self) -> None:
        if self.writer is not None:
            self.writer.abort()

    def finish(self, summary: dict[str, Any], *, status: int = STATUS_COMPLETE) -> Recording:
        if self.writer is not None:
            self.writer.finish(summary, status=status)
            return load(self.output)  # type: ignore[arg-type]
        model, settings, series = self.model, self.settings, self.series
        count = len(series["frames/time"])
        return Recording(
            path=None,
            attrs=self.attrs,
            rest_positions=model.rest_positions,
            tets=model.tets,
            surface_faces=model.surface_faces,
            pinned=np.asarray(model.pinned_vertices, dtype=np.int64),
            bodies=model.bodies,
            times=np.asarray(series["frames/time"]),
            positions=np.stack(series["frames/positions"]),
            velocities=np.stack(series["frames/velocities"]) if settings.store_velocities else None,
            energy_density=np.stack(series["frames/energy_density"]) if settings.store_energy_density else None,
            reactions=np.stack(series["frames/reactions"]),
            energy=_energy(series),
            reaction_vertices=np.asarray(self.reaction_vertices, dtype=np.int64),
            constraint_names=self.constraint_names,
            constraint_vertices=np.asarray(self.constraint_vertices, dtype=np.int64),
            constraint_forces=np.stack(series["frames/constraint_forces"]),
            constraint_drift=np.stack(series["frames/constraint_drift"]),
            contacts=_ragged(series.get("contacts"), count),
            impulses=_ragged(series.get("impulses"), count),
            frame_steps=np.asarray(series["frames/steps"], dtype=np.int64),
            frame_rejected=np.asarray(series["frames/rejected"], dtype=np.int64),
            frame_step_size=np.asarray(series["frames/step_size"]),
            frame_inverted_tets=np.asarray(series["frames/inverted_tets"], dtype=np.int64),
            stats=summary,
            complete=True,
            render=self.render,
            materials=self.materials,
            colliders=self.colliders,
        )


def _energy(series: dict[str, list[Any]]) -> EnergyAudit:
    return EnergyAudit(*(np.asarray(series[f"energy/{k}"], dtype=np.float64) for k in ENERGY_KEYS))


class _RunningSummary:
    """The frames' part of a run's summary as running values, so that a long run written to a
    file keeps nothing per frame in memory: the audit's drift and the energy it is relative to
    (as :class:`EnergyAudit` computes them over a whole recording, in the same order), the
    largest constraint drift and count of inverted tets."""

    #: The audit's terms whose size counts as energy moved (besides kinetic, elastic, dissipated
    #: and the change of the gravitational), in EnergyAudit.scale's order.
    WORKS = (
        "drag_dissipated",
        "external_work",
        "prescribed_work",
        "constraint_work",
        "numerical_dissipated",
        "barrier_energy",
    )

    def __init__(self) -> None:
        self.frames = 0
        self.first_total = self.first_gravitational = 0.0
        self.audit_drift = self.scale = self.max_constraint_drift = 0.0
        self.max_inverted_tets = 0

    def add(self, frame: dict[str, Any]) -> None:
        """One frame's values (the names of SUMMARY_SERIES)."""
        e = {k: float(frame[f"energy/{k}"]) for k in ENERGY_KEYS}
        if self.frames == 0:
            self.first_total, self.first_gravitational = e["total"], e["gravitational"]
        self.frames += 1
        self.audit_drift = max(self.audit_drift, abs(e["total"] - self.first_total))
        works = 0.0
        for k in self.WORKS:
            works += abs(e[k])
        moved = (
            e["kinetic"] + e["elastic"] + e["dissipated"] + abs(e["gravitational"] - self.first_gravitational) + works
        )
        self.scale = max(self.scale, moved)
        drift = np.asarray(frame["frames/constraint_drift"])
        if drift.size:
            self.max_constraint_drift = max(self.max_constraint_drift, float(drift.max()))
        self.max_inverted_tets = max(self.max_inverted_tets, int(frame["frames/inverted_tets"]))


def _summary(stats: dict[str, float], running: _RunningSummary, *, wall: float, events: int) -> dict[str, Any]:
    """The run's summary (stored in the recording and printed by ``gelatina run``), from the
    engine's counters and the frames' running values."""
    return {
        "events": events,
        "steps": int(stats["steps"]),
        "rejected": int(stats["rejected"]),
        "rejected_error": int(stats["rejected_error"]),
        "rejected_stage": int(stats["rejected_stage"]),
        "rhs_evaluations": int(stats["rhs_evaluations"]),
        "min_step": float(stats["min_step"]),
        "max_step": float(stats["max_step"]),
        "collision_seconds": float(stats["collision_seconds"]),
        "pair_searches": int(stats["pair_searches"]),
        "pair_candidates": int(stats["pair_candidates"]),
        "newton_iterations": int(stats["newton_iterations"]),
        "line_search_cuts": int(stats["line_search_cuts"]),
        "factorizations": int(stats["factorizations"]),
        "newton_seconds": {
            phase: float(stats[f"{phase}_seconds"]) for phase in ("assembly", "factor", "solve", "line_search")
        },
        "barrier_contact": {
            key: stats[key]
            for key in (
                "contact_searches",
                "contact_candidates",
                "ccd_queries",
                "pair_hessians",
                "contact_search_seconds",
                "contact_pair_seconds",
                "friction_passes",
                "friction_residual",
                "barrier_stiffness_scale",
            )
        },
        "linear_solver": str(stats.get("linear_solver", "")),
        "factor_nnz": int(stats.get("factor_nnz", 0)),
        "wall_time": wall,
        "frames": running.frames,
        "audit_drift": running.audit_drift,
        "audit_relative_drift": running.audit_drift / max(running.scale, ENERGY_SCALE_FLOOR) if running.frames else 0.0,
        "max_constraint_drift": running.max_constraint_drift,
        "max_inverted_tets": running.max_inverted_tets,
    }


def _ragged(
    frames: list[tuple[list[int], np.ndarray]] | None, count: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """Per-frame (vertices, values) lists as (row count after each frame, vertices, values)."""
    if frames is None:
        return None
    end = np.cumsum([len(v) for v, _ in frames]).astype(np.int64)
    vertices = np.concatenate([np.asarray(v, np.int64) for v, _ in frames]) if count else np.zeros(0, np.int64)
    values = np.concatenate([np.asarray(x).reshape(-1, 3) for _, x in frames]) if count else np.zeros((0, 3))
    return end, vertices, values


def _settings_fingerprint(settings: RunSettings) -> str:
    """The fingerprint of the settings a resumed run must share with the run it goes on from:
    all but where the recording goes (the output, whether it may be replaced)."""
    from gelatina.fingerprint import fingerprint

    return fingerprint(dataclasses.replace(settings, output=None, overwrite=False))
