"""Exporters: a recording into the formats users' tools read.

``export(recording, fmt, path)`` dispatches on the format name; each format lives in its own module:
``usd`` (Blender, Houdini, usdview), ``gltf`` (.glb, web and game engines), ``vtk`` (ParaView: a
.vtu per frame and a .pvd collection), ``xdmf`` (ParaView and VisIt reading the recording in
place), ``obj`` (a surface .obj per frame) and ``video`` (MP4, GIF).
"""

from __future__ import annotations

from collections.abc import Callable
from importlib import import_module
from pathlib import Path

from gelatina.errors import GelatinaError
from gelatina.recording import Recording

__all__ = ["FORMATS", "export"]

#: Format name → (module, the optional dependency it needs, or None).
FORMATS: dict[str, tuple[str, str | None]] = {
    "usd": ("usd", "usd-core"),
    "glb": ("gltf", "pygltflib"),
    "vtk": ("vtk", None),
    "xdmf": ("xdmf", None),
    "obj": ("obj", None),
    "mp4": ("video", "imageio-ffmpeg"),
    "gif": ("video", "imageio"),
}


def export(recording: Recording, fmt: str, path: str | Path, **options: object) -> list[Path]:
    """Writes `recording` as `fmt` to `path`; returns the files written. Every format takes
    ``surface="render"`` (the default: each body's render surface, or its simulation surface
    where it has none) or ``"simulation"``; videos take ``fps`` and ``size=(width, height)``;
    USD takes ``volumes`` (TetMesh prims beside the surfaces, default True)."""
    if fmt not in FORMATS:
        raise GelatinaError(f"unknown export format '{fmt}'; valid formats are {', '.join(FORMATS)}")
    if recording.frame_count == 0:
        raise GelatinaError("the recording has no frames to export")
    module_name, _ = FORMATS[fmt]
    module = import_module(f"gelatina.export.{module_name}")
    writer: Callable[..., list[Path]] = module.write
    p = Path(path)
    if module_name == "video" and p.suffix.lower() != f".{fmt}":
        p = p.with_suffix(f".{fmt}")
    return writer(recording, p, **options)


def require(module: str, package: str) -> object:
    """Imports an optional dependency, or says exactly how to install it."""
    try:
        return import_module(module)
    except ImportError:
        raise GelatinaError(
            f"this needs the optional package '{package}': install it with "
            f"`.venv/bin/pip install 'gelatina[export]'` (or `pip install {package}`)"
        ) from None
