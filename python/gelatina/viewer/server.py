"""The browser viewer: viser serves a page with the bodies and playback controls; a thread plays
the recording at its frame rate, sending only the new vertex positions of each frame."""

from __future__ import annotations

import threading
import time
from typing import Any

import numpy as np

from gelatina.errors import GelatinaError
from gelatina.export.surfaces import body_surfaces
from gelatina.recording import Recording
from gelatina.viewer.colouring import EnergyColouring
from gelatina.viewer.player import Player

__all__ = ["BODY_COLOURS", "serve"]

#: Body colours (RGB 0–255), cycled.
BODY_COLOURS = ((228, 87, 46), (41, 51, 92), (243, 167, 18), (102, 155, 188), (168, 198, 134), (142, 108, 138))
#: How often the playback thread wakes [s].
TICK_SECONDS = 1 / 120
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


def serve(
    recording: Recording, *, host: str = "127.0.0.1", port: int = 8080, speed: float = 1.0
) -> tuple[Any, Player, threading.Event]:
    """Starts the viewer; returns the server, the player and an event that stops playback."""
    try:
        import viser
    except ImportError:
        raise GelatinaError(
            "the viewer needs the optional package 'viser': install it with "
            "`.venv/bin/pip install 'gelatina[view]'` (or `pip install viser`)"
        ) from None
    server = viser.ViserServer(host=host, port=port, verbose=False)
    server.scene.set_up_direction("+z")
    # Shadow maps draw the scene again for every light; without them a large mesh keeps the
    # recording's frame rate even in a software-rendered browser.
    server.scene.configure_default_lights(enabled=True, cast_shadow=False)
    server.scene.configure_environment_map(None)
    player = Player(recording.frame_count, recording.fps, speed=speed)
    surfaces = body_surfaces(recording)
    positions = [s.positions(recording).astype(np.float32) for s in surfaces]
    meshes = [
        server.scene.add_mesh_simple(
            f"/bodies/{i}",
            positions[i][0],
            s.faces.astype(np.uint32),
            color=BODY_COLOURS[i % len(BODY_COLOURS)],
            cast_shadow=False,
            receive_shadow=False,
        )
        for i, s in enumerate(surfaces)
    ]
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
    has_contacts = any(len(recording.contact_forces(k)[0]) for k in range(recording.frame_count))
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
    surface_vertices = np.concatenate([s.vertices for s in surfaces])
    colouring = (
        EnergyColouring(recording.tets, surface_vertices, recording.energy_density)
        if recording.energy_density is not None and recording.frame_count
        else None
    )
    energy_points = None

    status = server.gui.add_markdown("")
    play = server.gui.add_button("Play / pause")
    frame_slider = server.gui.add_slider("Frame", min=0, max=max(recording.frame_count - 1, 1), step=1, initial_value=0)
    back = server.gui.add_button("◀ Step")
    forward = server.gui.add_button("Step ▶")
    speed_box = server.gui.add_number("Speed", initial_value=speed, min=0.01, max=100.0, step=0.05)
    loop_box = server.gui.add_checkbox("Loop", initial_value=True)
    energy_box = server.gui.add_checkbox("Colour by strain energy", initial_value=False, disabled=colouring is None)
    legend = server.gui.add_markdown("")
    shown = {"frame": -1}
    lock = threading.Lock()

    def show(frame: int, *, force: bool = False) -> None:
        with lock:
            if frame == shown["frame"] and not force:
                return
            shown["frame"] = frame
            for mesh, p in zip(meshes, positions, strict=True):
                mesh.vertices = p[frame]
            if markers is not None:
                markers.points = recording.positions[frame, moving].astype(np.float32)
            if contact_points is not None:
                touching = recording.contact_forces(frame)[0]
                contact_points.visible = len(touching) > 0
                if len(touching):
                    contact_points.points = recording.positions[frame, touching].astype(np.float32)
            if energy_points is not None and colouring is not None:
                energy_points.points = recording.positions[frame, surface_vertices].astype(np.float32)
                energy_points.colors = colouring.colours(frame)
            status.content = f"**t = {recording.times[frame]:.3f} s** · frame {frame} / {recording.frame_count - 1}"
            if frame_slider.value != frame:
                frame_slider.value = frame  # type: ignore[misc]  # viser defines the setter on the handle class

    @play.on_click
    def _(_: Any) -> None:
        if player.frame >= recording.frame_count - 1 and not player.loop:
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
        if colouring is None:
            return
        on = bool(energy_box.value)
        with lock:
            if on and energy_points is None:
                frame = max(shown["frame"], 0)
                energy_points = server.scene.add_point_cloud(
                    "/energy",
                    recording.positions[frame, surface_vertices].astype(np.float32),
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
    return server, player, stop
