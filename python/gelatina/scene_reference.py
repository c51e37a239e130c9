"""The scene-file reference, generated from the parser's own tables (:mod:`gelatina.scene_file`):
every table, every key, what it means, the keys a table must have and the values the engine
accepts. The documentation site's reference page is this text, so the page and the parser cannot
disagree (docs/scene-format.md explains the format with examples)."""

from __future__ import annotations

from collections.abc import Mapping

from gelatina import scene_file as sf
from gelatina.vocabulary import RANGES

__all__ = ["reference_markdown"]

#: Single tables, in the order a scene file usually has them: name, keys, what it is.
_TABLES = (
    ("scene", sf.SCENE_KEYS, "the world: gravity, mass matrix, collision and contact settings"),
    ("simulation", sf.SIMULATION_KEYS, "how the scene runs (`gelatina run` and `Scene.simulate`)"),
    ("materials.NAME", sf.MATERIAL_KEYS, "a named material (any number of them)"),
    ("drag", sf.DRAG_KEYS, "the medium's resistance"),
    ("constraints", sf.CONSTRAINTS_KEYS, "drift stabilization of hard constraints"),
)
#: What each array of tables is, by its name.
_ARRAYS = {
    "selections": "a named vertex selection, usable wherever vertices are asked",
    "pins": "vertices held fixed",
    "joints": "two vertices that coincide (a ball joint)",
    "attachments": "a vertex held at barycentric coordinates inside another body's tet",
    "slides": "vertices kept on a plane or a line",
    "distances": "two vertices kept at their starting distance",
    "prescribed": "vertices moved exactly along a path",
    "forces": "a force (or an impulse) on vertices",
    "springs": "a spring with damper from a vertex to an anchor",
    "planes": "an infinite static plane collider",
    "obstacles": "a fixed triangle mesh collider",
    "no_collisions": "bodies that do not collide (with each other, or with themselves)",
}


def _rows(keys: Mapping[str, tuple[object, str]], required: tuple[str, ...] = ()) -> list[str]:
    lines = ["| key | meaning |", "|---|---|"]
    for key, (_, what) in keys.items():
        mark = " (required)" if key in required else ""
        # Brackets escaped: "[[x, y, z], ...] [m]" would read as a Markdown reference link.
        shown = what.replace("[", "\\[").replace("]", "\\]").replace("|", "\\|")
        lines.append(f"| `{key}`{mark} | {shown} |")
    return lines


def reference_markdown() -> str:
    """The reference as Markdown."""
    out = [
        "# Scene-file reference",
        "",
        "Generated from the parser's tables (`gelatina.scene_reference`): every key a scene file may",
        "have. A key not listed here is an error naming the file, the line and the allowed keys.",
        "Examples and explanations: [Scene files](scene-format.md).",
        "",
    ]
    for name, keys, what in _TABLES:
        out += [f"## `[{name}]`", "", what[0].upper() + what[1:] + ".", "", *_rows(keys), ""]
    out += [
        "## `[[bodies]]`",
        "",
        "One table per body. `material` and `mesh` are required.",
        "",
        *_rows(sf.BODY_KEYS, ("material", "mesh")),
        "",
        "### `mesh`",
        "",
        'A primitive (`{ primitive = "torus", … }`), a file (`{ file = "…" }`) or the mesh inline.',
        "",
    ]
    for primitive, keys in sf.MESH_KEYS.items():
        out += [f'#### `primitive = "{primitive}"`', "", *_rows(keys), ""]
    out += ["#### A file", "", *_rows(sf.FILE_MESH_KEYS, ("file",)), ""]
    out += ["`tetrahedralize = { … }` takes:", "", *_rows(sf.TETRAHEDRALIZE_KEYS), ""]
    out += ["#### Inline", "", *_rows(sf.INLINE_MESH_KEYS, ("vertices", "tets")), ""]
    for table, keys, method, required, _ in sf._CALLS:
        out += [
            f"## `[[{table}]]`",
            "",
            f"{_ARRAYS[table][0].upper() + _ARRAYS[table][1:]} (`Scene.{method}`).",
            "",
            *_rows(keys, required),
            "",
        ]
    out += [
        "## Vertex selections",
        "",
        "Keys that take vertices accept indices (`3`, `[0, 4, 7]`), a selection's name, `{ near = [x, y, z] }`,",
        "`{ box = { min = [..], max = [..] } }` or `{ plane_side = { point = [..], normal = [..] } }`.",
        "",
        "## Ranges the engine accepts",
        "",
        "| quantity | valid values |",
        "|---|---|",
        *[f"| {name} | {r.allowed} |" for name, r in RANGES.items()],
        "",
    ]
    return "\n".join(out)
