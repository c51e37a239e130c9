"""Regression tests for the defects found in the architecture review: each failed before its fix."""

from __future__ import annotations

import ast
from pathlib import Path

import numpy as np
import pytest

import gelatina as gel
from conftest import EXAMPLES, ROOT


def two_cubes_without_floor() -> gel.Scene:
    """A cube thrown at another in free space: bodies collide, and there is no plane or obstacle."""
    scene = gel.Scene(gravity=(0, 0, 0))
    mesh = gel.mesh.box(size=(0.1, 0.1, 0.1), cells=(1, 1, 1))
    rubber = gel.Material(young=1e5, poisson=0.3, density=1000.0)
    scene.add_body(mesh, rubber, name="still")
    scene.add_body(mesh, rubber, name="thrown", position=(0.15, 0, 0), velocity=(-1.0, 0, 0))
    return scene


def test_contacts_are_recorded_between_bodies_when_the_scene_has_no_floor(tmp_path: Path) -> None:
    for output in (None, tmp_path / "cubes.h5"):
        rec = two_cubes_without_floor().simulate(0.12, 100, integrator="rkf45", rtol=1e-4, output=output)
        assert any(len(rec.contact_impulses(k)[0]) for k in range(rec.frame_count)), "no impulse was recorded"
        # The thrown cube stops short of the still one and both move on: momentum went across.
        v = np.diff(rec.positions[-2:], axis=0)[0]
        assert v[:8, 0].mean() < 0


def test_an_automatic_constraint_name_never_takes_one_the_user_gave() -> None:
    scene = gel.Scene()
    mesh = gel.mesh.box(size=(0.3, 0.1, 0.1), cells=(3, 1, 1))
    a = scene.add_body(mesh, gel.Material(young=1e5, poisson=0.3), name="a")
    b = scene.add_body(mesh, gel.Material(young=1e5, poisson=0.3), name="b", position=(0.3, 0, 0))
    assert scene.joint(a, 5, b, 0, name="joint 1") == "joint 1"
    assert scene.joint(a, 7, b, 2) == "joint 0"
    assert scene.joint(a, 4, b, 3) == "joint 2"  # "joint 1" is the user's
    with pytest.raises(
        gel.GelatinaError, match=r"cannot be named 'joint 0': constraint 1 \(joint\) is already named 'joint 0'"
    ):
        scene.joint(a, 6, b, 1, name="joint 0")
    assert len({c.name for c in scene.constraints}) == len(scene.constraints)


def test_the_scene_file_takes_exactly_the_ranges_the_engine_takes(tmp_path: Path) -> None:
    text = (EXAMPLES / "torus.toml").read_text()
    for old, new, where in (
        ("poisson = 0.3", "poisson = 0.5", "poisson: 0.5 is invalid"),
        ("rtol = 1e-6", "rtol = 1.0", "simulation.rtol: 1.0 is invalid"),
    ):
        assert old in text
        path = tmp_path / "bad.toml"
        path.write_text(text.replace(old, new))
        with pytest.raises(gel.SceneError, match=rf"bad.toml:\d+: .*{where}"):
            gel.Scene.from_toml(path)
    # The engine agrees: the same values are errors from Python.
    with pytest.raises(gel.GelatinaError, match="poisson"):
        gel.Material(young=1e5, poisson=0.5)
    with pytest.raises(gel.GelatinaError, match="rtol = 1 is invalid"):
        gel.RunSettings(rtol=1.0)


def test_scene_simulate_honours_the_scene_files_table_and_takes_overrides(tmp_path: Path) -> None:
    text = (EXAMPLES / "torus.toml").read_text().replace('output = "torus.h5"', 'output = "here.h5"')
    path = tmp_path / "torus.toml"
    path.write_text(text.replace("duration = 1.8", "duration = 0.05"))
    scene = gel.Scene.from_toml(path)
    assert scene.settings.duration == 0.05 and scene.settings.output == str(tmp_path / "here.h5")
    rec = scene.simulate()
    assert rec.path == tmp_path / "here.h5" and rec.times[-1] == pytest.approx(0.05)
    assert rec.attrs["rtol"] == scene.settings.rtol
    rec = scene.simulate(0.02, 100, integrator="dopri5", settings=scene.settings.in_memory())
    assert rec.path is None and rec.frame_count == 3 and rec.attrs["integrator"] == "dopri5"


def crushed_beam(model: str) -> gel.Scene:
    """A floppy beam clamped at x = 0 whose first cross-section (x = 0.1 m) is pushed 0.15 m back,
    through the clamp: its root tets are crushed through zero volume."""
    scene = gel.Scene(gravity=(0, 0, 0))
    mesh = gel.mesh.box(size=(0.4, 0.1, 0.1), cells=(4, 1, 1))
    beam = scene.add_body(mesh, gel.Material(model, young=1e3, poisson=0.3), name="beam")
    scene.disable_collision(beam)  # about the elastic energy alone
    scene.pin(beam, gel.select.box(min=(-1e-3, -1, -1), max=(1e-3, 1, 1)))
    section = gel.select.box(min=(0.1 - 1e-3, -1, -1), max=(0.1 + 1e-3, 1, 1))
    scene.prescribe(beam, section, [(0.0, (0, 0, 0)), (0.1, (-0.15, 0, 0))], interpolation="smooth")
    return scene


def test_inverted_tets_are_counted_per_frame_and_pass_for_stable_neo_hookean() -> None:
    rec = crushed_beam("stable-neo-hookean").simulate(0.15, 100)
    assert rec.complete and rec.frame_inverted_tets[0] == 0
    assert rec.frame_inverted_tets.max() > 0
    assert rec.stats["max_inverted_tets"] == rec.frame_inverted_tets.max()
    # The paper's energy has a volume barrier: the same push cannot go through.
    with pytest.raises(gel.GelatinaError, match=r"inverts tet|step size fell|non-finite"):
        crushed_beam("liesenfeld-stolfi").simulate(0.15, 100)


def test_model_surface_is_the_engines() -> None:
    scene = gel.Scene.from_toml(EXAMPLES / "stack.toml")
    model = scene.build()
    np.testing.assert_array_equal(model.surface_faces, gel.mesh.TetMesh(model.rest_positions, model.tets).surface.faces)


def test_no_import_cycles_among_the_python_modules() -> None:
    """Module-level imports of python/gelatina form no cycle (imports inside functions are
    deferred on purpose and left out)."""
    package = ROOT / "python" / "gelatina"
    graph: dict[str, set[str]] = {}
    for path in package.rglob("*.py"):
        name = ".".join(("gelatina", *path.relative_to(package).with_suffix("").parts)).removesuffix(".__init__")
        deps: set[str] = set()
        for node in ast.parse(path.read_text()).body:
            if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("gelatina"):
                deps.add(node.module)
                deps.update(f"{node.module}.{a.name}" for a in node.names)
            elif isinstance(node, ast.If):  # TYPE_CHECKING blocks are not run
                continue
        graph[name] = deps
    graph = {k: {d for d in v if d in graph and d != k} for k, v in graph.items()}

    def visit(node: str, stack: list[str]) -> None:
        if node in stack:
            raise AssertionError(f"import cycle: {' -> '.join([*stack[stack.index(node) :], node])}")
        for d in sorted(graph[node]):
            if d != "gelatina":
                visit(d, [*stack, node])

    for module in sorted(graph):
        visit(module, [])


def test_tunables_are_values_settable_from_python_and_the_scene_file(tmp_path: Path) -> None:
    text = (EXAMPLES / "torus.toml").read_text().replace("duration = 1.8", "duration = 0.1")
    path = tmp_path / "tuned.toml"
    path.write_text(
        text.replace("[simulation]", "[simulation]\nstep_control = { max_factor = 1.5, safety = 0.8 }").replace(
            "[scene]", "[scene]\ncollision = { thickness_relative = 2e-4 }"
        )
    )
    scene = gel.Scene.from_toml(path)
    assert scene.settings.step_control == gel.StepControl(max_factor=1.5, safety=0.8)
    assert scene.collision == gel.CollisionParameters(thickness_relative=2e-4)
    tuned = scene.simulate(settings=scene.settings.in_memory())
    plain = scene.simulate(settings=scene.settings.in_memory().replace(step_control=gel.StepControl()))
    # A slower-growing, more cautious controller takes more steps for the same run.
    assert tuned.stats["steps"] > plain.stats["steps"]
    for bad, message in (
        ("step_control = { max_factor = 0.5 }", r"simulation.step_control: .*max_factor = 0.5 is invalid"),
        ("step_control = { speed = 2 }", r"simulation.step_control: unknown key 'speed'"),
    ):
        path.write_text(text.replace("[simulation]", "[simulation]\n" + bad))
        with pytest.raises(gel.SceneError, match=rf"tuned.toml:\d+: {message}"):
            gel.Scene.from_toml(path)
    path.write_text(text.replace("[scene]", "[scene]\ncollision = { thickness_relative = 2.0 }"))
    with pytest.raises(gel.SceneError, match=r"scene.collision: .*thickness_relative = 2 is invalid"):
        gel.Scene.from_toml(path)
    with pytest.raises(gel.GelatinaError, match="contact_gap_relative = -1"):
        gel.CollisionParameters(contact_gap_relative=-1.0)


def test_contact_response_is_a_value_settable_from_python_and_the_scene_file(tmp_path: Path) -> None:
    text = (EXAMPLES / "drop.toml").read_text()
    assert "[scene]" in text
    path = tmp_path / "drop.toml"
    path.write_text(text.replace("[scene]", "[scene]\ncontact = { sweeps = 10, resting_speed = 0.2 }"))
    scene = gel.Scene.from_toml(path)
    assert scene.contact == gel.ContactResponse(sweeps=10, resting_speed=0.2)
    fewer = scene.simulate(0.5, 30, settings=scene.settings.in_memory())
    default = gel.Scene.from_toml(EXAMPLES / "drop.toml")
    plain = default.simulate(0.5, 30, settings=default.settings.in_memory())
    assert fewer.stats["steps"] != plain.stats["steps"]  # the response is used
    path.write_text(text.replace("[scene]", "[scene]\ncontact = { slip_speed = 1e-6 }"))
    with pytest.raises(
        gel.SceneError, match=r"drop.toml:\d+: scene.contact: .*slip_speed = 0.000001 is below stick_speed"
    ):
        gel.Scene.from_toml(path)
    with pytest.raises(gel.GelatinaError, match="sweeps = 0"):
        gel.ContactResponse(sweeps=0)
