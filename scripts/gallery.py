"""Renders the documentation gallery: every example scene run with its own settings and exported
by `gelatina export --to mp4` into docs/gallery/NAME.mp4 (the site's hook lists them and fails the
build when one is missing). An example whose video is newer than its scene file is skipped, so
a rebuild renders only what changed. With `--recordings DIR`, an example whose complete recording
is in DIR (NAME.h5, made from the same scene text by this gelatina — the test suite leaves them
there when GELATINA_EXAMPLE_RECORDINGS names DIR) is rendered from it instead of run again.

Usage: .venv/bin/python scripts/gallery.py [--force] [--recordings DIR]
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
EXAMPLES = ROOT / "examples"
GALLERY = ROOT / "docs" / "gallery"
#: The gallery's videos: small enough for a page of ten, at half the examples' 60 fps (the
#: rendering is most of the gallery's time in CI).
VIDEO_SIZE = ("480", "360")
VIDEO_FPS = "30"


def _reusable(recording: Path, scene: Path) -> bool:
    """Whether `recording` is a complete run of `scene`'s current text by this gelatina."""
    import h5py

    from gelatina import __version__
    from gelatina.recording import STATUS_COMPLETE, recording_status

    if not recording.is_file() or recording_status(recording) != STATUS_COMPLETE:
        return False
    with h5py.File(recording, "r") as f:
        source, version = f.attrs.get("scene_source", ""), f.attrs.get("gelatina_version", "")
    return bool(source == scene.read_text(encoding="utf-8") and version == __version__)


def main(argv: list[str]) -> int:
    force = "--force" in argv
    kept = Path(argv[argv.index("--recordings") + 1]) if "--recordings" in argv else None
    GALLERY.mkdir(parents=True, exist_ok=True)
    gelatina = [sys.executable, "-m", "gelatina"]
    with tempfile.TemporaryDirectory() as scratch:
        for scene in sorted(EXAMPLES.glob("*.toml")):
            video = GALLERY / f"{scene.stem}.mp4"
            if not force and video.exists() and video.stat().st_mtime > scene.stat().st_mtime:
                print(f"gallery: {video.name} is up to date")
                continue
            recording = Path(scratch) / f"{scene.stem}.h5"
            start = time.perf_counter()
            commands = [[*gelatina, "run", str(scene), "-o", str(recording), "--quiet"]]
            if kept is not None and _reusable(kept / f"{scene.stem}.h5", scene):
                recording, commands = kept / f"{scene.stem}.h5", []
            commands.append(
                [
                    *gelatina,
                    "export",
                    str(recording),
                    "--to",
                    "mp4",
                    "-o",
                    str(video),
                    "--size",
                    *VIDEO_SIZE,
                    "--fps",
                    VIDEO_FPS,
                ]
            )
            for command in commands:
                done = subprocess.run(command, capture_output=True, text=True)
                if done.returncode != 0:
                    print(done.stdout + done.stderr, file=sys.stderr)
                    print(f"gallery: {' '.join(command[2:])} failed", file=sys.stderr)
                    return 1
            how = "from the tests' recording" if not commands[:-1] else "run and rendered"
            print(f"gallery: {video.name} {how} in {time.perf_counter() - start:.1f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
