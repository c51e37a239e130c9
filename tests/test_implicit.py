"""Implicit integration from Python, the scene file and the command line: the integrators and
their settings, static equilibrium, what is refused, and the cantilever of the shared data."""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import gelatina as gel
from conftest import EXAMPLES, shared_data
from gelatina.export import export

#: The shared data's cantilever (../shared/data/README.md): L = 10 m, b = 0.5 m (y), h = 1 m (z),
#: E = 1 GPa, ν = 0.3, ρ = 1000 kg/m³, clamped at x = 0, gravity −z.
BAR = {"young": 1e9, "poisson": 0.3, "density": 1000.0}
#: Euler–Bernoulli tip deflection under self-weight q L⁴/(8 E I) [m] (the README's value).
EULER_BERNOULLI_TIP = 0.14715


def gelatina(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "gelatina", *args], capture_output=True, text=True, timeout=600)


def cantilever(mesh: gel.TetMesh, *, viscosity: float = 0.0) -> gel.Scene:
    scene = gel.Scene(gravity=(0.0, 0.0, -9.81))
    material = gel.Material("neo-hookean", **BAR, shear_viscosity=viscosity)
    body = scene.add_body(mesh, material, name="bar")
    scene.disable_collision(body)
    scene.pin(body, gel.select.box(min=(-1e-6, -1, -1), max=(1e-6, 2, 2)))
    return scene


def tip_deflection(rest: np.ndarray, x: np.ndarray) -> float:
    """Mean downward displacement of the vertices at the free end (x = L)."""
    end = np.isclose(rest[:, 0], rest[:, 0].max())
    return float(-(x[end, 2] - rest[end, 2]).mean())


def box_bar(cells: tuple[int, int, int]) -> gel.TetMesh:
    mesh = gel.mesh.box(size=(10.0, 0.5, 1.0), cells=cells)
    return mesh.translated(-mesh.vertices.min(axis=0))


def test_static_solve_converges_under_refinement_towards_euler_bernoulli() -> None:
    """Linear tets are stiffer than the continuum on coarse meshes and the beam theory leaves out
    shear (a few per cent at L/h = 10): the error must fall with each refinement and end within
    that."""
    errors = []
    for mesh_name in ("bar-186.msh", "bar-651.msh"):
        mesh = gel.mesh.load(shared_data("meshes", mesh_name))
        rec = cantilever(mesh).solve_static()
        assert rec.frame_count == 1 and rec.stats["residual"] < 1e-6 * rec.stats["load_scale"]
        errors.append(tip_deflection(mesh.vertices, rec.positions[0]) / EULER_BERNOULLI_TIP - 1)
    for cells in ((20, 1, 2), (40, 2, 4), (80, 4, 8)):
        mesh = box_bar(cells)
        errors.append(
            tip_deflection(mesh.vertices, cantilever(mesh).solve_static().positions[0]) / EULER_BERNOULLI_TIP - 1
        )
    print("relative tip errors (bar-186, bar-651, boxes 20×1×2, 40×2×4, 80×4×8):", [f"{e:+.3f}" for e in errors])
    assert errors[1] > errors[0]  # bar-651 is finer than bar-186: less stiff
    assert errors[2] < errors[3] < errors[4] < 0
    # Each halving of the box's cells shrinks the error at least by half (linear tets lock in
    # bending: first order), and the finest is within 10 %.
    assert errors[3] / errors[2] < 0.5 and errors[4] / errors[3] < 0.5
    assert abs(errors[4]) < 0.1


def test_static_solve_is_the_long_time_limit_of_a_damped_run() -> None:
    mesh = gel.mesh.load(shared_data("meshes", "bar-186.msh"))
    scene = cantilever(mesh, viscosity=1e6)
    static = scene.solve_static().positions[0]
    # Backward Euler at 0.1 s damps the 1.6 Hz first bending mode by a third a step (ωh ≈ 1).
    rec = scene.simulate(60.0, 1, integrator="implicit-euler", fixed_step=0.1, rtol=1e-9, atol=1e-12)
    dynamic = rec.positions[-1]
    rest = mesh.vertices
    assert abs(tip_deflection(rest, dynamic) - tip_deflection(rest, static)) < 1e-6 * tip_deflection(rest, static)
    # The clamp carries the weight.
    weight = 1000.0 * 10 * 0.5 * 1.0 * 9.81
    assert scene.solve_static().reactions[0].sum(axis=0) == pytest.approx([0, 0, weight], rel=1e-6, abs=1e-6 * weight)


def test_explicit_and_implicit_agree_on_the_same_mesh() -> None:
    mesh = gel.mesh.load(shared_data("meshes", "bar-186.msh"))
    scene = cantilever(mesh)
    explicit = scene.simulate(0.02, 500, integrator="dopri5", rtol=1e-9, atol=1e-12)
    rtol = 1e-4
    implicit = scene.simulate(0.02, 500, integrator="tr-bdf2", rtol=rtol, atol=rtol * 1e-4)
    motion = np.abs(explicit.positions[-1] - mesh.vertices).max()
    difference = np.abs(implicit.positions - explicit.positions).max()
    print(f"largest difference {difference:.2e} m over a motion of {motion:.2e} m")
    assert difference < 10 * rtol * motion


def test_integrators_and_newton_settings_from_a_scene_file(tmp_path: Path) -> None:
    text = (EXAMPLES / "stiff.toml").read_text()
    text = text.replace(
        'integrator = "tr-bdf2"',
        'integrator = "bdf2"\nnewton_tolerance = 0.05\nnewton_max_iterations = 30\nlinear_solver = "pcg"',
    )
    path = tmp_path / "scene.toml"
    path.write_text(text)
    scene = gel.Scene.from_toml(path)
    s = scene.settings
    assert (s.integrator, s.newton_tolerance, s.newton_max_iterations, s.linear_solver) == ("bdf2", 0.05, 30, "pcg")
    # bdf2 has no error estimate: without a fixed step it steps once per frame.
    rec = scene.simulate(0.2, 60, settings=s.in_memory())
    assert rec.stats["steps"] == 12 and rec.stats["linear_solver"] == "pcg"
    assert rec.frame_step_size[-1] == pytest.approx(1 / 60)
    path.write_text(text.replace("newton_tolerance = 0.05", "newton_tolerance = 2.0"))
    with pytest.raises(gel.SceneError, match="newton_tolerance"):
        gel.Scene.from_toml(path)
    path.write_text(text.replace('linear_solver = "pcg"', 'linear_solver = "lu"'))
    with pytest.raises(gel.SceneError, match="'auto', 'cholesky', 'pcg'"):
        gel.Scene.from_toml(path)


def test_an_implicit_start_inside_the_barrier_reach_is_refused_with_what_to_do() -> None:
    # A box resting exactly on the floor: the explicit impulses take it, the barrier (which
    # keeps surfaces d̂ = 1e-3 of the scene's size apart) would start compressed.
    scene = gel.Scene(gravity=(0.0, 0.0, -9.81))
    scene.add_body(gel.mesh.box(size=(0.2, 0.2, 0.2)), gel.Material("neo-hookean", young=1e5, poisson=0.3), name="box")
    scene.add_plane(point=(0.0, 0.0, -0.1))
    with pytest.raises(
        gel.GelatinaError, match=r"d̂ = 3\.464e-4 m.*body 'box' vertex \d+ is 0\.000e0 m from plane 0.*lift"
    ):
        scene.simulate(0.1, 10, integrator="tr-bdf2")
    assert scene.simulate(0.1, 10, integrator="rkf45", settings=scene.settings.in_memory()).complete
    # Lifted by d̂ it starts, lands and rests on the band.
    lifted = gel.Scene(gravity=(0.0, 0.0, -9.81))
    lifted.add_body(gel.mesh.box(size=(0.2, 0.2, 0.2)), gel.Material("neo-hookean", young=1e5, poisson=0.3), name="box")
    lifted.add_plane(point=(0.0, 0.0, -0.1 - 3.5e-4))
    rec = lifted.simulate(0.2, 20, integrator="implicit-euler", settings=lifted.settings.in_memory())
    assert rec.complete and rec.positions[:, :, 2].min() > -0.1 - 3.5e-4


def test_static_from_the_command_line_is_a_one_frame_recording_the_tools_read(tmp_path: Path) -> None:
    out = tmp_path / "static.h5"
    run = gelatina("run", str(EXAMPLES / "stiff.toml"), "--static", "-o", str(out))
    assert run.returncode == 0, run.stderr
    assert "equilibrium" in run.stderr and "residual force" in run.stderr
    rec = gel.load(out)
    assert rec.frame_count == 1 and rec.stats["static"]
    rest = rec.rest_positions
    # The sag of the 1 GPa plastic beam under its weight: Euler–Bernoulli's q L⁴/(8 E I) =
    # 1.77 mm; linear tets two cells across are about twice as stiff in bending (as the shared
    # cantilever's coarse meshes are, see the refinement test).
    euler_bernoulli = 1200 * 9.81 * 0.01 / (8 * 1e9 * 0.1**4 / 12)
    assert 0.35 * euler_bernoulli < tip_deflection(rest, rec.positions[0]) < euler_bernoulli
    info = gelatina("info", str(out))
    assert info.returncode == 0 and "static equilibrium" in info.stdout
    files = export(rec, "obj", tmp_path / "static.obj")
    assert files and files[0].exists()


def test_implicit_run_from_the_command_line_reports_newton(tmp_path: Path) -> None:
    out = tmp_path / "be.h5"
    run = gelatina(
        "run",
        str(EXAMPLES / "stiff.toml"),
        "--integrator",
        "implicit-euler",
        "--dt",
        str(1 / 120),
        "--duration",
        "0.25",
        "--rtol",
        "1e-3",
        "-o",
        str(out),
        "--quiet",
    )
    assert run.returncode == 0, run.stderr
    assert "Newton iterations" in run.stderr and "numerical damping took" in run.stderr
    rec = gel.load(out)
    assert rec.stats["steps"] == 30 and rec.energy.numerical_dissipated[-1] > 0


def test_the_viewer_serves_a_static_recording(tmp_path: Path) -> None:
    from conftest import free_port
    from gelatina.viewer.server import serve

    scene = gel.Scene.from_toml(EXAMPLES / "stiff.toml")
    scene.solve_static(output=tmp_path / "static.h5")
    server, player, stop = serve(gel.load(tmp_path / "static.h5"), port=free_port())
    try:
        player.playing = True
        time.sleep(0.3)
        assert player.frame_count == 1 and player.frame == 0
    finally:
        stop.set()
        time.sleep(0.1)
        server.stop()
