"""Contact with static planes through the Python API, scene files and recordings: a dropped cube
lands and rests with the floor carrying its weight, friction on an incline (the example), the
paper's torus on the floor, contact output in the recording, and bad input."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

import gelatina as gel
from conftest import EXAMPLES, surface_groups

G = 9.81
#: Penetration allowed at any frame [m]: vertices meet the floor at their impact time, and the
#: dense output of a step between contact events can dip below it by a few micrometres.
PENETRATION = 1e-4


def cube_on_floor(restitution: float, **body: object) -> gel.Scene:
    scene = gel.Scene()
    material = gel.Material(young=1e6, poisson=0.3, shear_viscosity=200.0)
    scene.add_body(
        gel.mesh.box(size=(0.2, 0.2, 0.2), cells=(2, 2, 2)), material, name="cube", position=(0, 0, 0.4), **body
    )  # type: ignore[arg-type]
    scene.add_plane((0, 0, 0), (0, 0, 1), friction=0.5, restitution=restitution)
    return scene


def test_a_dropped_cube_lands_rests_and_the_floor_carries_its_weight(tmp_path: Path) -> None:
    # The explicit impulses (the run's recorded impulses are theirs).
    rec = cube_on_floor(0.0).simulate(2.0, 30, integrator="rkf45", output=tmp_path / "drop.h5")
    assert rec.positions[..., 2].min() > -PENETRATION
    assert np.abs(rec.velocities[-1]).max() < 1e-2
    vertices, forces = rec.contact_forces(rec.frame_count - 1)
    weight = 0.2**3 * 1000 * G
    assert len(vertices) >= 4
    total = forces.sum(axis=0)
    assert abs(total[2] - weight) < 1e-3 * weight
    # Tangentially the floor's friction still holds the last micro-slips of the settling body
    # (its vertices move below 1 cm/s): a small force, well inside the friction cone μ·W.
    assert np.hypot(total[0], total[1]) < 0.01 * weight
    # The impact's impulses are recorded with the first frame after it (the fall takes
    # sqrt(2 h / g) = 0.247 s), pushing up, and the energy they took.
    impulses = [rec.contact_impulses(k) for k in range(rec.frame_count)]
    landing = next(k for k, (v, _) in enumerate(impulses) if len(v))
    assert rec.times[landing - 1] < np.sqrt(2 * 0.3 / G) <= rec.times[landing]
    assert impulses[landing][1][:, 2].min() >= 0
    e = rec.energy
    assert e.contact_dissipated[-1] > 0 and e.relative_drift < 1e-4
    back = gel.load(tmp_path / "drop.h5")
    np.testing.assert_array_equal(back.contact_forces(rec.frame_count - 1)[1], forces)
    np.testing.assert_array_equal(back.contact_impulses(landing)[1], impulses[landing][1])


def test_drop_example_a_stiff_cube_with_rigid_impacts_bounces_to_e_squared_and_rubber_higher() -> None:
    scene = gel.Scene.from_toml(EXAMPLES / "drop.toml")
    # Sampled at 2 ms: the apex is off by at most ½ g (1 ms)² = 5e-6 m; the impact happens at a
    # gap of at most the touching distance (about 4e-5 m here, 1e-4 of the drop).
    rec = scene.simulate(0.6, 500, settings=scene.settings.in_memory())
    drop, e = 0.3, 0.5
    ratios = {}
    for name in ("stiff", "rubber"):
        z = rec.body_positions(name)[..., 2].mean(axis=1)
        impact = int(np.argmax(np.diff(z) > 0))
        # The centre falls from 0.4 m to 0.1 m, then rises to its apex.
        ratios[name] = (z[impact:].max() - 0.1) / drop
    assert abs(ratios["stiff"] - e**2) < 1e-3, ratios
    # The soft cube's stopped bottom is run into by the rest, which springs back: higher.
    assert ratios["rubber"] > e**2 + 0.05, ratios
    whole = scene.simulate(2.0, 20, settings=scene.settings.in_memory())
    assert np.abs(whole.velocities[-1]).max() < 1e-2
    assert whole.energy.contact_dissipated[-1] > 0


def test_impact_kind_is_checked() -> None:
    scene = gel.Scene()
    with pytest.raises(gel.GelatinaError, match="body 'c': impact = 'hard' is invalid: use one of 'vertex', 'rigid'"):
        scene.add_body(gel.mesh.box(), gel.Material(young=1e5, poisson=0.3), name="c", impact="hard")
    body = scene.add_body(gel.mesh.box(), gel.Material(young=1e5, poisson=0.3), name="c", impact="rigid")
    scene.pin(body, [0])
    with pytest.raises(gel.GelatinaError, match="body 'c': rigid impacts need a free body, but its vertex 0 is pinned"):
        scene.build()


def test_a_body_that_does_not_collide_falls_through() -> None:
    rec = cube_on_floor(0.0, collide=False).simulate(0.5, 10)
    assert rec.positions[-1, :, 2].max() < 0


@pytest.mark.parametrize("integrator", ["rkf45", "implicit-euler", "tr-bdf2"])
def test_incline_example_sticks_below_tan_theta_and_slides_with_the_analytic_acceleration_above(
    integrator: str,
) -> None:
    # The blocks start 0.5 mm above the incline and land within 10 ms; from 0.1 s on, the sticky
    # one holds and the slippery one slides with a = g (sin θ − μ cos θ), fitted over 0.2–1 s.
    scene = gel.Scene.from_toml(EXAMPLES / "incline.toml")
    rtol = {"tr-bdf2": 1e-4}.get(integrator)
    rec = scene.simulate(1.0, 30, integrator=integrator, rtol=rtol, settings=scene.settings.in_memory())
    theta = np.arctan(0.6)
    down = np.array([np.cos(theta), 0.0, -np.sin(theta)])
    along = {n: rec.body_positions(n).mean(axis=1) @ down for n in ("sticky", "slippery")}
    late = rec.times >= 0.2
    acceleration = 2 * np.polyfit(rec.times[late], along["slippery"][late], 2)[0]
    expected = G * (np.sin(theta) - 0.4 * np.cos(theta))
    assert abs(acceleration - expected) < 0.02 * expected, f"{acceleration} vs {expected}"
    held = along["sticky"][-1] - along["sticky"][3]
    if integrator == "rkf45":
        # Sticking: only the block's elastic sag, about ρ g L² / E = 1e-4 m.
        assert abs(held) < 5e-4
    else:
        # IPC's smoothed friction lets a held contact creep at the slip speed where f₁(y) = tan θ / μ:
        # y = ε_v (1 − √(1 − 0.75)) = ε_v / 2, 0.45 mm over 0.9 s (ε_v = 1 mm/s); the slippery
        # block slid 0.8 m meanwhile.
        creep = 0.5 * gel._core.BARRIER_DEFAULTS["friction_slip_speed"] * 0.9
        assert abs(held - creep) < 0.2 * creep, f"the sticky block moved {held} m"


def test_the_paper_torus_lands_on_the_floor_bounces_and_settles(tmp_path: Path) -> None:
    scene = gel.Scene.from_toml(EXAMPLES / "torus_floor.toml")
    rec = scene.simulate(3.0, 30, output=tmp_path / "torus.h5")
    z = rec.positions[..., 2]
    centre = rec.positions.mean(axis=1)[:, 2]
    assert z.min() > -PENETRATION
    landed = int(np.argmax(z.min(axis=1) < 1e-3))
    assert landed > 0
    # It bounces: after landing the centre rises again…
    assert centre[landed:].min() < centre[landed:][np.argmin(centre[landed:]) :].max() - 0.02
    # …and settles: in the last second its centre stays within 1 cm.
    assert np.ptp(centre[-30:]) < 0.01
    assert rec.energy.relative_drift < 1e-4


def test_bad_contact_input_is_rejected() -> None:
    scene = gel.Scene()
    scene.add_body(gel.mesh.box(size=(0.2, 0.2, 0.2)), gel.Material(young=1e5, poisson=0.3), name="cube")
    scene.add_plane((0, 0, 0), (0, 0, 1))
    with pytest.raises(
        gel.GelatinaError, match=r"body 'cube' starts intersecting plane 0: its vertex \d+ is 1.000e-1 m inside"
    ):
        scene.build()
    with pytest.raises(gel.GelatinaError, match="restitution"):
        scene.add_plane((0, 0, 0), (0, 0, 1), restitution=1.5)
    with pytest.raises(gel.GelatinaError, match="normal must be a non-zero vector"):
        scene.add_plane((0, 0, 0), (0, 0, 0))
    with pytest.raises(gel.GelatinaError, match="friction"):
        scene.add_body(gel.mesh.box(), gel.Material(young=1e5, poisson=0.3), friction=-1.0)


def test_a_triangle_mesh_obstacle_from_a_file_holds_a_cube_like_the_floor(tmp_path: Path) -> None:
    obj = tmp_path / "floor.obj"
    obj.write_text("v -1 -1 0\nv 1 -1 0\nv 1 1 0\nv -1 1 0\nf 1 2 3\nf 1 3 4\n")
    scene = gel.Scene()
    material = gel.Material(young=1e6, poisson=0.3, shear_viscosity=500.0)
    scene.add_body(gel.mesh.box(size=(0.2, 0.2, 0.2), cells=(2, 2, 2)), material, name="cube", position=(0, 0, 0.4))
    scene.add_obstacle(obj, friction=0.5)
    rec = scene.simulate(2.0, 30)
    assert rec.positions[..., 2].min() > -PENETRATION
    _, forces = rec.contact_forces(rec.frame_count - 1)
    assert abs(forces.sum(axis=0)[2] - 0.2**3 * 1000 * G) < 1e-3 * 0.2**3 * 1000 * G


def test_a_block_slides_down_a_mesh_ramp_with_the_analytic_acceleration() -> None:
    theta, mu, t = np.arctan(0.6), 0.4, 0.5
    s, c = np.sin(theta), np.cos(theta)
    r = np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])  # about y: the ramp's normal is r·z
    ramp = np.array([[-2, -1, 0], [2, -1, 0], [2, 1, 0], [-2, 1, 0]], float) @ r.T
    scene = gel.Scene()
    material = gel.Material(young=1e6, poisson=0.3, shear_viscosity=200.0)
    mesh = gel.mesh.box(size=(0.1, 0.1, 0.1), cells=(2, 2, 2))
    scene.add_body(mesh, material, name="block", rotation=r, position=r @ (0, 0, 0.05))
    scene.add_obstacle((ramp, [[0, 1, 2], [0, 2, 3]]), friction=mu)
    rec = scene.simulate(t, 30, integrator="rkf45")  # it starts on the ramp: the explicit impulses
    down = np.array([c, 0.0, -s])
    centre = rec.positions.mean(axis=1)
    expected = 0.5 * G * (s - mu * c) * t**2
    assert abs((centre[-1] - centre[0]) @ down - expected) < 0.02 * expected


def test_bad_obstacles_are_reported(tmp_path: Path) -> None:
    scene = gel.Scene()
    with pytest.raises(gel.GelatinaError, match="obstacle 0: no such file"):
        scene.add_obstacle(tmp_path / "missing.obj")
    with pytest.raises(gel.GelatinaError, match=r"obstacle 0: needs vertices \(n, 3\)"):
        scene.add_obstacle((np.zeros((3, 2)), [[0, 1, 2]]))
    scene.add_body(gel.mesh.box(), gel.Material(young=1e5, poisson=0.3), position=(0, 0, 2))
    scene.add_obstacle((np.zeros((3, 3)), [[0, 1, 5]]))
    with pytest.raises(gel.GelatinaError, match="obstacle 0: face 0 refers to a vertex beyond its 3 vertices"):
        scene.build()


def test_scene_files_take_planes_and_obstacles(tmp_path: Path) -> None:
    (tmp_path / "floor.obj").write_text("v -1 -1 0\nv 1 -1 0\nv 1 1 0\nv -1 1 0\nf 1 2 3\nf 1 3 4\n")
    text = (
        (EXAMPLES / "drop.toml")
        .read_text()
        .replace("[[planes]]", '[[obstacles]]\nfile = "floor.obj"\nfriction = 0.5\n\n[[planes]]')
    )
    path = tmp_path / "scene.toml"
    path.write_text(text.replace("normal = [0.0, 0.0, 1.0]", "normal = [0.0, 0.0, 1.0]\nbounce = 1"))
    with pytest.raises(gel.SceneError, match=r"scene.toml:\d+: planes\[0\]\.bounce: unknown key"):
        gel.Scene.from_toml(path)
    path.write_text(text)
    scene = gel.Scene.from_toml(path)
    assert (
        len(scene.obstacles) == 1
        and len(scene.planes) == 1
        and scene.planes[0].material == gel.specs.ColliderMaterial(0.5, 0.5, 0.5)
    )


def test_a_body_starting_inside_an_obstacle_is_reported() -> None:
    scene = gel.Scene()
    floor = (np.array([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]], float), [[0, 1, 2], [0, 2, 3]])
    scene.add_body(
        gel.mesh.box(size=(0.2, 0.2, 0.2)), gel.Material(young=1e5, poisson=0.3), name="cube", position=(0, 0, 0.095)
    )
    scene.add_obstacle(floor)
    with pytest.raises(
        gel.GelatinaError, match=r"body 'cube' starts intersecting obstacle 0: its vertex \d+ is 5.000e-3 m behind face"
    ):
        scene.build()


def test_the_stack_example_never_interpenetrates_and_settles(example_run: Callable[[str], gel.Recording]) -> None:
    # The same run as the example's own test (test_examples.py), made once.
    rec = example_run("stack.toml")
    assert rec.complete and rec.frame_count == 91
    groups = surface_groups(rec)
    for frame in range(rec.frame_count):
        hits = gel.collision.intersecting_triangles(rec.positions[frame], rec.surface_faces, groups)
        assert len(hits) == 0, f"frame {frame}: triangles {hits[:3].tolist()} intersect"
    # After a second every cube rests a cube's height (L = 0.1 m) above the one below, less the
    # squeeze of the cubes under it: cube j carries about (4.5 − j) cube weights, shortening by
    # (4.5 − j) ρ g L² / E (E = 1e6 Pa, ρ = 1000 kg/m³); allowed: twice that, plus 0.2 mm.
    length, cubes = 0.1, len(rec.bodies)
    for level, body in enumerate(rec.bodies):
        sag = sum((cubes - j - 0.5) * 1000 * G * length**2 / 1e6 for j in range(level))
        bottom = rec.body_positions(body.name)[30:, :, 2].min(axis=1)
        assert np.all(np.abs(bottom - length * level) < 2 * sag + 2e-4), f"{body.name}: {bottom.min()}..{bottom.max()}"
    # Settled: over the last second the kinetic energy stays below 1e-3 of what viscosity and
    # the contacts took from the falls (what is left is a slow sway of the stack, fastest at the
    # top, under 2 cm/s; the landings were at about 1 m/s).
    e = rec.energy
    taken = e.dissipated[-1] + e.contact_dissipated[-1]
    assert e.kinetic[-30:].max() < 1e-3 * taken, f"kinetic {e.kinetic[-30:].max()} J of {taken} J taken"
    assert np.linalg.norm(rec.velocities[-30:], axis=2).max() < 2e-2, "the stack is still moving"
    _, forces = rec.contact_forces(rec.frame_count - 1)
    # Contacts between the cubes act in equal and opposite pairs: the net contact force is the
    # floor's, the weight of the stack.
    weight = 5 * 0.1**3 * 1000 * G
    assert abs(forces.sum(axis=0)[2] - weight) < 0.05 * weight


def test_cubes_stacked_face_on_face_with_aligned_edges_never_interpenetrate(tmp_path: Path) -> None:
    # The stack example unturned: every face rests on the face below with edges and corners on
    # each other's, the most redundant set of contacts two faces make (a resting solve that fell
    # short on them let the cubes sink into each other).
    text = (EXAMPLES / "stack.toml").read_text()
    for angle in ("28.6", "57.2", "85.8", "114.4"):
        text = text.replace(f"rotation = [0.0, 0.0, {angle}]", "rotation = [0.0, 0.0, 0.0]")
    path = tmp_path / "aligned.toml"
    path.write_text(text)
    rec = gel.Scene.from_toml(path).simulate(2.0, 30, rtol=1e-4)
    groups = surface_groups(rec)
    for frame in range(rec.frame_count):
        hits = gel.collision.intersecting_triangles(rec.positions[frame], rec.surface_faces, groups)
        assert len(hits) == 0, f"frame {frame}: triangles {hits[:3].tolist()} intersect"
    # Resting: the top cube's bottom a little under four cube heights up (the squeeze of the
    # cubes under it, as in the example's test), and the contacts take energy, never give it:
    # their work over the last second is nil.
    bottom = rec.body_positions("cube 4")[-1, :, 2].min()
    assert 0.4 - 2e-3 < bottom < 0.4 + 2e-4, bottom
    taken = rec.energy.contact_dissipated
    last_second = taken[-1] - taken[-30]
    assert abs(last_second) < 1e-4 * taken[-1], f"contact work over the last second {last_second} J"


def test_bodies_starting_intersecting_are_reported_and_filters_switch_collisions_off(tmp_path: Path) -> None:
    material = gel.Material(young=1e6, poisson=0.3)
    scene = gel.Scene()
    scene.add_body(gel.mesh.box(size=(0.2, 0.2, 0.2)), material, name="a")
    scene.add_body(gel.mesh.box(size=(0.2, 0.2, 0.2)), material, name="b", position=(0.1, 0.05, 0.0))
    with pytest.raises(gel.GelatinaError, match=r"bodies 'a' and 'b' start intersecting: .*triangle"):
        scene.build()
    scene.disable_collision("a", "b")
    scene.build()
    # The same from a scene file, with a line number for a bad entry.
    text = (EXAMPLES / "stack.toml").read_text().replace("position = [0.0, 0.0, 0.18]", "position = [0.0, 0.0, 0.1]")
    path = tmp_path / "overlap.toml"
    path.write_text(text)
    with pytest.raises(gel.GelatinaError, match=r"bodies 'cube 0' and 'cube 1' start intersecting"):
        gel.Scene.from_toml(path).build()
    path.write_text(text + '\n[[no_collisions]]\nbodies = ["cube 0", "cube 1"]\n')
    gel.Scene.from_toml(path).build()
    path.write_text(text + '\n[[no_collisions]]\nbodies = ["cube 0", "cube 1", "cube 2"]\n')
    with pytest.raises(
        gel.GelatinaError, match=r"overlap.toml:\d+: no_collisions\[0\].bodies: .*one or two body names"
    ):
        gel.Scene.from_toml(path)


def test_intersecting_triangles_is_exact_and_skips_neighbours() -> None:
    points = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0.2, 0.2, -1], [0.2, 0.2, 1], [0.3, 0.25, 1]], float)
    hits = gel.collision.intersecting_triangles(points, [[0, 1, 2], [3, 4, 5], [0, 3, 4]])
    assert hits.tolist() == [[0, 1]]
    lifted = points.copy()
    lifted[3:, 2] += 1.0
    lifted[3, 2] = np.nextafter(0.0, 1.0)  # the vertical triangle now starts just above
    assert len(gel.collision.intersecting_triangles(lifted, [[0, 1, 2], [3, 4, 5]])) == 0
    with pytest.raises(gel.GelatinaError, match="triangles"):
        gel.collision.intersecting_triangles(points, [[0, 1]])
