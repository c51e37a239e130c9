"""MP4 and GIF: the bodies' surfaces rendered offscreen (matplotlib, flat shading) at a chosen
size and frame rate, written with imageio (ffmpeg for MP4, Pillow for GIF)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from gelatina.errors import GelatinaError
from gelatina.export import require
from gelatina.export.surfaces import body_surfaces
from gelatina.recording import Recording

__all__ = ["render_frames", "video_frame_indices", "write"]

#: Default picture size [pixels] and the dots per inch used to reach it.
DEFAULT_SIZE = (640, 480)
RENDER_DPI = 100
#: Body colours, cycled.
COLOURS = ("#e4572e", "#29335c", "#f3a712", "#669bbc", "#a8c686", "#8e6c8a")
#: Direction of the light for flat shading (unit vector, world frame).
LIGHT = np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8])


def video_frame_indices(recording: Recording, fps: float) -> np.ndarray:
    """Recording frame shown at each video frame: the nearest in time, at `fps` frames per second."""
    if not (np.isfinite(fps) and fps > 0):
        raise GelatinaError(f"fps = {fps} is invalid: use a positive number of frames per second")
    duration = recording.times[-1] - recording.times[0]
    count = int(np.floor(duration * fps + 1e-9)) + 1
    times = recording.times[0] + np.arange(count) / fps
    return np.asarray(np.abs(recording.times[None, :] - times[:, None]).argmin(axis=1))


def render_frames(
    recording: Recording, indices: np.ndarray, size: tuple[int, int], surface: str = "render"
) -> list[np.ndarray]:
    """RGB images (height, width, 3) uint8 of the given recording frames."""
    require("matplotlib", "matplotlib")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    surfaces = body_surfaces(recording, surface)
    lo = recording.positions.min(axis=(0, 1))
    hi = recording.positions.max(axis=(0, 1))
    centre, radius = (lo + hi) / 2, (hi - lo).max() / 2
    fig = plt.figure(figsize=(size[0] / RENDER_DPI, size[1] / RENDER_DPI), dpi=RENDER_DPI)
    ax: Any = fig.add_subplot(projection="3d")
    images = []
    for k in indices:
        ax.cla()
        for b, s in enumerate(surfaces):
            tri = s.positions[k][s.faces]
            normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
            normal /= np.maximum(np.linalg.norm(normal, axis=1, keepdims=True), 1e-300)
            shade = 0.35 + 0.65 * np.clip(normal @ LIGHT, 0, 1)
            base = np.array(matplotlib.colors.to_rgb(COLOURS[b % len(COLOURS)]))
            ax.add_collection3d(Poly3DCollection(tri, facecolors=shade[:, None] * base, edgecolors="none"))
        for axis, c in zip("xyz", centre, strict=True):
            getattr(ax, f"set_{axis}lim")(c - radius, c + radius)
        ax.set_box_aspect((1, 1, 1))
        ax.set_axis_off()
        ax.set_title(f"t = {recording.times[k]:.3f} s   frame {k}", fontsize=9)
        fig.canvas.draw()
        rgba = np.asarray(fig.canvas.buffer_rgba())  # type: ignore[attr-defined]
        images.append(np.ascontiguousarray(rgba[:, :, :3]))
    plt.close(fig)
    return images


def write(
    recording: Recording,
    path: Path,
    *,
    fps: float | None = None,
    size: tuple[int, int] = DEFAULT_SIZE,
    surface: str = "render",
) -> list[Path]:
    """Writes an .mp4 or .gif at `fps` (default: the recording's) and `size` (width, height)."""
    imageio = require("imageio.v3", "imageio")
    suffix = path.suffix.lower()
    if suffix not in (".mp4", ".gif"):
        raise GelatinaError(f"{path}: a video must end in .mp4 or .gif")
    if suffix == ".mp4":
        require("imageio_ffmpeg", "imageio-ffmpeg")
        # H.264 in yuv420p needs even dimensions.
        size = (size[0] + size[0] % 2, size[1] + size[1] % 2)
    rate = fps or recording.fps
    frames = render_frames(recording, video_frame_indices(recording, rate), size, surface)
    path.parent.mkdir(parents=True, exist_ok=True)
    if suffix == ".gif":
        imageio.imwrite(path, np.stack(frames), duration=1000.0 / rate, loop=0)  # type: ignore[attr-defined]
    else:
        imageio.imwrite(path, np.stack(frames), fps=rate, codec="libx264", macro_block_size=1)  # type: ignore[attr-defined]
    return [path]
