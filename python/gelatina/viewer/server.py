"""The browser viewer: viser serves a page with the bodies (their render surfaces, or their
simulation surfaces), the planes (a finite patch with a grid, sized to the scene) and the
obstacles, with the camera framed on the scene's bounds, and playback controls; a thread plays
the recording at its frame rate, sending only the new vertex positions of each frame."""

from __future__ import annotations

import threading
import time
from pathlib import Path
from typing import Any

import numpy as np

from gelatina.errors import GelatinaError
from gelatina.export.surfaces import body_surfaces
from gelatina.recording import STATUS_RUNNING, Recording, load, written_frames
from gelatina.viewer.colouring import EnergyColouring
from gelatina.viewer.player import Player

__all__ = ["BODY_COLOURS", "serve"]

#: Body colours (RGB 0–255), cycled.
BODY_COLOURS = ((228, 87, 46), (41, 51, 92), (243, 167, 18), (102, 155, 188), (168, 198, 134), (142, 108, 138))
#: How often the playback thread wakes [s].
TICK_SECONDS = 1 / 120
#: How often a followed recording is checked for new frames [s].
FOLLOW_SECONDS = 0.5
#: Radius of the pin markers, as a fraction of the scene's size.
PIN_MARKER_FRACTION = 0.01
#: Size of the constraint and prescribed-vertex markers and of the energy-colour points, as a
#: fraction of the scene's size.
POINT_FRACTION = 0.012
#: Colour of constrained and prescribed vertices (they move, so they are points updated per frame).
CONSTRAINT_COLOUR = (46, 204, 113)
#: Colour of the contact markers (vertices touching a collider at the frame).
CONTACT_COLOUR = (255, 215, 0)
#: Colour of the bodies while the energy colouring is shown (the points carry the colour).
NEUTRAL_COLOUR = (200, 200, 200)
#: Planes and obstacles: a light warm grey floor with a darker grid, obstacles a cool grey.
PLANE_COLOUR = (214, 208, 196)
GRID_COLOUR = (120, 116, 108)
OBSTACLE_COLOUR = (150, 160, 170)
#: A plane's patch spans this many times the scene's size; its grid has this many cells per side.
PLANE_PATCH_FRACTION = 3.0
GRID_CELLS = 20
#: The camera starts this many scene sizes from the scene's centre, looking at it from a
#: direction above and in front (world z up).
CAMERA_DISTANCE = 1.8
CAMERA_DIRECTION = np.array([1.0, -1.6, 0.9]) / np.linalg.norm([1.0, -1.6, 0.9])


def rotation_to(normal: np.ndarray) -> tuple[float, float, float, float]:
    """The quaternion (w, x, y, z) turning +z onto the unit `normal`."""
    z = np.array([0.0, 0.0, 1.0])
    n = normal / np.linalg.norm(normal)
    c = float(z @ n)
    if c < -1.0 + 1e-12:
        return (0.0, 1.0, 0.0, 0.0)  # half a turn about x
    axis = np.cross(z, n)
    w = np.sqrt((1.0 + c) / 2.0)
    xyz = axis / (2.0 * w)
    return (float(w), float(xyz[0]), float(xyz[1]), float(xyz[2]))


def scene_bounds(recording: Recording) -> tuple[np.ndarray, np.ndarray]:
    """The box around the bodies over the whole recording and the obstacles [m]."""
    points = recording.positions.reshape(-1, 3)
    if recording.colliders.obstacle_vertices.size:
        points = np.concatenate([points, recording.colliders.obstacle_vertices])
    return points.min(axis=0), points.max(axis=0)


def add_colliders(server: Any, recording: Recording, centre: np.ndarray, size: float) -> None:
    """Draws each plane as a grid patch centred under the scene and each obstacle as a mesh."""
    c = recording.colliders
    patch = PLANE_PATCH_FRACTION * size
    for i, (point, normal) in enumerate(zip(c.plane_points, c.plane_normals, strict=True)):
        foot = centre - float((centre - point) @ normal) * normal
        server.scene.add_grid(
            f"/planes/{i}",
            width=patch,
            height=patch,
            plane="xy",
            cell_size=patch / GRID_CELLS,
            section_size=patch / (GRID_CELLS / 5),
            cell_color=GRID_COLOUR,
            section_color=GRID_COLOUR,
            plane_color=PLANE_COLOUR,
            plane_opacity=1.0,
            shadow_opacity=0.0,
            wxyz=rotation_to(normal),
            # A hair below the plane, so that resting bodies are not hidden by the patch.
            position=tuple(foot - 1e-4 * size * normal),
        )
    starts = [*c.obstacle_face_start.tolist(), len(c.obstacle_faces)]
    for i in range(len(starts) - 1):
        faces = c.obstacle_faces[starts[i] : starts[i + 1]]
        used, local = np.unique(faces, return_inverse=True)
        server.scene.add_mesh_simple(
            f"/obstacles/{i}",
            c.obstacle_vertices[used].astype(np.float32),
            local.reshape(-1, 3).astype(np.uint32),
            color=OBSTACLE_COLOUR,
            side="double",
            cast_shadow=False,
            receive_shadow=False,
        )


def set_stage(server: Any, recording: Recording) -> None:
    """What every view of a recording draws first: z up, lights without shadow maps, the
    colliders, and the camera framed on the scene's bounds."""
    server.scene.set_up_direction("+z")
    # Shadow maps draw the scene again for every light; without them a large mesh keeps the
    # recording's frame rate even in a software-rendered browser.
    server.scene.configure_default_lights(enabled=True, cast_shadow=False)
    server.scene.configure_environment_map(None)
    lo, hi = scene_bounds(recording)
    centre, size = (lo + hi) / 2, float(np.max(hi - lo)) or 1.0
    add_colliders(server, recording, centre, size)
    server.initial_camera.look_at = tuple(centre)
    server.initial_camera.position = tuple(centre + CAMERA_DISTANCE * size * CAMERA_DIRECTION)
    server.initial_camera.up = (0.0, 0.0, 1.0)


def add_bodies(server: Any, surfaces: list[Any], first: list[np.ndarray]) -> list[Any]:
    """Each body's surface as a mesh in its colour at positions `first` (s_i, 3) float32; the
    handles, whose ``vertices`` a player sets per frame."""
    return [
        server.scene.add_mesh_simple(
            f"/bodies/{i}",
            first[i],
            s.faces.astype(np.uint32),
            color=BODY_COLOURS[i % len(BODY_COLOURS)],
            cast_shadow=False,
            receive_shadow=False,
        )
        for i, s in enumerate(surfaces)
    ]


class _Frames:
    """What the page shows of a recording, per frame: each body's surface positions, the
    energy colouring's points and colours. Made again when a followed recording grows."""

    def __init__(self, recording: Recording, surface: str) -> None:
        self.recording = recording
        surfaces = body_surfaces(recording, surface)
        self.surfaces = surfaces
        self.positions = [s.positions.astype(np.float32) for s in surfaces]
        # The energy colouring's points sit on the shown surfaces: each a weighted sum of mesh
        # vertices.
        shown_vertices, shown_weights = [], []
        render = recording.render
        for i, s in enumerate(surfaces):
            if s.embedded:
                v0, nv = int(render.body_vertex_start[i]), int(render.body_vertex_count[i])
                shown_vertices.append(render.vertices[v0 : v0 + nv])
                shown_weights.append(render.weights[v0 : v0 + nv])
            else:
                assert s.vertices is not None
                shown_vertices.append(np.pad(s.vertices[:, None], ((0, 0), (0, 3))))
                shown_weights.append(np.pad(np.ones((len(s.vertices), 1)), ((0, 0), (0, 3))))
        point_vertices, point_weights = np.concatenate(shown_vertices), np.concatenate(shown_weights)
        self.surface_points = np.concatenate(self.positions, axis=1)  # (F, s, 3)
        self.colouring = (
            EnergyColouring(recording.tets, point_vertices, recording.energy_density, point_weights)
            if recording.energy_density is not None and recording.frame_count
            else None
        )


def serve(
    recording: Recording,
    *,
    host: str = "127.0.0.1",
    port: int = 8080,
    speed: float = 1.0,
    surface: str = "render",
    follow: Path | None = None,
) -> tuple[Any, Player, threading.Event]:
    """Starts the viewer; returns the server, the player and an event that stops playback.
    With `follow` (the recording's path), the page keeps up with a run writing it: new frames
    are read as they come (every :data:`FOLLOW_SECONDS`) and, while "Follow" is ticked, shown as
    they arrive."""
    try:
        import viser
    except ImportError:
        raise GelatinaError(
            "the viewer needs the optional package 'viser': install it with "
            "`.venv/bin/pip install 'gelatina[view]'` (or `pip install viser`)"
        ) from None
    server = viser.ViserServer(host=host, port=port, verbose=False)
    set_stage(server, recording)
    player = Player(recording.frame_count, recording.fps, speed=speed, loop=follow is None)
    view = _Frames(recording, surface)
    meshes = add_bodies(server, view.surfaces, [p[0] for p in view.positions])
    extent = float(np.ptp(recording.positions.reshape(-1, 3), axis=0).max()) or 1.0
    pins = [
        server.scene.add_icosphere(
            f"/pins/{p}", radius=PIN_MARKER_FRACTION * extent, color=(220, 20, 60), position=recording.positions[0, p]
        )
        for p in recording.pinned.tolist()
    ]
    del pins
    moving = np.unique(
        np.concatenate([recording.constraint_vertices, recording.reaction_vertices[recording.pinned.size :]])
    )
    markers = (
        server.scene.add_point_cloud(
            "/constraints",
            recording.positions[0, moving].astype(np.float32),
            CONSTRAINT_COLOUR,
            point_size=POINT_FRACTION * extent,
            point_shape="circle",
        )
        if moving.size
        else None
    )
    # A followed run may touch something later: its marker is there from the start.
    has_contacts = follow is not None or any(len(recording.contact_forces(k)[0]) for k in range(recording.frame_count))
    contact_points = (
        server.scene.add_point_cloud(
            "/contacts",
            recording.positions[0, :1].astype(np.float32),
            CONTACT_COLOUR,
            point_size=1.5 * POINT_FRACTION * extent,
            point_shape="circle",
            visible=False,
        )
        if has_contacts
        else None
    )
    energy_points = None

    status = server.gui.add_markdown("")
    play = server.gui.add_button("Play / pause")
    frame_slider = server.gui.add_slider("Frame", min=0, max=max(recording.frame_count - 1, 1), step=1, initial_value=0)
    back = server.gui.add_button("◀ Step")
    forward = server.gui.add_button("Step ▶")
    speed_box = server.gui.add_number("Speed", initial_value=speed, min=0.01, max=100.0, step=0.05)
    loop_box = server.gui.add_checkbox("Loop", initial_value=follow is None)
    follow_box = server.gui.add_checkbox("Follow the run", initial_value=True, visible=follow is not None)
    energy_box = server.gui.add_checkbox(
        "Colour by strain energy", initial_value=False, disabled=view.colouring is None
    )
    legend = server.gui.add_markdown("")
    shown = {"frame": -1}
    lock = threading.Lock()

    def show(frame: int, *, force: bool = False) -> None:
        with lock:
            if frame == shown["frame"] and not force:
                return
            shown["frame"] = frame
            recording, colouring = view.recording, view.colouring
            for mesh, p in zip(meshes, view.positions, strict=True):
                mesh.vertices = p[frame]
            if markers is not None:
                markers.points = recording.positions[frame, moving].astype(np.float32)
            if contact_points is not None:
                touching = recording.contact_forces(frame)[0]
                contact_points.visible = len(touching) > 0
                if len(touching):
                    contact_points.points = recording.positions[frame, touching].astype(np.float32)
            if energy_points is not None and colouring is not None:
                energy_points.points = view.surface_points[frame]
                energy_points.colors = colouring.colours(frame)
            status.content = f"**t = {recording.times[frame]:.3f} s** · frame {frame} / {recording.frame_count - 1}"
            if frame_slider.value != frame:
                frame_slider.value = frame  # type: ignore[misc]  # viser defines the setter on the handle class

    @play.on_click
    def _(_: Any) -> None:
        if player.frame >= player.frame_count - 1 and not player.loop:
            player.seek(0)
        player.playing = not player.playing

    @back.on_click
    def _(_: Any) -> None:
        show(player.step(-1))

    @forward.on_click
    def _(_: Any) -> None:
        show(player.step(1))

    @frame_slider.on_update
    def _(_: Any) -> None:
        if int(frame_slider.value) != shown["frame"]:
            player.playing = False
            show(player.seek(int(frame_slider.value)))

    @speed_box.on_update
    def _(_: Any) -> None:
        player.speed = float(speed_box.value)

    @loop_box.on_update
    def _(_: Any) -> None:
        player.loop = bool(loop_box.value)

    @energy_box.on_update
    def _(_: Any) -> None:
        nonlocal energy_points
        colouring = view.colouring
        if colouring is None:
            return
        on = bool(energy_box.value)
        with lock:
            if on and energy_points is None:
                frame = max(shown["frame"], 0)
                energy_points = server.scene.add_point_cloud(
                    "/energy",
                    view.surface_points[frame],
                    colouring.colours(frame),
                    point_size=POINT_FRACTION * extent,
                    point_shape="circle",
                )
            elif not on and energy_points is not None:
                energy_points.remove()
                energy_points = None
            for i, mesh in enumerate(meshes):
                mesh.color = NEUTRAL_COLOUR if on else BODY_COLOURS[i % len(BODY_COLOURS)]
            legend.content = colouring.legend() if on else ""
        show(max(shown["frame"], 0), force=True)

    show(0)
    stop = threading.Event()

    def run() -> None:
        last = time.perf_counter()
        while not stop.is_set():
            time.sleep(TICK_SECONDS)
            now = time.perf_counter()
            show(player.tick(now - last))
            last = now

    threading.Thread(target=run, name="gelatina-playback", daemon=True).start()

    def keep_up(path: Path) -> None:
        """Reads a followed recording again whenever it has new frames, until its run ends."""
        nonlocal view
        while not stop.wait(FOLLOW_SECONDS):
            count, status = written_frames(path)
            if count > player.frame_count:
                try:
                    grown = _Frames(load(path), surface)
                except GelatinaError:
                    continue  # caught between a frame's datasets: the next poll reads it whole
                with lock:
                    view = grown
                    player.frame_count = grown.recording.frame_count
                    frame_slider.max = player.frame_count - 1
                if follow_box.value:
                    show(player.seek(player.frame_count - 1), force=True)
            if status is not None and status != STATUS_RUNNING and count <= player.frame_count:
                return

    if follow is not None:
        threading.Thread(target=keep_up, args=(follow,), name="gelatina-follow", daemon=True).start()
    return server, player, stop
