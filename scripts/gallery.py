"""Renders the documentation gallery: every example scene run with its own settings and exported
by `gelatina export --to mp4` into docs/gallery/NAME.mp4 (the site's hook lists them and fails the
build when one is missing). An example whose video is newer than its scene file is skipped, so
a rebuild renders only what changed.

Usage: .venv/bin/python scripts/gallery.py [--force]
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
#: The gallery's videos: small enough for a page of ten, at the recordings' frame rates.
VIDEO_SIZE = ("480", "360")


def main(argv: list[str]) -> int:
    force = "--force" in argv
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
            for command in (
                [*gelatina, "run", str(scene), "-o", str(recording), "--quiet"],
                [*gelatina, "export", str(recording), "--to", "mp4", "-o", str(video), "--size", *VIDEO_SIZE],
            ):
                done = subprocess.run(command, capture_output=True, text=True)
                if done.returncode != 0:
                    print(done.stdout + done.stderr, file=sys.stderr)
                    print(f"gallery: {' '.join(command[2:])} failed", file=sys.stderr)
                    return 1
            print(f"gallery: {video.name} in {time.perf_counter() - start:.1f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
