"""Materials through the Python API: finite differences, rest and rotation invariance, moduli."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import gelatina as gel

MATERIALS = [
    gel.Material("liesenfeld-stolfi", alpha=3e4, beta=1e4),
    gel.Material("liesenfeld-stolfi", young=1e5, poisson=0.3),
    gel.Material("stable-neo-hookean", young=1e5, poisson=0.4),
    gel.Material("neo-hookean", young=1e5, poisson=0.4),
    gel.Material("st-venant-kirchhoff", young=1e5, poisson=0.4),
    gel.Material("fixed-corotated", young=1e5, poisson=0.4),
]


def random_deformations(rng: np.random.Generator, k: int, smin: float, smax: float) -> np.ndarray:
    u = Rotation.random(k, random_state=rng).as_matrix()
    v = Rotation.random(k, random_state=rng).as_matrix()
    s = rng.uniform(smin, smax, size=(k, 3))
    return np.einsum("kij,kj,klj->kil", u, s, v)


@pytest.mark.parametrize("material", MATERIALS, ids=lambda m: m.model)
@pytest.mark.parametrize(("smin", "smax"), [(0.6, 1.5), (0.05, 0.2)], ids=["moderate", "near-inverted"])
def test_stress_is_the_energy_gradient(material: gel.Material, smin: float, smax: float) -> None:
    rng = np.random.default_rng(7)
    C = random_deformations(rng, 40, smin, smax)
    P = material.stress(C)
    h = 1e-6 * smin
    fd = np.zeros_like(C)
    for i in range(3):
        for j in range(3):
            d = np.zeros((3, 3))
            d[i, j] = h
            fd[:, i, j] = (material.energy_density(C + d) - material.energy_density(C - d)) / (2 * h)
    # Central differences: truncation O(h²) plus rounding O(ε ψ / h), both far below 1e-6 here.
    err = np.linalg.norm(P - fd, axis=(1, 2)) / np.maximum(np.linalg.norm(P, axis=(1, 2)), 1.0)
    assert err.max() < 1e-6


@pytest.mark.parametrize("material", MATERIALS, ids=lambda m: m.model)
def test_zero_energy_and_stress_at_rest_and_under_rotation(material: gel.Material) -> None:
    R = np.concatenate([np.eye(3)[None], Rotation.random(20, random_state=3).as_matrix()])
    scale = material.shear_modulus
    assert np.abs(material.energy_density(R)).max() < 1e-9 * scale
    assert np.abs(material.stress(R)).max() < 1e-9 * scale


@pytest.mark.parametrize("material", MATERIALS, ids=lambda m: m.model)
def test_small_strain_energy_is_linear_elasticity(material: gel.Material) -> None:
    rng = np.random.default_rng(5)
    a = rng.normal(size=(20, 3, 3))
    eps = 1e-5 * (a + a.transpose(0, 2, 1)) / 2
    tr = np.trace(eps, axis1=1, axis2=2)
    dev = eps - tr[:, None, None] * np.eye(3) / 3
    K, mu = material.bulk_modulus, material.shear_modulus
    linear = K / 2 * tr**2 + mu * np.sum(dev**2, axis=(1, 2))
    psi = material.energy_density(np.eye(3) + eps)
    # The first neglected term is cubic in the strain: relative error O(|ε|) ≈ 1e-5.
    np.testing.assert_allclose(psi, linear, rtol=1e-4)


def test_paper_moduli_conversion() -> None:
    m = gel.Material("liesenfeld-stolfi", young=1e5, poisson=0.3)
    K, mu = 1e5 / (3 * (1 - 0.6)), 1e5 / 2.6
    assert m.parameters["alpha"] == pytest.approx(K / 8)
    assert m.parameters["beta"] == pytest.approx(mu / 6)
    assert (m.young, m.poisson) == (pytest.approx(1e5), pytest.approx(0.3))


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"young": 1e5, "poisson": 0.5}, "poisson"),
        ({"young": -1.0, "poisson": 0.3}, "young"),
        ({"alpha": 1.0}, "takes alpha and beta or young and poisson"),
        ({"young": 1e5, "poisson": 0.3, "density": 0.0}, "density"),
        ({"young": 1e5, "poisson": 0.3, "shear_viscosity": -1.0}, "shear_viscosity"),
    ],
)
def test_bad_parameters_are_named(kwargs: dict[str, float], message: str) -> None:
    with pytest.raises(gel.GelatinaError, match=message):
        gel.Material("liesenfeld-stolfi", **kwargs)  # type: ignore[arg-type]
    with pytest.raises(gel.GelatinaError, match="unknown material model 'jelly'"):
        gel.Material("jelly", young=1.0, poisson=0.3)


@pytest.mark.parametrize("material", MATERIALS, ids=lambda m: m.model)
@pytest.mark.parametrize(("smin", "smax"), [(0.6, 1.5), (0.05, 0.2)], ids=["moderate", "near-inverted"])
def test_stress_derivative_is_the_stress_gradient(material: gel.Material, smin: float, smax: float) -> None:
    """∂P/∂C against central differences of P (error O(h²) with h relative to the smallest
    singular value, plus rounding ε|P|/h)."""
    rng = np.random.default_rng(11)
    C = random_deformations(rng, 20, smin, smax)
    D = material.stress_derivative(C)
    h = 1e-6 * smin
    for k in range(C.shape[0]):
        fd = np.zeros((3, 3, 3, 3))
        for m in range(3):
            for n in range(3):
                cp, cm = C[k].copy(), C[k].copy()
                cp[m, n] += h
                cm[m, n] -= h
                fd[:, :, m, n] = (material.stress(cp) - material.stress(cm)) / (2 * h)
        scale = max(np.abs(D[k]).max(), 1.0)
        assert np.abs(D[k] - fd).max() < 1e-6 * scale, material.model
        # A Hessian: symmetric under (i, j) <-> (m, n).
        assert np.allclose(D[k], D[k].transpose(2, 3, 0, 1), rtol=0, atol=1e-9 * scale)


def test_handbook_check_values_and_inversion_flags() -> None:
    """docs/physics.md §3.2: C = diag(1.1, 1, 1), E = 1 MPa, ν = 0.4."""
    C = np.diag([1.1, 1.0, 1.0])
    nh = gel.Material("neo-hookean", young=1e6, poisson=0.4)
    assert nh.energy_density(C) == pytest.approx(9949.243, abs=1e-3)
    assert nh.stress(C)[0, 0] == pytest.approx(191961.27, abs=1e-2)
    stvk = gel.Material("st-venant-kirchhoff", young=1e6, poisson=0.4)
    assert stvk.energy_density(C) == pytest.approx(11812.5, abs=1e-6)
    assert stvk.stress(C)[0, 0] == pytest.approx(247500.0, abs=1e-6)
    barrier = {"liesenfeld-stolfi", "neo-hookean"}
    for name in gel.vocabulary.MATERIALS:
        m = gel.Material(name, young=1e5, poisson=0.3)
        assert m.allows_inversion == (name not in barrier), name
