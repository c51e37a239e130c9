"""The recording file: an HDF5 file written frame by frame, readable after a crash.

Layout (format ``gelatina-recording`` version 3; all lengths in m, times in s, energies in J,
forces in N):

- attributes of ``/``: ``format``, ``format_version``, ``gelatina_version``, ``scene`` (the complete
  scene as scene-file text with the run's settings, meshes inline), ``scene_source`` (the scene
  file's own text, "" from Python),
  ``fps``, ``duration``, ``integrator``, ``rtol``, ``atol``, ``mass``, ``gravity``,
  ``scene_fingerprint``, ``settings_fingerprint``
- ``/mesh/rest_positions`` (n,3), ``/mesh/tets`` (k,4), ``/mesh/surface_faces`` (f,3), ``/mesh/pinned`` (p,),
  ``/mesh/reaction_vertices`` (r,): the pinned vertices, then the prescribed ones
- ``/constraints/name`` (c,), ``/constraints/vertex`` (c,): each constraint and the vertex its
  reported force acts on
- ``/mesh/tet_material`` (k,): each tet's index into ``/materials/name`` (m,) (version 3)
- ``/render/{vertices (r,4), weights (r,4), faces (f,3), body_vertex_start, body_vertex_count,
  body_face_start, body_face_count, embedded (b,)}``: every body's render surface, stored once
  (render vertex i = Σ weights[i,k] · positions[vertices[i,k]]; a body without one of its own has
  its simulation surface there, ``embedded`` False) (version 3)
- ``/colliders/{plane_points, plane_normals (p,3), obstacle_vertices (v,3), obstacle_faces (f,3),
  obstacle_face_start (o,)}``: the static colliders, for drawing (version 3)
- ``/bodies/name`` (b,), ``/bodies/vertex_start``, ``vertex_count``, ``tet_start``, ``tet_count`` (b,)
- ``/frames/time`` (F,), ``/frames/positions`` (F,n,3), ``/frames/velocities`` (F,n,3, optional),
  ``/frames/reactions`` (F,r,3) force of each pin and prescribed path on the body,
  ``/frames/constraint_forces`` (F,c,3), ``/frames/constraint_drift`` (F,c) violation |h| [m],
  ``/frames/energy_density`` (F,k) float32 strain energy density of
  each tet [J/m³] (optional), ``/frames/steps``, ``/frames/rejected`` (F,) cumulative counts,
  ``/frames/step_size`` (F,) last accepted step, ``/frames/inverted_tets`` (F,) tets with zero or
  negative volume (materials without a volume barrier may pass through zero)
- ``/contacts/{frame_end (F,), vertex (N,), force (N,3)}``: the contacts in force at each frame
  (rows frame_end[k−1]:frame_end[k]); ``/impulses/{frame_end, vertex, impulse}`` likewise for the
  impact impulses since the frame before [N·s]
- ``/energy/{kinetic,elastic,gravitational,dissipated,drag_dissipated,external_work,prescribed_work,
  constraint_work,contact_dissipated,barrier_energy,numerical_dissipated,total}`` (F,)
- ``/resume/{words_0, words_1}`` (w,) uint64 and ``/resume/slots`` (2, 3): two engine
  checkpoints and, per slot, its frame + 1 (0: empty), length and BLAKE2b-64 checksum; a resumed
  run goes on from the newest whole one (docs/reliability.md); dropped when the run completes
- ``/status`` (1,): 0 while running (or its writer was killed or failed), 1 when the run finished,
  2 when SIGINT/SIGTERM stopped it after a whole frame; ``/summary`` attributes once it finished
  or was interrupted.

The file is written in HDF5's single-writer/multiple-reader mode and flushed after every frame, so
``/frames/time`` always holds only frames whose data is complete. A frame counts once its time is
written, and the time is written last.

Version 1 files (before constraints and external forces) read with zero work terms and no
constraints; version 1 and 2 files read with the simulation surfaces as render surfaces, one
material per body and no colliders.
"""

from __future__ import annotations

import hashlib
import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, NoReturn

import h5py
import numpy as np
from numpy.typing import NDArray

from gelatina import _core

try:
    import resource
except ImportError:  # pragma: no cover - not on Unix: no file-size limit to heed
    resource = None  # type: ignore[assignment]
from gelatina.errors import DamagedRecordingError, RecordingError
from gelatina.hdf5_check import check_superblock, clear_write_flags
from gelatina.model import BodyInfo
from gelatina.output_lock import OutputLock
from gelatina.scene_geometry import Colliders, RenderSurfaces, TetMaterials

if TYPE_CHECKING:
    from gelatina.scene import Scene
    from gelatina.viewer.embed import InlinePlayer

#: HDF5's chunk cache per dataset while writing [bytes]: room for the chunk each series is
#: filling. HDF5's default (1 MB per dataset) keeps written chunks that nothing reads again, and
#: filled over a long run it held about 30 MB across the recording's 30 datasets
#: (docs/benchmarks.md, soak).
WRITE_CHUNK_CACHE_BYTES = 1 << 16
#: Checkpoint slots: each checkpoint goes into the slot not holding the newest, so a run killed
#: while writing one keeps the other whole.
CHECKPOINT_SLOTS = 2
#: Words per chunk of a checkpoint slot's dataset.
CHECKPOINT_CHUNK_WORDS = 1 << 14
#: The run identity a resume compares, attribute by attribute, before the fingerprints.
RESUME_SETTINGS = ("integrator", "rtol", "atol", "fixed_step", "fps", "duration")

#: Per-frame series a writer's caller may leave out, with the value stored then.
SERIES_DEFAULTS: dict[str, Any] = {"frames/inverted_tets": 0}

__all__ = ["FORMAT", "FORMAT_VERSION", "EnergyAudit", "Recording", "RecordingWriter", "load"]

FORMAT = "gelatina-recording"
FORMAT_VERSION = 3
#: Energy components stored per frame.
ENERGY_KEYS = (
    "kinetic",
    "elastic",
    "gravitational",
    "dissipated",
    "drag_dissipated",
    "external_work",
    "prescribed_work",
    "constraint_work",
    "contact_dissipated",
    "barrier_energy",
    "numerical_dissipated",
    "total",
)
#: Denominator floor for the relative audit drift [J], so a body at rest does not divide by zero.
ENERGY_SCALE_FLOOR = 1e-300


@dataclass(frozen=True)
class EnergyAudit:
    """Per-frame energies [J], each (F,). The balance ``total = kinetic + elastic + gravitational
    + barrier_energy + dissipated + drag_dissipated + contact_dissipated + numerical_dissipated −
    external_work − prescribed_work − constraint_work`` stays constant up to the integration
    error."""

    kinetic: NDArray[np.float64]
    elastic: NDArray[np.float64]
    gravitational: NDArray[np.float64]
    #: Dissipated by internal viscosity.
    dissipated: NDArray[np.float64]
    #: Taken by drag (negative when wind does net work).
    drag_dissipated: NDArray[np.float64]
    #: Done by point forces, impulses, springs and callbacks.
    external_work: NDArray[np.float64]
    #: Done by prescribed motion.
    prescribed_work: NDArray[np.float64]
    #: Done by constraint forces (drift corrections, soft constraints).
    constraint_work: NDArray[np.float64]
    #: Taken by contacts: impacts and friction (under implicit steps: the barrier's friction and damping).
    contact_dissipated: NDArray[np.float64]
    #: Under implicit steps, the change of the energy stored in the contact barrier since the start.
    barrier_energy: NDArray[np.float64]
    #: Taken by the implicit methods' numerical damping (zero for the explicit ones).
    numerical_dissipated: NDArray[np.float64]
    total: NDArray[np.float64]

    @property
    def drift(self) -> NDArray[np.float64]:
        """total − total at the first frame [J]."""
        return self.total - self.total[0] if self.total.size else self.total

    @property
    def scale(self) -> float:
        """Energy that moves around in the run: max over frames of kinetic + elastic + dissipated
        + |gravitational change| + |drag| + |each work| [J]; the reference for relative drift."""
        if not self.total.size:
            return 0.0
        g = np.abs(self.gravitational - self.gravitational[0])
        works = sum(
            np.abs(w)
            for w in (
                self.drag_dissipated,
                self.external_work,
                self.prescribed_work,
                self.constraint_work,
                self.numerical_dissipated,
                self.barrier_energy,
            )
        )
        return float(np.max(self.kinetic + self.elastic + self.dissipated + g + works))

    @property
    def relative_drift(self) -> float:
        """max |drift| / scale."""
        if not self.total.size:
            return 0.0
        return float(np.max(np.abs(self.drift)) / max(self.scale, ENERGY_SCALE_FLOOR))


#: A body's range of vertices and tets (the model's own record of it).
BodyRecord = BodyInfo


class Recording:
    """A finished or partial run: rest mesh, per-frame times and positions, energy audit, stats."""

    def __init__(
        self,
        *,
        path: Path | None,
        attrs: dict[str, Any],
        rest_positions: NDArray[np.float64],
        tets: NDArray[np.int64],
        surface_faces: NDArray[np.int64],
        pinned: NDArray[np.int64],
        bodies: list[BodyRecord],
        times: NDArray[np.float64],
        positions: NDArray[np.float64],
        velocities: NDArray[np.float64] | None,
        energy_density: NDArray[np.float32] | None,
        reactions: NDArray[np.float64],
        energy: EnergyAudit,
        reaction_vertices: NDArray[np.int64] | None = None,
        constraint_names: list[str] | None = None,
        constraint_vertices: NDArray[np.int64] | None = None,
        constraint_forces: NDArray[np.float64] | None = None,
        constraint_drift: NDArray[np.float64] | None = None,
        contacts: tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.float64]] | None = None,
        impulses: tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.float64]] | None = None,
        frame_steps: NDArray[np.int64],
        frame_rejected: NDArray[np.int64],
        frame_step_size: NDArray[np.float64],
        stats: dict[str, Any],
        complete: bool,
        frame_inverted_tets: NDArray[np.int64] | None = None,
        render: RenderSurfaces | None = None,
        materials: TetMaterials | None = None,
        colliders: Colliders | None = None,
        status: str | None = None,
    ) -> None:
        self.path = path
        self.attrs = attrs
        self.rest_positions = rest_positions
        self.tets = tets
        self.surface_faces = surface_faces
        self.pinned = pinned
        self.bodies = bodies
        self.times = times
        self.positions = positions
        self.velocities = velocities
        #: Strain energy density of each tet at each frame [J/m³], (F, k) float32, if stored.
        self.energy_density = energy_density
        #: Force of each pin and prescribed path on the body per frame [N], (F, r, 3), in the
        #: order of ``reaction_vertices``.
        self.reactions = reactions
        #: Vertices with a reaction: the pinned ones, then the prescribed ones.
        self.reaction_vertices = reaction_vertices if reaction_vertices is not None else pinned
        #: Names of the constraints.
        self.constraint_names = constraint_names or []
        #: The vertex each constraint's force acts on, (c,).
        self.constraint_vertices = constraint_vertices if constraint_vertices is not None else np.zeros(0, np.int64)
        frames = times.shape[0]
        c = len(self.constraint_names)
        #: Force each constraint exerts on its vertex per frame [N], (F, c, 3).
        self.constraint_forces = constraint_forces if constraint_forces is not None else np.zeros((frames, c, 3))
        #: Violation |h| of each constraint per frame [m], (F, c).
        self.constraint_drift = constraint_drift if constraint_drift is not None else np.zeros((frames, c))
        empty = (np.zeros(frames, np.int64), np.zeros(0, np.int64), np.zeros((0, 3)))
        self._contacts = contacts if contacts is not None else empty
        self._impulses = impulses if impulses is not None else empty
        self.energy = energy
        self.frame_steps = frame_steps
        self.frame_rejected = frame_rejected
        self.frame_step_size = frame_step_size
        #: Number of inverted tets (volume ≤ 0) at each frame, (F,).
        self.frame_inverted_tets = (
            frame_inverted_tets if frame_inverted_tets is not None else np.zeros(frames, np.int64)
        )
        self.stats = stats
        self.complete = complete
        #: "complete", "interrupted" (stopped by SIGINT/SIGTERM after a whole frame) or
        #: "incomplete" (being written, or its writer was killed or failed).
        self.status = status or ("complete" if complete else "incomplete")
        #: Every body's render surface (its own, or its simulation surface).
        self.render = render or RenderSurfaces.of_simulation_surfaces(rest_positions, tets, bodies)
        self.materials = materials or TetMaterials(
            [b.name for b in bodies],
            np.repeat(np.arange(len(bodies), dtype=np.int64), [b.tet_count for b in bodies]),
        )
        #: The static colliders (planes and obstacles), for drawing.
        self.colliders = colliders or Colliders.none()
        self._render_positions: NDArray[np.float64] | None = None

    @property
    def render_positions(self) -> NDArray[np.float64]:
        """Render vertex positions at every frame [m], (F, r, 3): all bodies' render surfaces in
        body order (computed once from the stored weights)."""
        if self._render_positions is None:
            self._render_positions = self.render.positions(self.positions)
        return self._render_positions

    @property
    def render_faces(self) -> NDArray[np.int64]:
        """Triangles over the render vertices, (f, 3)."""
        return self.render.faces

    @property
    def material_names(self) -> list[str]:
        """The scene's materials (region names for bodies with several)."""
        return self.materials.names

    @property
    def tet_material(self) -> NDArray[np.int64]:
        """Each tet's index into :attr:`material_names`, (k,)."""
        return self.materials.tet_material

    @property
    def tet_strain_energy(self) -> NDArray[np.float64] | None:
        """Strain energy of each tet at each frame [J], (F, k): the stored density times the
        tet's rest volume (None unless energy density was stored)."""
        if self.energy_density is None:
            return None
        x = self.rest_positions[self.tets]
        volume = np.einsum("ij,ij->i", x[:, 1] - x[:, 0], np.cross(x[:, 2] - x[:, 0], x[:, 3] - x[:, 0])) / 6.0
        energy: NDArray[np.float64] = np.asarray(self.energy_density, dtype=np.float64) * volume
        return energy

    @property
    def frame_count(self) -> int:
        return int(self.times.shape[0])

    @property
    def fps(self) -> float:
        return float(self.attrs.get("fps", 0.0))

    @property
    def scene_text(self) -> str:
        """The complete scene that made this recording, as scene-file text with the run's
        settings as its [simulation] table and meshes inline (its first line says what is left out
        when the scene had Python force callbacks; "" in recordings of earlier gelatinas)."""
        return str(self.attrs.get("scene", ""))

    def show(
        self, *, surface: str = "render", max_frames: int | None = None, height: int | None = None
    ) -> InlinePlayer:
        """Plays the recording inline in a Jupyter notebook (viser's recorded-scene player, a
        self-contained page: nothing keeps running). ``max_frames`` caps the frames it holds
        (default 240, the rest skipped evenly at the recording's speed); ``save(path)`` on the
        result writes the page as an .html file. Needs the ``view`` extra."""
        from gelatina.viewer.embed import MAX_EMBEDDED_FRAMES, PLAYER_HEIGHT, inline_player

        return inline_player(
            self, surface=surface, max_frames=max_frames or MAX_EMBEDDED_FRAMES, height=height or PLAYER_HEIGHT
        )

    def _repr_html_(self) -> str:
        from gelatina.notebook import recording_html

        return recording_html(self)

    @property
    def scene_source(self) -> str:
        """The scene file's text the run was read from ("" for a scene built in Python)."""
        return str(self.attrs.get("scene_source", ""))

    def scene(self) -> Scene:
        """The scene that made this recording, rebuilt from :attr:`scene_text`: ``rec.scene()
        .simulate()`` reruns it (the same frames, bit for bit). Refused, saying why, for a
        recording without a complete scene."""
        from gelatina.scene import Scene
        from gelatina.scene_writer import INCOMPLETE_MARK

        text = self.scene_text
        if not text:
            raise RecordingError(f"{self.path}: the recording holds no scene (written by an earlier gelatina)")
        if text.startswith(INCOMPLETE_MARK):
            what = text.splitlines()[0][len(INCOMPLETE_MARK) :].strip()
            raise RecordingError(f"{self.path}: its scene cannot be rebuilt: {what}")
        return Scene.from_toml(text)

    @staticmethod
    def _ragged(
        data: tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.float64]], frame: int
    ) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
        end, vertices, values = data
        stop = int(end[frame])
        start = int(end[frame - 1]) if frame > 0 else 0
        return vertices[start:stop], values[start:stop]

    def contact_forces(self, frame: int) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
        """The contact forces at `frame`: vertices (c,) and the force contacts push each with
        (c, 3) [N] (a vertex on a collider takes the whole contact force; a contact between two
        surfaces pushes the vertices of both primitives, weighted by where it touches them)."""
        return self._ragged(self._contacts, frame)

    def contact_impulses(self, frame: int) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
        """Impact impulses since the frame before: vertices (i,) and impulses (i, 3) [N·s]."""
        return self._ragged(self._impulses, frame)

    def body_positions(self, name: str) -> NDArray[np.float64]:
        """Positions of one body's vertices, (F, n_body, 3)."""
        for b in self.bodies:
            if b.name == name:
                return self.positions[:, b.vertex_start : b.vertex_start + b.vertex_count]
        raise RecordingError(f"the recording has no body named '{name}'")

    def __repr__(self) -> str:
        where = f" from {self.path}" if self.path else ""
        state = "complete" if self.complete else "incomplete"
        return f"Recording({self.frame_count} frames, {self.rest_positions.shape[0]} vertices, {state}{where})"


#: Room kept free beside a recording's next two frames for HDF5's metadata and closing [bytes].
SPACE_MARGIN_BYTES = 1 << 20

#: Values of ``/status``: being written (or the writer was killed), finished, stopped by a signal.
STATUS_RUNNING, STATUS_COMPLETE, STATUS_INTERRUPTED = 0, 1, 2
STATUS_NAMES = {STATUS_RUNNING: "incomplete", STATUS_COMPLETE: "complete", STATUS_INTERRUPTED: "interrupted"}


def recording_status(path: Path) -> int | None:
    """The status of the recording at `path` (STATUS_RUNNING while written or after a kill,
    STATUS_COMPLETE, STATUS_INTERRUPTED); None when it is not a readable recording."""
    try:
        with _open_for_reading(path) as f:
            return int(f["status"][0])
    except (RecordingError, OSError, KeyError):
        return None


def written_frames(path: Path) -> tuple[int, int | None]:
    """The whole frames of the recording at `path` and its status, read as a reader may while a
    run writes it: (0, None) when it cannot be read (yet)."""
    try:
        with _open_for_reading(path) as f:
            return _frame_count(f), int(f["status"][0])
    except (RecordingError, OSError, KeyError):
        return 0, None


def resume_frame(path: Path) -> int | None:
    """The frame after which a resumed run of the recording at `path` would go on (its newest
    whole checkpoint), read without changing the file; None when it has none."""
    try:
        with _open_for_reading(path) as f:
            frame = _resume_point(f).frame
    except (RecordingError, OSError, KeyError):
        return None
    return frame if frame >= 0 else None


@dataclass(frozen=True)
class ResumePoint:
    """Where a resumed run goes on: after frame `frame` (−1: from the start), from the engine's
    checkpoint `words` taken there (None from the start); `complete` for a finished run."""

    frame: int
    words: NDArray[np.uint64] | None
    complete: bool = False


def checkpoint_checksum(words: NDArray[np.uint64]) -> int:
    """A 64-bit checksum of a checkpoint's words (BLAKE2b), so a slot overwritten half-way by a
    killed run is told from a whole one."""
    digest = hashlib.blake2b(np.ascontiguousarray(words, dtype="<u8").tobytes(), digest_size=8).digest()
    return int.from_bytes(digest, "little")


def _frame_count(f: h5py.File) -> int:
    """Frames whose every series was written (the time is written last)."""
    frames, energy = f["frames"], f["energy"]
    lengths = [frames["time"].shape[0], frames["positions"].shape[0], frames["steps"].shape[0]]
    lengths += [energy[k].shape[0] for k in ENERGY_KEYS if k in energy]
    return int(min(lengths))


def _resume_point(f: h5py.File) -> ResumePoint:
    """The newest whole checkpoint of a frame the file holds (checked against its length and
    checksum); from the start when there is none."""
    frames = _frame_count(f)
    best = ResumePoint(frame=-1, words=None)
    resume = f.get("resume")
    if resume is None:
        return best
    for s, (frame1, length, checksum) in enumerate(resume["slots"][()]):
        frame = int(frame1) - 1
        if not 0 <= frame < frames or frame <= best.frame:
            continue
        words = resume[f"words_{s}"][()]
        if len(words) == int(length) and checkpoint_checksum(words) == int(checksum):
            best = ResumePoint(frame=frame, words=words)
    return best


def _check_same_run(path: Path, f: h5py.File, expected: dict[str, Any]) -> None:
    """Refuses (naming the difference) to resume a recording of another scene, other settings,
    another format or another version of gelatina."""
    cannot = f"{path}: cannot resume from this file"
    if f.attrs.get("format") != FORMAT:
        raise RecordingError(f"{cannot}: it is not a gelatina recording")
    complete = "status" in f and int(f["status"][0]) == STATUS_COMPLETE
    if int(f.attrs.get("format_version", 0)) != FORMAT_VERSION or ("resume" not in f and not complete):
        raise RecordingError(
            f"{cannot}: it is of recording format {f.attrs.get('format_version')}, without checkpoints "
            f"(this gelatina writes format {FORMAT_VERSION}); start the run again with --overwrite"
        )
    written = _plain(f.attrs.get("gelatina_version"))
    if written != _core.__version__:
        raise RecordingError(
            f"{cannot}: gelatina {written} wrote it and this is gelatina {_core.__version__} (a resumed run must "
            "be computed by the same engine to equal the uninterrupted one); resume it with that version, or start "
            "the run again with --overwrite"
        )
    for key in RESUME_SETTINGS:
        old, new = _plain(f.attrs.get(key)), expected.get(key)
        if old != new and not (isinstance(old, float) and isinstance(new, float) and np.isnan(old) and np.isnan(new)):
            raise RecordingError(
                f"{cannot}: it was run with {key} = {old}, and this run has {key} = {new}; resume with the settings "
                "that wrote it, or start the run again with --overwrite"
            )
    for key, what in (
        (
            "settings_fingerprint",
            "its run settings (max_step, Newton's settings, the stored series or the step control)",
        ),
        ("scene_fingerprint", "its scene (bodies, meshes, materials, loads, constraints or colliders)"),
    ):
        if _plain(f.attrs.get(key)) != expected.get(key):
            raise RecordingError(
                f"{cannot}: {what} differ from this run's; resume with the scene and settings that wrote it, or "
                "start the run again with --overwrite"
            )


def _open_for_reading(path: Path) -> h5py.File:
    if not path.exists():
        raise RecordingError(f"{path}: no such recording file")
    if not h5py.is_hdf5(path):
        raise RecordingError(f"{path}: not a gelatina recording (not an HDF5 file)")
    check_superblock(path)
    try:
        return h5py.File(path, "r")
    except (OSError, RuntimeError):
        # A writer that was killed leaves the file marked as open for writing; its data is intact
        # up to the last flush, and a single-writer/multiple-reader open can read it.
        try:
            return h5py.File(path, "r", swmr=True, locking=False)
        except (OSError, RuntimeError) as e:  # h5py raises RuntimeError for a corrupt superblock
            raise RecordingError(f"{path}: the recording is truncated or damaged and cannot be read ({e})") from e


def load(path: str | Path) -> Recording:
    """Reads a recording, complete or left by a killed run (then ``complete`` is False)."""
    p = Path(path)
    with _open_for_reading(p) as f:
        try:
            if f.attrs.get("format") != FORMAT:
                raise RecordingError(f"{p}: not a gelatina recording (an HDF5 file without the '{FORMAT}' marker)")
            version = int(f.attrs["format_version"])
            if version > FORMAT_VERSION:
                raise RecordingError(
                    f"{p}: recording format version {version} is newer than this gelatina reads ({FORMAT_VERSION})"
                )
            attrs = {k: _plain(v) for k, v in f.attrs.items()}
            frames = f["frames"]
            count = int(frames["time"].shape[0])
            for name in ("positions", "steps"):
                count = min(count, int(frames[name].shape[0]))
            energy = f["energy"]
            # Keys a file from an earlier version lacks read as zeros.
            stored = [k for k in ENERGY_KEYS if k in energy]
            count = min(count, *(int(energy[k].shape[0]) for k in stored))
            constraints = f.get("constraints")
            names = (
                [n.decode() if isinstance(n, bytes) else str(n) for n in constraints["name"][()]] if constraints else []
            )
            bodies_group = f["bodies"]
            bodies = [
                BodyRecord(
                    name=n.decode() if isinstance(n, bytes) else str(n),
                    vertex_start=int(bodies_group["vertex_start"][i]),
                    vertex_count=int(bodies_group["vertex_count"][i]),
                    tet_start=int(bodies_group["tet_start"][i]),
                    tet_count=int(bodies_group["tet_count"][i]),
                )
                for i, n in enumerate(bodies_group["name"][()])
            ]
            status = int(f["status"][0])
            summary = {k: _plain(v) for k, v in f["summary"].attrs.items()} if "summary" in f else {}
            velocities = frames["velocities"][:count] if "velocities" in frames else None
            energy_density = frames["energy_density"][:count] if "energy_density" in frames else None
            return Recording(
                path=p,
                attrs=attrs,
                rest_positions=f["mesh/rest_positions"][()],
                tets=f["mesh/tets"][()],
                surface_faces=f["mesh/surface_faces"][()],
                pinned=f["mesh/pinned"][()],
                bodies=bodies,
                times=frames["time"][:count],
                positions=frames["positions"][:count],
                velocities=velocities,
                energy_density=energy_density,
                reactions=frames["reactions"][:count] if "reactions" in frames else np.zeros((count, 0, 3)),
                energy=EnergyAudit(*(energy[k][:count] if k in stored else np.zeros(count) for k in ENERGY_KEYS)),
                reaction_vertices=f["mesh/reaction_vertices"][()] if "reaction_vertices" in f["mesh"] else None,
                constraint_names=names,
                constraint_vertices=constraints["vertex"][()] if constraints else None,
                constraint_forces=frames["constraint_forces"][:count] if "constraint_forces" in frames else None,
                constraint_drift=frames["constraint_drift"][:count] if "constraint_drift" in frames else None,
                contacts=_read_ragged(f, "contacts", "force", count),
                impulses=_read_ragged(f, "impulses", "impulse", count),
                frame_steps=frames["steps"][:count],
                frame_rejected=frames["rejected"][:count],
                frame_step_size=frames["step_size"][:count],
                frame_inverted_tets=frames["inverted_tets"][:count] if "inverted_tets" in frames else None,
                stats=summary,
                complete=status == STATUS_COMPLETE and bool(summary),
                status=STATUS_NAMES.get(status, "incomplete"),
                render=RenderSurfaces.read(f["render"]) if "render" in f else None,
                materials=(
                    TetMaterials(
                        [_plain(n) for n in f["materials/name"][()]], f["mesh/tet_material"][()].astype(np.int64)
                    )
                    if "materials" in f
                    else None
                ),
                colliders=Colliders.read(f["colliders"]) if "colliders" in f else None,
            )
        except KeyError as e:
            raise RecordingError(f"{p}: the recording is truncated or damaged: missing {e}") from e
        except (OSError, RuntimeError, ValueError, TypeError, IndexError) as e:
            # HDF5's checksums catch damaged metadata (h5py raises OSError or RuntimeError); a
            # damaged value can break the layout's shapes and types.
            raise RecordingError(f"{p}: the recording is damaged and cannot be read ({e})") from None


def _read_ragged(
    f: h5py.File, group: str, values: str, count: int
) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.float64]] | None:
    if group not in f:
        return None
    g = f[group]
    end = g["frame_end"][:count]
    rows = int(end[-1]) if end.size else 0
    return end, g["vertex"][:rows], g[values][:rows]


def _plain(v: Any) -> Any:
    if isinstance(v, bytes):
        return v.decode()
    if isinstance(v, np.generic):
        return v.item()
    if isinstance(v, np.ndarray):
        return v.tolist()
    return v


class RecordingWriter:
    """Writes a recording frame by frame (see the module docstring for the layout)."""

    def __init__(
        self,
        path: Path,
        *,
        rest_positions: NDArray[np.float64],
        tets: NDArray[np.int64],
        surface_faces: NDArray[np.int64],
        pinned: list[int],
        bodies: list[tuple[str, int, int, int, int]],
        attrs: dict[str, Any],
        reaction_vertices: list[int] | None = None,
        constraint_names: list[str] | None = None,
        constraint_vertices: list[int] | None = None,
        store_velocities: bool,
        store_energy_density: bool,
        render: RenderSurfaces | None = None,
        materials: TetMaterials | None = None,
        colliders: Colliders | None = None,
        overwrite: bool = True,
    ) -> None:
        self.path = path
        path.parent.mkdir(parents=True, exist_ok=True)
        # The lock first: a file another run is writing is refused as such, not as existing.
        self.lock = OutputLock(path)
        self.lock.acquire()
        if path.exists() and not overwrite:
            self.lock.release()
            raise RecordingError(
                f"{path} exists: pass --overwrite (overwrite=True in Python) to replace it, or choose another output"
            )
        try:
            self.file = h5py.File(path, "w", libver="latest", rdcc_nbytes=WRITE_CHUNK_CACHE_BYTES)
        except OSError as e:
            self.lock.release()
            raise RecordingError(f"{path}: cannot create the recording file ({e})") from e
        self._watch()
        f = self.file
        f.attrs["format"] = FORMAT
        f.attrs["format_version"] = FORMAT_VERSION
        f.attrs["gelatina_version"] = _core.__version__
        for k, v in attrs.items():
            f.attrs[k] = v
        n = rest_positions.shape[0]
        reaction_vertices = list(pinned) if reaction_vertices is None else reaction_vertices
        p = len(reaction_vertices)
        names = constraint_names or []
        mesh = f.create_group("mesh")
        mesh["rest_positions"] = rest_positions
        mesh["tets"] = tets
        mesh["surface_faces"] = surface_faces
        mesh["pinned"] = np.asarray(pinned, dtype=np.int64)
        mesh["reaction_vertices"] = np.asarray(reaction_vertices, dtype=np.int64)
        c = f.create_group("constraints")
        c["name"] = np.array(names, dtype=h5py.string_dtype())
        c["vertex"] = np.asarray(constraint_vertices or [], dtype=np.int64)
        if materials is not None:
            mesh["tet_material"] = materials.tet_material
            f.create_group("materials")["name"] = np.array(materials.names, dtype=h5py.string_dtype())
        if render is not None:
            render.write(f.create_group("render"))
        if colliders is not None:
            colliders.write(f.create_group("colliders"))
        g = f.create_group("bodies")
        g["name"] = np.array([b[0] for b in bodies], dtype=h5py.string_dtype())
        for i, key in enumerate(("vertex_start", "vertex_count", "tet_start", "tet_count"), start=1):
            g[key] = np.array([b[i] for b in bodies], dtype=np.int64)
        frames = f.create_group("frames")
        self._series: dict[str, h5py.Dataset] = {}

        def series(group: h5py.Group, name: str, shape: tuple[int, ...], dtype: Any) -> None:
            if 0 in shape:
                return  # HDF5 cannot chunk a series with no columns; readers treat it as empty
            self._series[f"{group.name.strip('/')}/{name}"] = group.create_dataset(
                name,
                shape=(0, *shape),
                maxshape=(None, *shape),
                chunks=(1, *shape) if shape else (256,),
                dtype=dtype,
            )

        series(frames, "positions", (n, 3), np.float64)
        if store_velocities:
            series(frames, "velocities", (n, 3), np.float64)
        series(frames, "reactions", (p, 3), np.float64)
        series(frames, "constraint_forces", (len(names), 3), np.float64)
        series(frames, "constraint_drift", (len(names),), np.float64)
        if store_energy_density:
            series(frames, "energy_density", (tets.shape[0],), np.float32)
        series(frames, "steps", (), np.int64)
        series(frames, "rejected", (), np.int64)
        series(frames, "step_size", (), np.float64)
        series(frames, "inverted_tets", (), np.int64)
        energy = f.create_group("energy")
        for key in ENERGY_KEYS:
            series(energy, key, (), np.float64)
        # Per-frame lists of varying length: contact forces and impact impulses, with the row count
        # after each frame.
        self._ragged: dict[str, tuple[h5py.Dataset, h5py.Dataset, h5py.Dataset]] = {}
        for group, values in (("contacts", "force"), ("impulses", "impulse")):
            g = f.create_group(group)
            self._ragged[group] = (
                g.create_dataset("frame_end", shape=(0,), maxshape=(None,), chunks=(256,), dtype=np.int64),
                g.create_dataset("vertex", shape=(0,), maxshape=(None,), chunks=(256,), dtype=np.int64),
                g.create_dataset(values, shape=(0, 3), maxshape=(None, 3), chunks=(256, 3), dtype=np.float64),
            )
        # The time goes last in every frame: its length is the count of complete frames.
        series(frames, "time", (), np.float64)
        resume = f.create_group("resume")
        for s in range(CHECKPOINT_SLOTS):
            resume.create_dataset(
                f"words_{s}", shape=(0,), maxshape=(None,), chunks=(CHECKPOINT_CHUNK_WORDS,), dtype=np.uint64
            )
        # Per slot: the checkpointed frame + 1 (0: empty), its length in words, its checksum.
        resume.create_dataset("slots", data=np.zeros((CHECKPOINT_SLOTS, 3), np.uint64))
        self._bind_checkpoints()
        f.create_dataset("status", data=np.zeros(1, dtype=np.int8))
        f.swmr_mode = True
        self.frame_count = 0

    @classmethod
    def reopen(cls, path: Path, expected: dict[str, Any]) -> tuple[RecordingWriter | None, ResumePoint]:
        """Opens a killed or interrupted run's recording to go on writing it: checks that it was
        written by this version of gelatina for the same run (`expected`: the attributes a new
        writer would store, with the scene's and settings' fingerprints) and finds its newest
        whole checkpoint; :meth:`go_on` then cuts the frames after it (the resumed run writes
        them again, the same). A complete recording is left as it is: (None, its point)."""
        self = cls.__new__(cls)
        self.path = path
        self.lock = OutputLock(path)
        self.lock.acquire()
        if recording_status(path) == STATUS_COMPLETE:
            # Read only: a complete recording is left byte for byte as it is.
            try:
                with _open_for_reading(path) as done:
                    _check_same_run(path, done, expected)
                    frames = _frame_count(done)
            finally:
                self.lock.release()
            return None, ResumePoint(frame=frames - 1, words=None, complete=True)
        try:
            clear_write_flags(path)
            f = h5py.File(path, "r+", libver="latest", rdcc_nbytes=WRITE_CHUNK_CACHE_BYTES)
        except (OSError, RecordingError) as e:
            self.lock.release()
            raise RecordingError(
                f"{path}: cannot resume from this file ({e}); start the run again with --overwrite"
            ) from None
        try:
            _check_same_run(path, f, expected)
            point = _resume_point(f)
            self.file = f
            self._bind()
            self._bind_checkpoints()
        except (KeyError, OSError) as e:
            # h5py's errors for an object whose header or address HDF5 cannot read.
            f.close()
            self.lock.release()
            raise DamagedRecordingError(
                f"{path}: cannot resume from this file, it is damaged ({e}); start the run again with --overwrite"
            ) from None
        except BaseException:
            f.close()
            self.lock.release()
            raise
        self._watch()
        self.frame_count = point.frame + 1
        return self, point

    def _watch(self) -> None:
        """Notes the file's identity (to tell it was removed or replaced) and its size before
        frames (to estimate a frame's bytes for the space check)."""
        stat = self.path.stat()
        self._identity = (stat.st_dev, stat.st_ino)
        self._size_before = stat.st_size
        self._frame_bytes = 0.0

    def go_on(self) -> None:
        """After the engine took the checkpoint (so that a refused one loses nothing): cuts the
        frames after it, drops an interrupted run's summary, marks the file running again."""
        f = self.file
        self._cut_frames(self.frame_count)
        if "summary" in f:
            del f["summary"]  # an interrupted run's: the resumed run writes its own
        f["status"][0] = STATUS_RUNNING
        f.flush()
        f.swmr_mode = True

    def _bind(self) -> None:
        """Finds the series of an existing file (as its writer created them)."""
        f = self.file
        self._series = {}
        for group in ("frames", "energy"):
            for name, ds in f[group].items():
                if name != "time":
                    self._series[f"{group}/{name}"] = ds
        self._series["frames/time"] = f["frames/time"]
        self._ragged = {}
        for group, values in (("contacts", "force"), ("impulses", "impulse")):
            g = f[group]
            self._ragged[group] = (g["frame_end"], g["vertex"], g[values])

    def _bind_checkpoints(self) -> None:
        """The checkpoint slots' datasets, and their table kept in memory (written through)."""
        resume = self.file["resume"]
        self._slot_table = resume["slots"]
        self._slots = self._slot_table[()]
        self._slot_words = [resume[f"words_{s}"] for s in range(CHECKPOINT_SLOTS)]

    def _cut_frames(self, k: int) -> None:
        """Every series, and the per-frame lists, back to their first k frames."""
        for ds in self._series.values():
            if ds.shape[0] > k:
                ds.resize(k, axis=0)
        for end, vertex, value in self._ragged.values():
            rows = int(end[k - 1]) if k > 0 else 0
            for ds in (end, vertex, value):
                keep = k if ds is end else rows
                if ds.shape[0] > keep:
                    ds.resize(keep, axis=0)

    def checkpoint(self, frame: int, words: NDArray[np.uint64]) -> None:
        """Stores the engine's checkpoint taken after frame `frame` (appended already), in the
        slot not holding the newest one; a failed write stops the run as a frame's does."""
        slots = self._slots
        newest = int(np.argmax(slots[:, 0]))
        slot = (newest + 1) % CHECKPOINT_SLOTS if slots[newest, 0] else 0
        try:
            ds = self._slot_words[slot]
            ds.resize(len(words), axis=0)
            ds.write_direct(np.ascontiguousarray(words, dtype=np.uint64))
            slots[slot] = (frame + 1, len(words), checkpoint_checksum(words))
            self._slot_table[slot] = slots[slot]
            self.file.flush()
        except (OSError, RuntimeError, ValueError) as e:
            self.abort()
            raise RecordingError(
                f"{self.path}: writing the checkpoint of frame {frame} failed ({e}); the run stops, and the file keeps "
                f"its {self.frame_count} frames (free some space or write elsewhere)"
            ) from None

    def append(self, values: dict[str, Any]) -> None:
        """Appends one frame: keys are the series names ('frames/positions', 'energy/kinetic', …).

        A write that fails (a full disk, a quota, an I/O error) or a file that vanished (its
        folder removed) stops the run with :class:`RecordingError`; the file keeps the frames
        before."""
        k = self.frame_count
        try:
            stat = self.path.stat()
        except FileNotFoundError:
            stat = None
        if stat is None or (stat.st_dev, stat.st_ino) != self._identity:
            self._vanished(k)
        try:
            self._check_space(k)
        except FileNotFoundError:
            # The folder went between the identity check and the space check.
            self._vanished(k)
        try:
            self._write(k, values)
        except (OSError, RuntimeError, ValueError) as e:
            self._cut_to(k)
            self.abort()
            raise RecordingError(
                f"{self.path}: writing frame {k} failed ({e}); the run stops, and the file keeps the {k} frames "
                "before it (free some space or write elsewhere)"
            ) from None
        self.frame_count += 1

    def _vanished(self, k: int) -> NoReturn:
        """Stops the run on a file that is no longer where it was written."""
        self.abort()
        raise RecordingError(
            f"{self.path} was removed or replaced while the run was writing it (was its folder deleted?); "
            f"the run stops after {k} frames"
        )

    def _check_space(self, k: int) -> None:
        """Stops the run while the file can still be closed whole when the space left for it (on
        its disk, and under the process's file-size limit) would not hold two more frames: a
        write that fails half-way can leave HDF5's metadata pointing past the end of the file."""
        size = self.path.stat().st_size
        if k >= 1:
            self._frame_bytes = max(self._frame_bytes, (size - self._size_before) / max(k, 1))
        else:
            self._size_before = size
        disk = os.statvfs(self.path.parent)
        left = disk.f_bavail * disk.f_frsize
        soft, _ = resource.getrlimit(resource.RLIMIT_FSIZE) if resource is not None else (-1, -1)
        if soft != getattr(resource, "RLIM_INFINITY", -1) and soft >= 0:
            left = min(left, soft - size)
        needed = 2 * self._frame_bytes + SPACE_MARGIN_BYTES
        if k >= 1 and left < needed:
            self.abort()
            raise RecordingError(
                f"{self.path}: only {left / 1e6:.3g} MB left for the recording (a frame takes about "
                f"{self._frame_bytes / 1e3:.3g} kB): the run stops after {k} frames, which the file keeps "
                "(free some space or write elsewhere)"
            )

    def _write(self, k: int, values: dict[str, Any]) -> None:
        for name, ds in self._series.items():
            if name == "frames/time":
                continue
            ds.resize(k + 1, axis=0)
            ds[k] = values[name] if name in values or name not in SERIES_DEFAULTS else SERIES_DEFAULTS[name]
        for group, (end, vertex, value) in self._ragged.items():
            vs, xs = values.get(group, (np.zeros(0, np.int64), np.zeros((0, 3))))
            rows = vertex.shape[0]
            vertex.resize(rows + len(vs), axis=0)
            value.resize(rows + len(vs), axis=0)
            if len(vs):
                vertex[rows:] = vs
                value[rows:] = xs
            end.resize(k + 1, axis=0)
            end[k] = rows + len(vs)
        t = self._series["frames/time"]
        t.resize(k + 1, axis=0)
        t[k] = values["frames/time"]
        self.file.flush()

    def _cut_to(self, k: int) -> None:
        """After a failed write, every series back to its first k frames (best effort: the disk
        may refuse this too; readers then still count only frames whose time was written)."""
        try:
            for ds in self._series.values():
                if ds.shape[0] > k:
                    ds.resize(k, axis=0)
            for end, _, _ in self._ragged.values():
                if end.shape[0] > k:
                    end.resize(k, axis=0)
            self.file.flush()
        except (OSError, RuntimeError, ValueError):
            pass

    def finish(self, summary: dict[str, Any], *, status: int = STATUS_COMPLETE) -> None:
        """Marks the run complete (or `STATUS_INTERRUPTED`) and stores its summary; a complete
        run's checkpoints are dropped (nothing resumes it, and the file is then the same bytes
        whichever frames were checkpointed)."""
        self.file["status"][0] = status
        self.file.close()
        with h5py.File(self.path, "r+") as f:
            if status == STATUS_COMPLETE and "resume" in f:
                del f["resume"]
            s = f.create_group("summary")
            for k, v in summary.items():
                s.attrs[k] = json.dumps(v) if isinstance(v, dict | list) else v
        self.lock.release()

    def abort(self) -> None:
        """Closes the file after an error, keeping the frames written."""
        try:
            if self.file.id.valid:
                self.file.close()
        except (OSError, RuntimeError):
            pass  # a full disk can refuse the close's own writes; the flushed frames stay
        finally:
            self.lock.release()
