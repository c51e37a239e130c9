"""Runs: the paper's torus end to end, conservation laws, the energy audit, pins, errors."""

from __future__ import annotations

import numpy as np
import pytest

import gelatina as gel

FPS = 60


def benchmark_material(**kw: float) -> gel.Material:
    return gel.Material("liesenfeld-stolfi", young=1e5, poisson=0.3, density=1000.0, **kw)


def hanging_torus(material: gel.Material) -> gel.Scene:
    scene = gel.Scene(gravity=(0, 0, -9.81))
    body = scene.add_body(gel.mesh.torus(), material, name="torus", position=(-1.3, 0, 0))
    scene.pin(body, vertices=[0])
    return scene


def tet_volumes(x: np.ndarray, tets: np.ndarray) -> np.ndarray:
    p = x[..., tets, :]
    a, b, c, d = (p[..., i, :] for i in range(4))
    return np.einsum("...i,...i->...", b - a, np.cross(c - a, d - a)) / 6


def test_paper_torus_hangs_falls_and_swings() -> None:
    scene = hanging_torus(benchmark_material(shear_viscosity=1.0))
    rec = scene.simulate(duration=1.8, fps=FPS, integrator="rkf45", rtol=1e-6, atol=1e-9)
    assert rec.frame_count == 1.8 * FPS + 1 == rec.positions.shape[0]
    np.testing.assert_allclose(rec.times, np.arange(109) / FPS, rtol=0, atol=1e-12)
    assert np.all(np.isfinite(rec.positions))
    # The pinned vertex stays exactly at the origin at every frame.
    assert np.all(rec.positions[:, 0] == 0.0)
    assert np.all(tet_volumes(rec.positions, rec.tets) > 0), "no tet may invert"
    centroid = rec.positions.mean(axis=1)
    assert centroid[0, 2] == pytest.approx(0, abs=1e-12)
    assert centroid[:, 2].min() < -0.5, "the torus falls"
    # It swings: the centroid moves towards the pin (x grows from −1.3) and back.
    assert centroid[:, 0].max() > -0.6
    assert rec.stats["steps"] > 0 and rec.stats["rejected"] >= 0
    assert rec.energy.relative_drift < 1e-5


@pytest.mark.parametrize("integrator", ["rkf45", "dopri5"])
def test_free_body_keeps_linear_and_angular_momentum(integrator: str) -> None:
    scene = gel.Scene(gravity=(0, 0, 0))
    scene.add_body(
        gel.mesh.box(size=(1, 0.5, 0.4), cells=(3, 2, 2)),
        benchmark_material(shear_viscosity=30.0, bulk_viscosity=10.0),
        name="box",
        velocity=(0.5, -0.2, 0.1),
        angular_velocity=(1.0, 2.0, -4.0),
    )
    model = scene.build()
    rtol = 1e-7
    rec = scene.simulate(duration=1.0, fps=30, integrator=integrator, rtol=rtol, atol=1e-10, model=model)
    assert rec.velocities is not None
    p = np.array([model.linear_momentum(v) for v in rec.velocities])
    L = np.array([model.angular_momentum(x, v) for x, v in zip(rec.positions, rec.velocities, strict=True)])
    # Internal forces conserve both exactly; the integrator's local errors accumulate over ~100s
    # of steps, so allow 100 × rtol relative.
    assert np.abs(p - p[0]).max() <= 100 * rtol * np.linalg.norm(p[0])
    assert np.abs(L - L[0]).max() <= 100 * rtol * np.linalg.norm(L[0])
    # Viscosity damped the deformation but not the rigid spin: the angular velocity stays.
    assert rec.energy.dissipated[-1] >= 0
    assert rec.energy.kinetic[-1] > 0.9 * rec.energy.kinetic[0]


@pytest.mark.parametrize("rtol", [1e-5, 1e-7])
def test_energy_audit_closes_without_viscosity(rtol: float) -> None:
    rec = hanging_torus(benchmark_material()).simulate(duration=1.0, fps=FPS, rtol=rtol, atol=rtol * 1e-3)
    assert rec.energy.dissipated.max() == 0
    # Drift bounded by the accumulated local error: 100 × rtol × the energy exchanged.
    assert rec.energy.relative_drift <= 100 * rtol
    assert rec.energy.scale > 1000, "the torus must actually fall"


def test_with_viscosity_dissipation_is_positive_and_the_balance_closes() -> None:
    rtol = 1e-7
    rec = hanging_torus(benchmark_material(shear_viscosity=500.0, bulk_viscosity=500.0)).simulate(
        duration=1.0, fps=FPS, integrator="dopri5", rtol=rtol, atol=1e-10
    )
    d = rec.energy.dissipated
    assert np.all(np.diff(d) >= -1e-9 * d.max())
    assert d[-1] > 0.01 * rec.energy.scale
    assert rec.energy.relative_drift <= 100 * rtol


def test_integrator_error_falls_with_the_tolerance() -> None:
    scene = hanging_torus(benchmark_material())
    model = scene.build()

    def end(rtol: float, integrator: str) -> np.ndarray:
        rec = scene.simulate(0.5, 10, integrator=integrator, rtol=rtol, atol=rtol * 1e-3, model=model)
        return rec.positions[-1]

    reference = end(1e-11, "dopri5")
    for integrator in ("rkf45", "dopri5"):
        e = [np.abs(end(r, integrator) - reference).max() for r in (1e-4, 1e-6)]
        # Tolerance proportionality: two decades of rtol give 1.2 to 2.8 decades of error.
        slope = np.log10(e[0] / e[1]) / 2
        assert 0.6 < slope < 1.4, (integrator, e)


def test_bad_run_arguments_are_named() -> None:
    scene = hanging_torus(benchmark_material())
    with pytest.raises(gel.GelatinaError, match="integrator = 'euler' is invalid: use 'rkf45', 'dopri5'"):
        scene.simulate(0.1, integrator="euler")
    with pytest.raises(gel.GelatinaError, match="rtol"):
        scene.simulate(0.1, rtol=0.0)
    with pytest.raises(gel.GelatinaError, match="duration"):
        scene.simulate(-1.0)
    with pytest.raises(gel.GelatinaError, match=r"pin of body 'torus': vertex 999 does not exist"):
        scene.pin("torus", [999])
    # Beyond int64: named, not an OverflowError.
    with pytest.raises(gel.GelatinaError, match=r"pin of body 'torus': vertex 9223372036854775808 does not exist"):
        scene.pin("torus", 2**63)
    with pytest.raises(gel.GelatinaError, match="no body named 'cube'"):
        scene.pin("cube", [0])


def test_position_and_rotation_transform_the_mesh_as_given() -> None:
    scene = gel.Scene()
    mesh = gel.mesh.single_tet()
    body = scene.add_body(mesh, benchmark_material(), position=(1, 2, 3), rotation=(0, 0, 90))
    # Rotation about the mesh's own origin, then the translation.
    np.testing.assert_allclose(body.mesh.vertices[1], [1, 3, 3], atol=1e-15)
    # Angular velocity is about the centre of mass.
    b2 = scene.add_body(mesh, benchmark_material(), name="spin", angular_velocity=(0, 0, 1))
    model = scene.build()
    _, v = model.initial_state()
    sl = model.bodies[1].vertices
    masses = model.lumped_mass()[sl]
    np.testing.assert_allclose((masses[:, None] * v[sl]).sum(axis=0), 0, atol=1e-12)
    assert b2.name == "spin"
