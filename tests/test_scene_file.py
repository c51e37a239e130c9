"""Scene files: the example parses; wrong keys, types and values are reported with path and line."""

from __future__ import annotations

from pathlib import Path

import pytest

import gelatina as gel

GOOD = """
[scene]
gravity = [0.0, 0.0, -9.81]

[simulation]
duration = 0.5
fps = 30
output = "out.h5"

[materials.jelly]
young = 1e5
poisson = 0.3

[[bodies]]
name = "torus"
material = "jelly"
mesh = { primitive = "torus" }
position = [-1.3, 0.0, 0.0]
pin = [0]

[[bodies]]
name = "block"
material = "jelly"
mesh = { primitive = "box", size = [1, 1, 1], cells = [2, 2, 2], tets_per_cube = 5 }
position = [0.0, 0.0, -3.0]
"""


def write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "scene.toml"
    p.write_text(text)
    return p


def test_good_scene(tmp_path: Path) -> None:
    scene = gel.Scene.from_toml(write(tmp_path, GOOD))
    assert [b.name for b in scene.bodies] == ["torus", "block"]
    assert scene.bodies[0].pinned == [0]
    assert scene.bodies[1].mesh.tet_count == 40
    assert scene.settings.duration == 0.5
    assert scene.settings.output == str(tmp_path / "out.h5")


def test_file_mesh_relative_to_the_scene(tmp_path: Path, shared_meshes: Path) -> None:
    text = GOOD.replace(
        'mesh = { primitive = "torus" }', f'mesh = {{ file = "{shared_meshes / "torus-491.msh"}", scale = 2.0 }}'
    )
    scene = gel.Scene.from_toml(write(tmp_path, text))
    assert scene.bodies[0].mesh.tet_count == 491


@pytest.mark.parametrize(
    ("old", "new", "expected"),
    [
        (
            "fps = 30",
            "fps = 30\nspeed = 2",
            r"scene.toml:8: simulation.speed: unknown key 'speed'; allowed keys are duration",
        ),
        ("fps = 30", 'fps = "fast"', r"scene.toml:7: simulation.fps: expected a finite number"),
        (
            "poisson = 0.3",
            "poisson = 0.7",
            r"scene.toml:12: materials.jelly.poisson: 0.7 is invalid \(Poisson.s ratio\): use a ratio",
        ),
        (  # A modulus so small that the coefficient derived from it underflows to zero (found by
            # the material-values property test): named by the key the user gave.
            "young = 1e5",
            "young = 5e-324",
            r"scene.toml:11: materials.jelly.young: invalid material parameter `alpha` = 0.*use a larger Young",
        ),
        (
            'material = "jelly"\nmesh = { primitive = "torus" }',
            'material = "gum"\nmesh = { primitive = "torus" }',
            r"bodies\[0\].material: no material named 'gum'; defined materials are 'jelly'",
        ),
        ('primitive = "torus"', 'primitive = "donut"', r"bodies\[0\].mesh.primitive: must be one of 'torus', 'box'"),
        (
            '{ primitive = "torus" }',
            '{ primitive = "torus", segments = 2 }',
            r"bodies\[0\].mesh.segments: expected an integer ≥ 3",
        ),
        ("tets_per_cube = 5", "tets_per_cube = 7", r"scene.toml:24: bodies\[1\].mesh.tets_per_cube: must be 5 or 6"),
        (
            "pin = [0]",
            "pin = [500]",
            r"bodies\[0\]: pin of body 'torus': vertex 500 does not exist; the body has 180 vertices",
        ),
        (  # Beyond int64 (found by the schema fuzzer): named, not an OverflowError.
            "pin = [0]",
            "pin = [9223372036854775808]",
            r"bodies\[0\].pin: vertex 9223372036854775808 does not exist: vertex indices run from 0",
        ),
        ("gravity = [0.0, 0.0, -9.81]", "gravity = [0.0, -9.81]", r"scene.toml:3: scene.gravity: expected a list of 3"),
        ("[scene]", "[world]", r"world: unknown table 'world'"),
        (
            "position = [-1.3, 0.0, 0.0]",
            "position = [-1.3, 0.0, nan]",
            r"bodies\[0\].position: expected a finite number",
        ),
    ],
)
def test_errors_name_the_path_line_and_what_is_allowed(tmp_path: Path, old: str, new: str, expected: str) -> None:
    assert old in GOOD
    with pytest.raises(gel.SceneError, match=expected):
        gel.Scene.from_toml(write(tmp_path, GOOD.replace(old, new, 1)))


def test_syntax_and_missing_file_errors(tmp_path: Path) -> None:
    with pytest.raises(gel.SceneError, match=r"invalid TOML: .*line 2"):
        gel.Scene.from_toml(write(tmp_path, "[scene]\ngravity = [0, 0,, 1]\n"))
    with pytest.raises(gel.SceneError, match="no such scene file"):
        gel.Scene.from_toml(tmp_path / "none.toml")


def test_the_generated_reference_names_every_key_the_parser_takes() -> None:
    from gelatina import scene_file as sf
    from gelatina.scene_reference import reference_markdown

    page = reference_markdown()
    tables = [
        sf.SCENE_KEYS,
        sf.SIMULATION_KEYS,
        sf.MATERIAL_KEYS,
        sf.BODY_KEYS,
        sf.FILE_MESH_KEYS,
        sf.INLINE_MESH_KEYS,
        sf.TETRAHEDRALIZE_KEYS,
        sf.DRAG_KEYS,
        sf.CONSTRAINTS_KEYS,
        *sf.MESH_KEYS.values(),
        *(keys for _, keys, _, _, _ in sf._CALLS),
    ]
    for keys in tables:
        for key, (_, what) in keys.items():
            shown = what.replace("[", "\\[").replace("]", "\\]").replace("|", "\\|")
            assert f"| `{key}`" in page and shown in page, key
    for table, *_ in sf._CALLS:
        assert f"## `[[{table}]]`" in page
