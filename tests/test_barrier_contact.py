"""Barrier contact under the implicit integrators (docs/physics.md §9.4): every contact example
runs with an implicit integrator chosen in its scene file, and at every frame no two colliding
surface triangles intersect (exact test), no tet is inverted and no vertex is behind a plane;
the barrier's forces are the recording's contact forces."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

import gelatina as gel
from conftest import EXAMPLES, surface_groups

G = 9.81

#: The examples with colliders or several colliding bodies, and the self-colliding torus.
CONTACT_EXAMPLES = (
    "drop.toml",
    "incline.toml",
    "stack.toml",
    "torus_floor.toml",
    "torus.toml",
    "shake.toml",
    "wind.toml",
)


def with_integrator(name: str, integrator: str, tmp_path: Path) -> gel.Scene:
    """The example with `integrator` set in its [simulation] table: the scene-file switch."""
    text = (EXAMPLES / name).read_text()
    text = re.sub(r'(?m)^integrator = ".*"\n', "", text)
    text = text.replace("[simulation]\n", f'[simulation]\nintegrator = "{integrator}"\n', 1)
    path = tmp_path / name
    path.write_text(text)
    return gel.Scene.from_toml(path)


@pytest.mark.parametrize("name", CONTACT_EXAMPLES)
def test_every_contact_example_runs_implicitly_without_intersections(name: str, tmp_path: Path) -> None:
    scene = with_integrator(name, "implicit-euler", tmp_path)
    assert scene.settings.integrator == "implicit-euler"
    rec = scene.simulate(settings=scene.settings.in_memory())
    assert rec.complete
    groups = surface_groups(rec)
    for frame in range(rec.frame_count):
        hits = gel.collision.intersecting_triangles(rec.positions[frame], rec.surface_faces, groups)
        assert len(hits) == 0, f"{name} frame {frame}: triangles {hits[:3].tolist()} intersect"
    assert rec.stats["max_inverted_tets"] == 0
    for plane in scene.planes:
        gaps = (rec.positions - np.asarray(plane.point)) @ np.asarray(plane.normal)
        assert gaps.min() > 0.0, f"{name}: a vertex {gaps.min()} m behind a plane"


def test_the_stack_rests_on_the_barrier_and_its_forces_carry_the_weight(tmp_path: Path) -> None:
    scene = with_integrator("stack.toml", "implicit-euler", tmp_path)
    rec = scene.simulate(settings=scene.settings.in_memory(), store_velocities=True)
    # At rest: every cube's bottom a cube's height (less the squeeze) above the one below, and
    # d̂ above it (the barrier's band: 1e-3 of the scene's size, 0.6 mm here).
    d_hat = gel._core.BARRIER_DEFAULTS["distance_relative"] * np.linalg.norm(np.ptp(rec.positions[0], axis=0))
    for level, body in enumerate(rec.bodies):
        bottom = rec.body_positions(body.name)[-1, :, 2].min()
        assert abs(bottom - 0.1 * level) < (level + 1) * d_hat + 1e-3, f"{body.name}: {bottom}"
    assert rec.velocities is not None and np.linalg.norm(rec.velocities[-1], axis=1).max() < 1e-2
    _, forces = rec.contact_forces(rec.frame_count - 1)
    # The barrier's forces between cubes cancel in pairs: what is left is the floor's, the weight.
    weight = 5 * 0.1**3 * 1000 * G
    assert abs(forces.sum(axis=0)[2] - weight) < 0.02 * weight, forces.sum(axis=0)


def test_a_tr_bdf2_drop_lands_and_the_contact_counters_are_reported(tmp_path: Path) -> None:
    scene = with_integrator("drop.toml", "tr-bdf2", tmp_path)
    rec = scene.simulate(0.5, settings=scene.settings.in_memory(), rtol=1e-3, atol=1e-6)
    assert rec.complete and rec.positions[:, :, 2].min() > 0.0
    c = rec.stats["barrier_contact"]
    # The two cubes' surfaces (self-contact) are searched and their pairs assembled; the floor's
    # barrier is per vertex. Friction was re-lagged where the landings changed the normal forces.
    assert c["contact_searches"] > 0 and c["pair_hessians"] >= 0 and c["friction_passes"] > 0
    assert 0.0 <= c["friction_residual"] <= 1.0
    # The audit: the landings' losses are the contacts' (friction and damping, 9.9 J) and the
    # viscosity's (12.7 J); TR-BDF2 itself damps next to nothing (measured 0.055 J), and what the
    # barrier stores is its own line, back to about nothing once the cubes bounce clear.
    e = rec.energy
    taken = e.dissipated[-1] + e.contact_dissipated[-1]
    assert e.contact_dissipated[-1] > 1.0 and abs(e.numerical_dissipated[-1]) < 0.01 * taken
    assert np.all(e.barrier_energy > -1e-12 * taken)


def test_three_cubes_of_135_tets_stack_rest_and_their_contact_work_stays_flat() -> None:
    from gelatina.bench_contact import cube_stack_scene

    scene = cube_stack_scene()
    rec = scene.simulate(integrator="implicit-euler", settings=scene.settings.in_memory(), store_velocities=True)
    groups = surface_groups(rec)
    for frame in range(rec.frame_count):
        hits = gel.collision.intersecting_triangles(rec.positions[frame], rec.surface_faces, groups)
        assert len(hits) == 0, f"frame {frame}: triangles {hits[:3].tolist()} intersect"
    # Landed within the first second; over the last one nothing moves faster than 1 mm/s and the
    # contacts take no more energy (their friction and damping act on motion only).
    last = rec.times >= 1.0
    assert rec.velocities is not None and np.linalg.norm(rec.velocities[last], axis=2).max() < 1e-3
    e = rec.energy
    taken = e.dissipated[-1] + e.contact_dissipated[-1]
    assert np.ptp(e.contact_dissipated[last]) < 1e-3 * taken, np.ptp(e.contact_dissipated[last])


def test_auto_runs_the_barrier_where_bodies_touch_others_and_says_why_when_it_cannot() -> None:
    rubber = gel.Material(young=1e5, poisson=0.3, density=1000.0)
    cube = gel.mesh.box(size=(0.1, 0.1, 0.1))
    # Two cubes thrown at each other in free space (aligned faces, parallel edges): the barrier.
    scene = gel.Scene(gravity=(0, 0, 0))
    scene.add_body(cube, rubber, name="still")
    scene.add_body(cube, rubber, name="thrown", position=(0.15, 0, 0), velocity=(-1.0, 0, 0))
    assert scene.settings.integrator == "auto"
    rec = scene.simulate(0.12, 100, settings=scene.settings.in_memory())
    assert rec.attrs["integrator"] == "implicit-euler"
    groups = surface_groups(rec)
    assert all(
        len(gel.collision.intersecting_triangles(rec.positions[f], rec.surface_faces, groups)) == 0
        for f in range(rec.frame_count)
    )
    # Momentum went across: the still cube moves off in -x.
    assert rec.body_positions("still")[-1, :, 0].mean() < -1e-3
    # One body touching only itself: the paper's method.
    alone = gel.Scene(gravity=(0, 0, -9.81))
    alone.add_body(cube, rubber, name="cube")
    assert alone.simulate(0.05, 20, settings=alone.settings.in_memory()).attrs["integrator"] == "rkf45"
    # Resting exactly on the floor the barrier cannot start: the explicit method, with the reason.
    resting = gel.Scene(gravity=(0, 0, -9.81))
    resting.add_body(cube, rubber, name="cube")
    resting.add_plane(point=(0, 0, -0.05))
    with pytest.warns(
        UserWarning, match=r"body 'cube' vertex \d+ is 0\.000e0 m from plane 0.*running the explicit rkf45"
    ):
        rec = resting.simulate(0.05, 20, settings=resting.settings.in_memory())
    assert rec.attrs["integrator"] == "rkf45"
