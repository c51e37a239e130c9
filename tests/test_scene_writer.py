"""Scenes written back as scene files (Scene.to_toml) and recordings that carry their scene.

The claim tested is exactness: the text read back builds the same model (the ModelSpec's SHA-256
fingerprint covers every array's bytes and every number), the same settings, and a run of it gives
the same frames bit for bit. Render surfaces are re-embedded from written positions, so their
weights agree to rounding (a few ulps of a weight of order one)."""

from __future__ import annotations

import dataclasses
import math
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest
import tomllib
from hypothesis import example, given, settings
from hypothesis import strategies as st

import gelatina as gel
from gelatina import toml_text
from gelatina.transforms import unit_vector

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"
#: Render weights are barycentric coordinates of order one, recomputed from positions that
#: went through one more affine map: they agree to a few ulps of one.
RENDER_WEIGHT_TOLERANCE = 1e-12


def _same_scene(a: gel.Scene, b: gel.Scene) -> None:
    assert a.build().fingerprint == b.build().fingerprint
    assert dataclasses.replace(a.settings, output=None) == b.settings
    for x, y in zip(a.bodies, b.bodies, strict=True):
        assert list(x.materials) == list(y.materials)
        assert (x.render is None) == (y.render is None), x.name
        if x.render is not None and y.render is not None:
            assert np.array_equal(x.render.faces, y.render.faces)
            np.testing.assert_allclose(
                x.render.positions(x.mesh.vertices), y.render.positions(y.mesh.vertices), rtol=0, atol=1e-12
            )


@pytest.mark.parametrize("example", sorted(p.name for p in EXAMPLES.glob("*.toml")))
def test_every_example_reads_back_as_itself(example: str) -> None:
    scene = gel.Scene.from_toml(EXAMPLES / example)
    text = scene.to_toml()
    again = gel.Scene.from_toml(text)
    _same_scene(scene, again)
    # Writing the scene read back gives the same text: nothing drifts over round trips.
    assert again.to_toml() == text


def _everything() -> gel.Scene:
    """A scene built in Python with one of every part a scene file can hold, with values that
    are not round in binary (normals, degrees, a rotation matrix)."""
    scene = gel.Scene(
        gravity=(0.1, -0.2, -9.81),
        collision=gel.CollisionParameters(thickness_relative=2e-4),
        contact=gel.ContactResponse(sweeps=30, resting_speed=0.07),
    )
    soft = gel.Material(young=1.3e5, poisson=0.31, density=1100.0, shear_viscosity=2.0)
    hard = gel.Material("neo-hookean", young=7e5, poisson=0.27)
    paper = gel.Material(alpha=1.1e4, beta=2.3e3)
    bar = gel.mesh.box(size=(0.4, 0.1, 0.1), cells=(4, 1, 1))
    labels = np.where(bar.vertices[bar.tets].mean(axis=1)[:, 0] > 0, "hard", "soft")
    a = scene.add_body(
        bar, {"soft": soft, "hard": hard}, regions=labels, name="bar", position=(0.0, 0.0, 0.5), rotation=(10, 20, 33.3)
    )
    # A rotation matrix: not expressible as Euler angles, so the mesh is written placed.
    c, s = math.cos(0.3), math.sin(0.3)
    b = scene.add_body(
        gel.mesh.box(size=(0.1, 0.1, 0.1)),
        paper,
        name="cube",
        rotation=np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]),
        position=(0.2 + 0.05 * c, 0.05 * s, 0.62),
        velocity=(0.1, 0.0, 0.0),
        angular_velocity=(0.0, 0.0, 0.5),
        friction=0.4,
        restitution=0.2,
    )
    glued, _ = gel.mesh.glue(
        gel.mesh.merge(gel.mesh.single_tet(0.1), gel.mesh.single_tet(0.1).translated((0.2, 0, 0)))[0]
    )
    g = scene.add_body(glued, soft, name="pair", position=(-0.5, 0.0, 0.3), collide=False, impact="vertex")
    tag = scene.add_body(
        gel.mesh.single_tet(0.05), paper, name="tag", position=tuple(g.mesh.vertices[1]), collide=False
    )
    scene.pin(a, [0, 1])
    scene.joint(g, [1], tag, name="hinge", compliance=1e-6)
    scene.attach(g, [3], a, 5)
    p1, p2 = b.mesh.vertices[1], b.mesh.vertices[2]
    normal = np.cross(p2 - p1, (1.0, 2.0, 3.0))
    scene.slide(b, [1, 2], plane=(tuple(p1), tuple(normal)), name="side", compliance=1e-5)
    scene.slide(g, [0], line=(tuple(g.mesh.vertices[0]), (0.3, -0.7, 0.2)))
    scene.distance(a, [2], g, [1])
    scene.prescribe(
        g,
        [4],
        [(0.0, (0.0, 0.0, 0.0)), (0.5, (0.01, 0.0, 0.0))],
        interpolation="smooth",
        rotation=((0.0, 0.0, 0.3), (0.0, 1.0, 1.0), [(0.0, 0.0), (0.5, 33.3)]),
    )
    scene.add_force(a, [3, 4], keyframes=[(0.0, (0.0, 0.0, 0.0)), (0.3, (0.0, 0.1, -0.2))])
    scene.add_force(b, [5], (0.0, 0.0, 0.01), impulse_at=0.1)
    scene.add_spring(
        b, [6], stiffness=50.0, damping=0.3, anchor_keyframes=[(0.0, (0.2, 0.0, 0.8)), (1.0, (0.3, 0, 0.8))]
    )
    scene.add_drag(linear=0.2, quadratic=0.5, medium_density=1.2, wind=(1.0, 0.5, 0.0))
    scene.add_plane((0.0, 0.0, -0.2), (0.1, 0.2, 1.0), friction=0.3, static_friction=0.45, restitution=0.1)
    ramp = (np.array([[-1.0, -1.0, -0.1], [1.0, -1.0, -0.15], [0.0, 1.0, -0.12]]), np.array([[0, 1, 2]]))
    scene.add_obstacle(ramp, position=(0.0, 0.0, -0.01), rotation=(1.0, 2.0, 3.0), scale=1.1, friction=0.2)
    scene.disable_collision(a, b)
    scene.disable_collision(b)
    scene.constraint_stabilization(40.0, 0.8)
    scene.settings = gel.RunSettings(duration=0.05, fps=100, rtol=1e-5, max_step=1e-3)
    return scene


def test_a_python_scene_with_every_part_reads_back_as_itself() -> None:
    scene = _everything()
    text = scene.to_toml()
    again = gel.Scene.from_toml(text)
    _same_scene(scene, again)
    assert again.to_toml() == text
    assert 'primitive = "box"' in text and "rotation = [10.0, 20.0, 33.3]" in text
    # The cube was rotated by a matrix and the pair glued: both written placed, inline.
    assert tomllib.loads(text)["bodies"][1]["mesh"].keys() == {"vertices", "tets"}


def test_a_scene_written_to_a_path_puts_its_meshes_beside_it(tmp_path: Path) -> None:
    scene = _everything()
    path = tmp_path / "all.toml"
    text = scene.to_toml(path)
    assert path.read_text() == text
    assert sorted(p.name for p in tmp_path.glob("*.vtu")) == ["all.cube.vtu", "all.obstacle0.vtu", "all.pair.vtu"]
    _same_scene(scene, gel.Scene.from_toml(path))


def test_a_tetrahedralized_mesh_and_its_render_surface_read_back() -> None:
    scene = gel.Scene.from_toml(EXAMPLES / "pebble.toml")
    assert scene.bodies[0].render is not None
    _same_scene(scene, gel.Scene.from_toml(scene.to_toml()))


def test_the_scene_read_back_runs_to_the_same_frames() -> None:
    scene = _everything()
    again = gel.Scene.from_toml(scene.to_toml())
    a, b = scene.simulate(), again.simulate()
    assert a.frame_count == b.frame_count > 3
    assert np.array_equal(a.positions, b.positions)
    assert np.array_equal(a.energy.total, b.energy.total)


def test_force_callbacks_are_refused_by_name() -> None:
    scene = gel.Scene()
    scene.add_body(gel.mesh.single_tet(), gel.Material(young=1e5, poisson=0.3))
    scene.add_force_callback(lambda t, x, v: np.zeros_like(x))
    with pytest.raises(gel.GelatinaError, match="Python force callback"):
        scene.to_toml()


def test_a_recording_made_from_python_carries_its_scene_and_reruns(tmp_path: Path) -> None:
    scene = _everything()
    rec = scene.simulate(output=tmp_path / "a.h5", duration=0.03)
    stored = gel.load(tmp_path / "a.h5")
    assert stored.scene_source == ""
    assert tomllib.loads(stored.scene_text)["simulation"]["duration"] == 0.03
    again = stored.scene().simulate()
    assert np.array_equal(again.positions, rec.positions)


def test_a_recording_of_a_scene_with_callbacks_says_what_it_lacks(tmp_path: Path) -> None:
    scene = gel.Scene()
    scene.add_body(gel.mesh.single_tet(), gel.Material(young=1e5, poisson=0.3))
    scene.add_force_callback(lambda t, x, v: np.zeros_like(x))
    scene.simulate(duration=0.02, output=tmp_path / "cb.h5")
    with pytest.raises(gel.RecordingError, match="Python force callback"):
        gel.load(tmp_path / "cb.h5").scene()


def test_gelatina_run_from_a_recording_gives_the_same_file_contents(tmp_path: Path) -> None:
    first = tmp_path / "torus.h5"
    cli = [sys.executable, "-m", "gelatina", "run"]
    subprocess.run([*cli, str(EXAMPLES / "torus.toml"), "-o", str(first), "--duration", "0.2", "--quiet"], check=True)
    done = subprocess.run([*cli, "--from", str(first), "--quiet"], check=True, capture_output=True, text=True)
    second = tmp_path / "torus.rerun.h5"
    assert str(second.name) in done.stderr
    with h5py.File(first) as a, h5py.File(second) as b:
        assert a.attrs["scene"] == b.attrs["scene"]
        for key in ("frames/positions", "frames/velocities", "frames/energy_density", "energy/total"):
            assert np.array_equal(a[key][()], b[key][()]), key
    wrong = subprocess.run([*cli, str(EXAMPLES / "torus.toml"), "--from", str(first)], capture_output=True, text=True)
    assert wrong.returncode != 0 and "one of them" in wrong.stderr


@given(st.lists(st.floats(allow_nan=False, allow_infinity=False), min_size=3, max_size=3))
# Found by hypothesis: a vector whose divisions cycle between two neighbours (norms 1 ± 1 ulp).
@example(v=[4.740770000080005e16, 5.7070735860900824e16, 5.7070735860900824e16])
# Found by hypothesis: a small entry drifting by an ulp a round, for longer than any bound.
@example(v=[562500002.0, 3.558984963080407e16, 3.558984963080407e16])
@settings(max_examples=2000, deadline=None)
def test_a_normal_normalized_again_is_the_same(v: list[float]) -> None:
    if not any(v):
        return
    u = unit_vector(v)
    assert unit_vector(u) == u


_SCALARS = (
    st.booleans()
    | st.integers(min_value=-(2**63), max_value=2**63 - 1)
    | st.floats(allow_nan=False)
    | st.text(max_size=12)
)
_VALUES = st.recursive(
    _SCALARS,
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=6), inner, max_size=3),
    max_leaves=12,
)


@given(
    st.dictionaries(
        st.text(min_size=1, max_size=8),
        _VALUES | st.dictionaries(st.text(min_size=1, max_size=6), _VALUES, max_size=3),
        max_size=5,
    )
)
@settings(max_examples=300, deadline=None)
def test_toml_text_reads_back_as_the_document(document: dict[str, object]) -> None:
    # TOML arrays of tables and tables of tables are written as sections; other values inline.
    assert tomllib.loads(toml_text.dumps(document)) == document
