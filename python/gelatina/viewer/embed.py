"""A recording played inline in a notebook (``rec.show()``): viser's recorded-scene player, one
self-contained HTML page in an iframe, with no server left running.

The scene is drawn as the viewer draws it (bodies' surfaces, planes, obstacles, the camera framed
on the bounds); a viser server is started only to record the scene's messages — the first frame,
then each later frame's vertex positions with the time between them — and stopped. The page
plays them in a loop with its own controls. Frames beyond ``max_frames`` are skipped evenly (the
player keeps the recording's speed), so a long run stays a few megabytes.
"""

from __future__ import annotations

import html
import itertools
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import rich

from gelatina.errors import GelatinaError
from gelatina.export.surfaces import body_surfaces
from gelatina.recording import Recording
from gelatina.viewer.server import add_bodies, set_stage

__all__ = ["MAX_EMBEDDED_FRAMES", "InlinePlayer", "inline_player"]

#: Frames an inline player holds at most (the rest skipped evenly).
MAX_EMBEDDED_FRAMES = 240
#: The iframe's height [CSS pixels] by default.
PLAYER_HEIGHT = 420


@dataclass(frozen=True)
class InlinePlayer:
    """An inline player: Jupyter shows it (``_repr_html_``); ``save`` writes the page."""

    #: The whole page (viser's client with the recorded scene in it).
    page: str
    #: Frames it holds, and the recording's frames it was made from.
    frames: int
    recording_frames: int
    height: int = PLAYER_HEIGHT

    def _repr_html_(self) -> str:
        return (
            f'<iframe srcdoc="{html.escape(self.page, quote=True)}" width="100%" height="{self.height}" '
            'style="border:none" allow="fullscreen"></iframe>'
        )

    def save(self, path: str | Path) -> Path:
        """Writes the page (an .html file that plays in any browser, offline)."""
        p = Path(path)
        p.write_text(self.page, encoding="utf-8")
        return p


def inline_player(
    recording: Recording,
    *,
    surface: str = "render",
    max_frames: int = MAX_EMBEDDED_FRAMES,
    height: int = PLAYER_HEIGHT,
    dark_mode: bool = False,
) -> InlinePlayer:
    """The recording as an inline player (see the module's notes)."""
    try:
        import viser
    except ImportError:
        raise GelatinaError(
            "rec.show() needs the optional package 'viser': install it with `pip install 'gelatina[view]'`"
        ) from None
    if recording.frame_count == 0:
        raise GelatinaError("the recording has no frames to show")
    if max_frames < 1:
        raise GelatinaError(f"max_frames = {max_frames} is invalid: use a positive number")
    stride = math.ceil(recording.frame_count / max_frames)
    shown = list(range(0, recording.frame_count, stride))
    # The server only records messages: its banner and its "stopped" line (printed through rich's
    # console, which in a notebook displays into the cell, the latter from the server's thread)
    # are silenced while it lives.
    console = rich.get_console()
    was_quiet, console.quiet = console.quiet, True
    # Port 0: the system picks a free one (the page needs none: it plays the recorded messages).
    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    try:
        set_stage(server, recording)
        surfaces = body_surfaces(recording, surface)
        positions = [s.positions.astype(np.float32) for s in surfaces]
        meshes = add_bodies(server, surfaces, [p[0] for p in positions])
        serializer = server.get_scene_serializer()
        for previous, frame in itertools.pairwise(shown):
            serializer.insert_sleep(float(recording.times[frame] - recording.times[previous]))
            for mesh, p in zip(meshes, positions, strict=True):
                mesh.vertices = p[frame]
        # Hold the last frame for one frame's time before the loop starts again.
        serializer.insert_sleep(stride / recording.fps if recording.fps > 0 else 0.0)
        page = serializer.as_html(dark_mode=dark_mode)
    finally:
        server.stop()  # joins the server's thread
        console.quiet = was_quiet
    return InlinePlayer(page, len(shown), recording.frame_count, height)
