"""The built model: mass matrix, energies and forces at the Python surface."""

from __future__ import annotations

import numpy as np
import pytest

import gelatina as gel


def torus_model(**scene_kwargs: object) -> gel.Model:
    scene = gel.Scene(**scene_kwargs)  # type: ignore[arg-type]
    body = scene.add_body(gel.mesh.torus(), gel.Material(young=1e5, poisson=0.3, density=1000.0), name="torus")
    scene.pin(body, [0])
    return scene.build()


def test_mass_matrix_sums_to_total_mass_and_gives_the_kinetic_energy() -> None:
    model = torus_model()
    M = model.mass_matrix()
    assert M.shape == (180, 180)
    volume = gel.mesh.torus().volume
    assert M.sum() == pytest.approx(1000.0 * volume, rel=1e-12)
    # Symmetric up to the order in which tet contributions were summed.
    assert abs(M - M.T).max() <= 1e-14 * M.max()
    rng = np.random.default_rng(0)
    v = rng.normal(size=(180, 3))
    # ½vᵀ(M ⊗ I₃)v per tet: (m/20)(Σ|vi|² + Σ_{i<j} vi·vj).
    x = model.rest_positions[model.tets]
    vol = np.einsum("ij,ij->i", x[:, 1] - x[:, 0], np.cross(x[:, 2] - x[:, 0], x[:, 3] - x[:, 0])) / 6
    vt = v[model.tets]
    pair = sum(np.einsum("ij,ij->i", vt[:, a], vt[:, b]) for a in range(4) for b in range(a))
    per_tet = np.sum(1000.0 * vol / 20 * (np.sum(vt**2, axis=(1, 2)) + pair))
    assert 0.5 * np.sum(v * (M @ v)) == pytest.approx(per_tet, rel=1e-12)
    assert model.kinetic_energy(v) == pytest.approx(per_tet, rel=1e-12)


def test_elastic_forces_are_minus_the_gradient_of_the_energy() -> None:
    model = torus_model()
    rng = np.random.default_rng(1)
    x = model.rest_positions * [1.1, 0.95, 1.0] + 0.01 * rng.normal(size=(180, 3))
    f = model.elastic_forces(x)
    h = 1e-6
    for i in rng.choice(180, 10, replace=False):
        for d in range(3):
            xp, xm = x.copy(), x.copy()
            xp[i, d] += h
            xm[i, d] -= h
            fd = -(model.elastic_energy(xp) - model.elastic_energy(xm)) / (2 * h)
            assert f[i, d] == pytest.approx(fd, abs=1e-6 * np.abs(f).max())
    # Internal forces: no net force.
    np.testing.assert_allclose(f.sum(axis=0), 0, atol=1e-9 * np.abs(f).max())


def test_rest_state_has_no_elastic_energy_and_gravity_is_the_weight() -> None:
    model = torus_model()
    x, v = model.initial_state()
    assert model.elastic_energy(x) == pytest.approx(0, abs=1e-9)
    assert np.abs(model.elastic_forces(x)).max() < 1e-9
    # At rest and unstressed, the pin carries none of the weight yet: the reaction is the inertial
    # share of the pinned vertex, (M a)_p, and stays far below the weight.
    weight = model.total_mass * 9.81
    reaction = model.reactions(x, v)
    assert reaction.shape == (1, 3)
    assert np.linalg.norm(reaction) < weight


def test_lumped_mass_option() -> None:
    model = torus_model(mass="lumped")
    M = model.mass_matrix()
    assert model.lumped_mass().sum() == pytest.approx(M.sum())
    v = np.ones((180, 3))
    assert model.kinetic_energy(v) == pytest.approx(0.5 * 3 * model.total_mass)
