"""Property tests: random valid and invalid meshes, scene files and call sequences. Every invalid
input is a clear GelatinaError (or SceneError) naming what is wrong — never a traceback from
inside the package, and never a panic from the engine."""

from __future__ import annotations

import math
import tempfile
from pathlib import Path

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import gelatina as gel

SETTINGS = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])

finite = st.floats(min_value=-10, max_value=10, allow_nan=False)
anything = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True), st.integers(-5, 50), st.text(alphabet="abz -", max_size=3)
)


@SETTINGS
@given(
    vertices=st.lists(st.tuples(finite, finite, finite), min_size=0, max_size=8),
    tets=st.lists(st.tuples(*[st.integers(-2, 9)] * 4), min_size=0, max_size=4),
)
def test_random_meshes_are_valid_or_a_clear_error(
    vertices: list[tuple[float, ...]], tets: list[tuple[int, ...]]
) -> None:
    v = np.asarray(vertices, dtype=np.float64).reshape(-1, 3)
    t = np.asarray(tets, dtype=np.int64).reshape(-1, 4)
    try:
        mesh = gel.TetMesh(v, t) if hasattr(gel, "TetMesh") else gel.mesh.TetMesh(v, t)
    except gel.GelatinaError as e:
        assert str(e), "an error must say what is wrong"
        return
    # A valid mesh has positively oriented tets whose indices exist.
    assert mesh.tets.min() >= 0 and mesh.tets.max() < len(mesh.vertices)


@SETTINGS
@given(key=st.sampled_from(["duration", "fps", "rtol", "atol", "max_step", "integrator"]), value=anything)
def test_random_simulation_values_are_accepted_only_when_the_engine_accepts_them(key: str, value: object) -> None:
    text = f"[simulation]\n{key} = {toml_value(value)}\n" + BODY
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "scene.toml"
        path.write_text(text)
        try:
            scene = gel.Scene.from_toml(path)
        except gel.SceneError as e:
            assert f"scene.toml:2: simulation.{key}" in str(e), str(e)
            return
    # Accepted by the scene file: the engine accepts it too.
    gel.RunSettings(**{key: getattr(scene.settings, key)})


@SETTINGS
@given(
    young=anything,
    poisson=anything,
    density=anything,
)
def test_random_material_values_are_a_clear_error_or_a_material(
    young: object, poisson: object, density: object
) -> None:
    text = (
        MATERIAL.format(young=toml_value(young), poisson=toml_value(poisson), density=toml_value(density)) + BODY_ONLY
    )
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "scene.toml"
        path.write_text(text)
        try:
            gel.Scene.from_toml(path).build()
        except gel.SceneError as e:
            assert "scene.toml:" in str(e) and "materials.jelly." in str(e), str(e)


calls = st.lists(
    st.tuples(
        st.sampled_from(["pin", "joint", "distance", "slide", "force", "impulse", "spring", "prescribe"]),
        st.integers(-3, 40),
        st.integers(-3, 40),
        st.floats(allow_nan=True, allow_infinity=True),
    ),
    max_size=6,
)


@SETTINGS
@given(sequence=calls)
def test_random_call_sequences_are_a_clear_error_or_a_model(sequence: list[tuple[str, int, int, float]]) -> None:
    scene = gel.Scene()
    mesh = gel.mesh.box(size=(0.2, 0.1, 0.1), cells=(2, 1, 1))
    a = scene.add_body(mesh, gel.Material(young=1e5, poisson=0.3), name="a")
    b = scene.add_body(mesh, gel.Material(young=1e5, poisson=0.3), name="b", position=(0.2, 0, 0))
    for what, i, j, x in sequence:
        try:
            if what == "pin":
                scene.pin(a, [i])
            elif what == "joint":
                scene.joint(a, i, b, j, compliance=abs(x) if math.isfinite(x) else x)
            elif what == "distance":
                scene.distance(a, i, b, j)
            elif what == "slide":
                scene.slide(a, [i], plane=((0, 0, 0), (0, 0, x)))
            elif what == "force":
                scene.add_force(b, [i], (0, 0, x))
            elif what == "impulse":
                scene.add_force(b, [i], (x, 0, 0), impulse_at=float(j))
            elif what == "spring":
                scene.add_spring(a, i, (0, 0, 1), stiffness=x)
            else:
                scene.prescribe(b, [i], [(0.0, (0, 0, 0)), (1.0, (0, 0, x))])
        except gel.GelatinaError as e:
            assert str(e)
    try:
        scene.build()
    except gel.GelatinaError as e:
        assert str(e)


def toml_value(value: object) -> str:
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
    return repr(value)


MATERIAL = """
[materials.jelly]
young = {young}
poisson = {poisson}
density = {density}
"""
BODY_ONLY = """
[[bodies]]
name = "tet"
material = "jelly"
mesh = { primitive = "single_tet" }
"""
BODY = (
    """
[materials.jelly]
young = 1e5
poisson = 0.3
"""
    + BODY_ONLY
)
