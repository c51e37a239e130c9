"""Constraints, prescribed motion and external forces through the Python API and scene files
(issue: constraints, articulated bodies and external forces).

Bounds: an adaptive step keeps each local error below atol + rtol·|y|, and Baumgarte
stabilization keeps constraint drift from accumulating, so drift stays within a few local
errors: DRIFT_PER_RTOL · rtol · (body size). The audit closes within AUDIT_PER_RTOL · rtol of
the energy exchanged, as for unconstrained runs (test_simulate.py).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import gelatina as gel
from conftest import EXAMPLES

DRIFT_PER_RTOL = 10.0
AUDIT_PER_RTOL = 100.0
G = 9.81


def bar(scene: gel.Scene, name: str, x: float = 0.0, *, viscosity: float = 0.0, young: float = 1e5) -> gel.scene.Body:
    mesh = gel.mesh.box(size=(0.3, 0.1, 0.1), cells=(3, 1, 1))
    material = gel.Material(young=young, poisson=0.3, density=1000.0, shear_viscosity=viscosity)
    return scene.add_body(mesh, material, name=name, position=(x, 0.0, 0.0))


def run(scene: gel.Scene, duration: float, fps: float = 30.0, rtol: float = 1e-6, **kw: object) -> gel.Recording:
    """Runs `scene` in memory (or to ``output=``), whatever its scene file's output says."""
    return scene.simulate(duration, fps, rtol=rtol, settings=scene.settings.in_memory(), **kw)  # type: ignore[arg-type]


def test_body_hanging_from_pins_comes_to_rest_and_reactions_sum_to_its_weight() -> None:
    scene = gel.Scene()
    b = bar(scene, "bar", viscosity=3000.0)
    scene.pin(b, gel.select.plane_side(point=(-0.15, 0, 0), normal=(-1, 0, 0)))
    rec = run(scene, 2.0, fps=10)
    weight = 0.3 * 0.1 * 0.1 * 1000.0 * G
    assert np.abs(rec.velocities[-1]).max() < 1e-4
    np.testing.assert_allclose(rec.reactions[-1].sum(axis=0), [0, 0, weight], atol=1e-4 * weight)
    assert rec.reaction_vertices.tolist() == rec.pinned.tolist()


def test_chain_example_swings_with_bounded_joint_drift_and_a_closed_audit(tmp_path: Path) -> None:
    scene = gel.Scene.from_toml(EXAMPLES / "chain.toml")
    rec = run(scene, 3.0, fps=60, output=tmp_path / "chain.h5")
    assert rec.constraint_names == ["hinge 1a", "hinge 1b", "hinge 2a", "hinge 2b"]
    assert rec.constraint_drift.shape == (181, 4) and rec.constraint_forces.shape == (181, 4, 3)
    assert rec.constraint_drift.max() < DRIFT_PER_RTOL * 1e-6 * 0.4
    # It swings: the last link falls through most of the chain's length and back up.
    tip_z = rec.body_positions("link2")[:, :, 2].min(axis=1)
    assert tip_z.min() < -0.9 and tip_z[-60:].max() > tip_z.min() + 0.3
    assert rec.energy.relative_drift < AUDIT_PER_RTOL * 1e-6
    # The joints carry the links' weight: at some frame their forces are of that size.
    link_weight = 0.4 * 0.08 * 0.08 * 1000 * G
    assert np.linalg.norm(rec.constraint_forces, axis=2).max() > link_weight


def test_prescribed_vertices_follow_their_path_exactly_and_the_audit_counts_their_work() -> None:
    for interpolation in ("linear", "smooth"):
        scene = gel.Scene()
        b = bar(scene, "jelly", viscosity=5.0)
        keys = [(0.0, (0, 0, 0)), (0.2, (0.0, 0.0, 0.03)), (0.4, (0.0, 0.0, -0.03)), (0.6, (0, 0, 0))]
        base = scene.select("base", b, gel.select.box(min=(-1, -1, -1), max=(-0.15, 1, 1)))
        scene.prescribe(b, "base", keys, interpolation=interpolation)
        rec = run(scene, 1.0, fps=60)
        times = np.array([k[0] for k in keys])
        dz = np.array([k[1][2] for k in keys])
        for k, t in enumerate(rec.times):
            if interpolation == "linear":
                expected = np.interp(t, times, dz)
                np.testing.assert_allclose(rec.positions[k, base, 2], b.mesh.vertices[base, 2] + expected, atol=1e-15)
            np.testing.assert_array_equal(rec.positions[k, base, :2], b.mesh.vertices[base, :2])
        assert len(rec.reaction_vertices) == len(base)
        e = rec.energy
        assert abs(e.prescribed_work[-1]) > 1e-3
        assert e.relative_drift < AUDIT_PER_RTOL * 1e-6, interpolation


def test_rigid_prescribed_motion_turns_the_vertices_about_the_pivot() -> None:
    scene = gel.Scene(gravity=(0, 0, 0))
    b = bar(scene, "paddle")
    scene.prescribe(
        b,
        gel.select.box(min=(-1, -1, -1), max=(-0.15, 1, 1)),
        rotation=((-0.15, 0, 0), (0, 0, 1), [(0.0, 0.0), (0.5, 90.0)]),
    )
    rec = run(scene, 0.5, fps=10)
    idx = np.asarray(scene.vertices(b, gel.select.box(min=(-1, -1, -1), max=(-0.15, 1, 1))))
    r0 = b.mesh.vertices[idx] - (-0.15, 0, 0)
    rotated = np.stack([-r0[:, 1], r0[:, 0], r0[:, 2]], axis=1) + np.array([-0.15, 0.0, 0.0])
    np.testing.assert_allclose(rec.positions[-1, idx], rotated, atol=1e-14)


def test_linear_drag_gives_the_analytic_terminal_velocity() -> None:
    c = 4.0
    scene = gel.Scene()
    bar(scene, "box", viscosity=1.0)
    scene.add_drag(linear=c)
    # After 12 time constants 1/c, e^(−12) < 1e-5 of the approach is left.
    rec = run(scene, 3.0, fps=10, rtol=1e-8, atol=1e-10)
    model = scene.build()
    mean = model.linear_momentum(rec.velocities[-1]) / model.lumped_mass().sum()
    np.testing.assert_allclose(mean, [0, 0, -G / c], atol=2e-5 * G / c)
    assert rec.energy.drag_dissipated[-1] > 0 and rec.energy.relative_drift < 1e-6


def test_distance_constraint_holds_its_length_while_the_body_tumbles() -> None:
    scene = gel.Scene(gravity=(0, 0, 0))
    b = scene.add_body(
        gel.mesh.box(size=(0.3, 0.1, 0.1), cells=(3, 1, 1)),
        gel.Material(young=2e4, poisson=0.3),
        name="tumbler",
        angular_velocity=(3.0, 5.0, -2.0),
    )
    a, z = gel.select.nearest((-0.15, -0.05, -0.05)), gel.select.nearest((0.15, 0.05, 0.05))
    scene.distance(b, a, b, z, name="rod")
    rec = run(scene, 2.0)
    ia, iz = scene.vertices(b, a)[0], scene.vertices(b, z)[0]
    length = np.linalg.norm(rec.positions[:, ia] - rec.positions[:, iz], axis=1)
    bound = DRIFT_PER_RTOL * 1e-6 * length[0]
    assert np.abs(length - length[0]).max() < bound
    assert rec.constraint_drift.max() < bound
    # It tumbles: the rod turns well away from where it started.
    d0, d1 = rec.positions[0, iz] - rec.positions[0, ia], rec.positions[-1, iz] - rec.positions[-1, ia]
    assert np.dot(d0, d1) / np.dot(d0, d0) < 0.9


def test_attach_and_slide_hold() -> None:
    scene = gel.Scene()
    host = bar(scene, "host")
    guest = scene.add_body(
        gel.mesh.single_tet(edge=0.05), gel.Material(young=1e5, poisson=0.3), name="guest", position=(0.0, 0.0, 0.05)
    )
    scene.pin(host, gel.select.plane_side((-0.15, 0, 0), (-1, 0, 0)))
    # The guest's vertex 0 sits on the host's top face; hold it there, inside the tet it touches.
    p = guest.mesh.vertices[0]
    tet = next(
        k for k, t in enumerate(host.mesh.tets) if np.min(np.linalg.norm(host.mesh.vertices[t] - p, axis=1)) < 0.2
    )
    corners = host.mesh.vertices[host.mesh.tets[tet]]
    w = np.linalg.solve(np.vstack([corners.T, np.ones(4)]), np.append(p, 1.0))
    if np.all(w >= -1e-12):
        scene.attach(guest, 0, host, tet)
    else:
        scene.attach(guest, 0, host, tet, barycentric=w)
    scene.slide(host, gel.select.nearest((0.15, 0.05, 0.05)), line=((0.15, 0.05, 0.05), (1, 0, 0)))
    rec = run(scene, 0.5)
    assert rec.constraint_drift.max() < DRIFT_PER_RTOL * 1e-6 * 0.3
    assert rec.energy.relative_drift < AUDIT_PER_RTOL * 1e-6


def test_point_forces_impulses_springs_and_callbacks_do_work_the_audit_counts() -> None:
    scene = gel.Scene(gravity=(0, 0, 0))
    b = bar(scene, "box", viscosity=2.0)
    scene.add_force(b, [0, 1], force=(0.0, 0.5, 0.0))
    scene.add_force(b, [2], keyframes=[(0.0, (0, 0, 0)), (0.3, (0, 0, 1.0))], interpolation="smooth")
    scene.add_force(b, [3], force=(0.02, 0.0, 0.0), impulse_at=0.1)
    scene.add_spring(
        b,
        5,
        anchor_keyframes=[(0.0, b.mesh.vertices[5]), (0.5, b.mesh.vertices[5] + (0, 0, 0.1))],
        stiffness=50.0,
        damping=0.5,
    )
    scene.add_force_callback(lambda t, x, v: np.tile([0.0, 0.0, -0.1 * t], (x.shape[0], 1)))
    rec = run(scene, 0.5)
    e = rec.energy
    assert e.external_work[-1] > 0 and e.relative_drift < AUDIT_PER_RTOL * 1e-6
    assert rec.stats["events"] == 1


def test_a_callback_force_matches_the_same_built_in_force() -> None:
    def scene_with(callback: bool) -> gel.Scene:
        s = gel.Scene(gravity=(0, 0, 0))
        b = bar(s, "box")
        if callback:
            f = np.zeros((b.mesh.vertex_count, 3))
            f[4] = (0.0, 0.2, 0.0)
            s.add_force_callback(lambda t, x, v: f)
        else:
            s.add_force(b, [4], force=(0.0, 0.2, 0.0))
        return s

    a, b = run(scene_with(True), 0.3), run(scene_with(False), 0.3)
    np.testing.assert_array_equal(a.positions, b.positions)


def test_an_exception_in_a_callback_stops_the_run_and_is_raised() -> None:
    scene = gel.Scene()
    bar(scene, "box")

    def broken(t: float, x: np.ndarray, v: np.ndarray) -> np.ndarray:
        if t > 0.05:
            raise RuntimeError("sensor offline")
        return np.zeros_like(x)

    scene.add_force_callback(broken)
    with pytest.raises(gel.GelatinaError, match="sensor offline") as info:
        run(scene, 0.2)
    assert isinstance(info.value.__cause__, RuntimeError)
    scene.force_callbacks[0] = lambda t, x, v: np.zeros((2, 3))
    with pytest.raises(gel.GelatinaError, match=r"shape \(2, 3\); expected \(16, 3\)"):
        run(scene, 0.2)


def test_selections_by_indices_box_plane_nearest_and_name() -> None:
    scene = gel.Scene()
    b = bar(scene, "bar")
    x = b.mesh.vertices
    np.testing.assert_array_equal(scene.vertices(b, [3, 1, 1]), [1, 3])
    left = scene.vertices(b, gel.select.box(min=(-1, -1, -1), max=(-0.15, 1, 1)))
    assert len(left) == 4 and np.all(np.isclose(x[left, 0], -0.15))
    np.testing.assert_array_equal(scene.vertices(b, gel.select.plane_side((-0.15, 0, 0), (-1, 0, 0))), left)
    assert scene.vertices(b, gel.select.nearest(x[7] + 1e-3)).tolist() == [7]
    scene.select("left", b, gel.select.box(min=(-1, -1, -1), max=(-0.15, 1, 1)))
    np.testing.assert_array_equal(scene.vertices("bar", "left"), left)


def test_bad_input_is_rejected_with_a_message_naming_the_item() -> None:
    scene = gel.Scene()
    a = bar(scene, "a")
    bar(scene, "b", x=0.3)
    cases = [
        (lambda: scene.pin(a, gel.select.box(min=(5, 5, 5), max=(6, 6, 6))), r"matches no vertex of body 'a'"),
        (lambda: scene.joint("a", 0, "missing"), r"no body named 'missing'"),
        (lambda: scene.joint("a", 999, "b"), r"vertex 999 does not exist"),
        (lambda: scene.joint("a", 0, "b"), r"body 'b' has no vertex at"),
        (lambda: scene.slide("a", "nothing", plane=((0, 0, 0), (0, 0, 1))), r"no selection named 'nothing'"),
        (lambda: scene.add_drag(linear=float("nan")), r"linear drag = nan is invalid"),
        (lambda: scene.add_spring(a, 0, anchor=(0, 0, 0), stiffness=float("inf")), r"spring 0: stiffness"),
        (
            lambda: scene.add_force(a, [0], keyframes=[(0.0, (0, 0, 0)), (0.0, (1, 0, 0))]),
            r"force 0: .*increase strictly",
        ),
        (lambda: scene.add_force(a, [0], force=(float("nan"), 0, 0)), r"force 0: force must be three finite numbers"),
        (
            lambda: scene.prescribe(a, [0], [(0.0, (0, 0, float("inf")))]),
            r"prescription 0: keyframes: keyframe 0 value",
        ),
        (lambda: scene.distance(a, 0, a, 0), r"distance"),
    ]
    for call, message in cases:
        with pytest.raises(gel.GelatinaError, match=message):
            call()
            scene.build()


@pytest.mark.parametrize(
    ("setup", "message"),
    [
        (
            lambda s, a, b: (s.pin(a, [0]), s.prescribe(a, [0], [(0.0, (0, 0, 0))])),
            r"vertex 0 of body 'a' is both pinned and prescribed",
        ),
        (
            lambda s, a, b: [
                s.slide(a, [1], plane=(a.mesh.vertices[1], (0, 0, 1)), name=n) for n in ("first", "second")
            ],
            r"constraint 'second/v1' is redundant",
        ),
        (
            lambda s, a, b: (s.pin(a, [0]), s.pin(b, [0]), s.joint(a, 0, b, 0)),
            r"involves only pinned or prescribed vertices",
        ),
        (lambda s, a, b: s.slide(a, [1], plane=((0, 0, 5), (0, 0, 1))), r"does not hold at the start"),
    ],
    ids=["pinned-and-prescribed", "redundant", "only-pinned", "not-holding"],
)
def test_conflicting_constraints_are_rejected_when_the_scene_is_built(setup, message) -> None:  # type: ignore[no-untyped-def]
    scene = gel.Scene()
    a = bar(scene, "a")
    b = bar(scene, "b", x=0.0)
    setup(scene, a, b)
    with pytest.raises(gel.GelatinaError, match=message):
        scene.build()


def test_recording_file_keeps_constraint_forces_drift_and_reactions(tmp_path: Path) -> None:
    scene = gel.Scene.from_toml(EXAMPLES / "shake.toml")
    rec = run(scene, 0.3, output=tmp_path / "shake.h5")
    back = gel.load(tmp_path / "shake.h5")
    assert back.attrs["format_version"] == gel.recording.FORMAT_VERSION
    np.testing.assert_array_equal(back.reactions, rec.reactions)
    assert back.reactions.shape == (10, 25, 3) and back.reaction_vertices.shape == (25,)
    np.testing.assert_array_equal(back.energy.prescribed_work, rec.energy.prescribed_work)


def test_wind_example_bows_the_flag_downwind(tmp_path: Path) -> None:
    scene = gel.Scene.from_toml(EXAMPLES / "wind.toml")
    rec = run(scene, 1.0, fps=30, rtol=1e-5)
    y = rec.positions[:, :, 1]
    assert y[-1].max() > 0.15  # the free edge is blown out of the pole's plane
    assert rec.energy.drag_dissipated.min() < 0  # the wind does work
    assert rec.energy.relative_drift < AUDIT_PER_RTOL * 1e-5


def test_scene_file_tables_and_errors(tmp_path: Path) -> None:
    text = (EXAMPLES / "chain.toml").read_text()
    path = tmp_path / "chain.toml"
    path.write_text(text.replace('body_b = "link2"', 'body_b = "link9"', 1))
    with pytest.raises(gel.SceneError, match=r"chain.toml:\d+: joints\[2\]: .*no body named 'link9'"):
        gel.Scene.from_toml(path)
    path.write_text(text + '\n[[springs]]\nbody = "link2"\nvertex = { near = [1.2, 0, 0] }\nstiffnes = 3\n')
    with pytest.raises(gel.SceneError, match=r"springs\[0\]\.stiffnes: unknown key"):
        gel.Scene.from_toml(path)
    extra = """
[drag]
linear = 0.1
wind = [1.0, 0.0, 0.0]

[[forces]]
body = "link2"
vertices = { plane_side = { point = [1.2, 0, 0], normal = [1, 0, 0] } }
keyframes = [[0.0, [0.0, 0.0, 0.0]], [1.0, [0.0, 1.0, 0.0]]]

[[springs]]
body = "link1"
vertex = 3
anchor_keyframes = [[0.0, [0.6, 0.0, 0.0]], [1.0, [0.6, 0.5, 0.0]]]
stiffness = 10.0

[[distances]]
body_a = "link0"
vertex_a = 0
body_b = "link2"
vertex_b = 0

[constraints]
stabilization_frequency = 30.0
"""
    path.write_text(text + extra)
    scene = gel.Scene.from_toml(path)
    assert scene.drag == gel.specs.DragSpec(0.1, 0.0, 0.0, (1.0, 0.0, 0.0))
    assert scene.stabilization == gel.specs.StabilizationSpec(30.0, 1.0)
    assert len(scene.point_forces) == 1 and len(scene.springs) == 1 and len(scene.constraints) == 5
    rec = run(scene, 0.1)
    assert rec.energy.external_work[-1] != 0
