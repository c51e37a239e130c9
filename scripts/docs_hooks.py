"""mkdocs hooks of the documentation site: pages generated at build time from one source of
truth each, so they cannot fall out of date.

- ``scene-file-reference.md`` from the scene-file parser's tables (gelatina.scene_reference);
- ``gallery.md``, one video per example scene, from the videos ``scripts/gallery.py`` renders
  into ``docs/gallery/`` (an example without its video fails the build, naming it).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from mkdocs.exceptions import PluginError
from mkdocs.structure.files import File, Files

ROOT = Path(__file__).resolve().parent.parent
EXAMPLES = ROOT / "examples"
GALLERY = ROOT / "docs" / "gallery"


def _first_comment(scene: Path) -> str:
    """The example's description: the first paragraph of the comment at the top of its file."""
    lines = []
    for line in scene.read_text(encoding="utf-8").splitlines():
        text = line.lstrip("#").strip()
        if not line.startswith("#") or not text:
            break
        lines.append(text)
    return " ".join(lines) or scene.stem


def gallery_markdown() -> str:
    out = [
        "# Gallery",
        "",
        "Every example scene of the repository (`examples/`), run with its own settings and rendered by",
        "`gelatina export --to mp4` (`scripts/gallery.py` makes them; the site's build fails if one is",
        "missing). Run one yourself: `gelatina run examples/NAME.toml`, then `gelatina view`.",
        "",
    ]
    missing = []
    for scene in sorted(EXAMPLES.glob("*.toml")):
        video = GALLERY / f"{scene.stem}.mp4"
        if not video.is_file():
            missing.append(scene.name)
            continue
        out += [
            f"## {scene.stem}",
            "",
            _first_comment(scene),
            "",
            f'<video src="../gallery/{scene.stem}.mp4" controls loop muted playsinline width="640"></video>',
            "",
            f"`gelatina run examples/{scene.name}`",
            "",
        ]
    if missing:
        raise PluginError(f"the gallery has no video of {', '.join(missing)}: run `python scripts/gallery.py` first")
    return "\n".join(out)


def on_files(files: Files, config: Any) -> Files:
    from gelatina.scene_reference import reference_markdown

    files.append(File.generated(config, "scene-file-reference.md", content=reference_markdown()))
    files.append(File.generated(config, "gallery.md", content=gallery_markdown()))
    return files
