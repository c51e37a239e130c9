"""Materials: the paper's model and four standard ones, with density and internal viscosity.

When to use each (docs/scene-format.md has the full table):

- ``liesenfeld-stolfi`` — the paper's invariant-based energy with a volume barrier: tets never
  invert; the model of the paper's results.
- ``neo-hookean`` — the classic compressible neo-Hookean with a ``ln J`` barrier: tets never
  invert; the usual choice of the IPC papers for rubber-like solids.
- ``stable-neo-hookean`` — Smith et al. 2018: no barrier, smooth through zero volume; tets may
  invert and recover (robust for extreme squashing, flesh).
- ``fixed-corotated`` — Stomakhin et al. 2012: no barrier, robust when inverted; common in
  graphics for large deformation at low cost.
- ``st-venant-kirchhoff`` — linear elasticity in the Green strain: exact for large rotations with
  small strains, but it softens under strong compression and can collapse.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from gelatina import _core
from gelatina.errors import GelatinaError

__all__ = ["MODELS", "Material"]

#: Elastic models and the parameter sets each accepts.
MODELS: dict[str, tuple[tuple[str, ...], ...]] = {
    "liesenfeld-stolfi": (("alpha", "beta"), ("young", "poisson")),
    "stable-neo-hookean": (("young", "poisson"),),
    "neo-hookean": (("young", "poisson"),),
    "st-venant-kirchhoff": (("young", "poisson"),),
    "fixed-corotated": (("young", "poisson"),),
}


class Material:
    """An elastic material.

    ``Material("liesenfeld-stolfi", alpha=..., beta=...)`` uses the paper's coefficients [Pa];
    ``Material("liesenfeld-stolfi", young=E, poisson=nu)`` converts through K = 8α, μ = 6β; the
    other models (``neo-hookean``, ``stable-neo-hookean``, ``st-venant-kirchhoff``,
    ``fixed-corotated``) take ``young`` and ``poisson`` (see the module's notes on when to use each).
    ``density`` is in kg/m³; ``shear_viscosity`` and ``bulk_viscosity`` in Pa·s damp the rate of
    deformation (never rigid motion).
    """

    def __init__(
        self,
        model: str = "liesenfeld-stolfi",
        *,
        alpha: float | None = None,
        beta: float | None = None,
        young: float | None = None,
        poisson: float | None = None,
        density: float = 1000.0,
        shear_viscosity: float = 0.0,
        bulk_viscosity: float = 0.0,
    ) -> None:
        if model not in MODELS:
            raise GelatinaError(f"unknown material model '{model}'; valid models are {', '.join(map(repr, MODELS))}")
        given = {
            k for k, v in {"alpha": alpha, "beta": beta, "young": young, "poisson": poisson}.items() if v is not None
        }
        if given not in [set(s) for s in MODELS[model]]:
            options = " or ".join(" and ".join(s) for s in MODELS[model])
            raise GelatinaError(f"material '{model}' takes {options}; got {', '.join(sorted(given)) or 'none'}")
        #: The arguments as given (the model, its parameters, density and viscosities), so a scene
        #: can be written back as the same material: conversions such as young → alpha are not
        #: exact in floating point, and writing the given values is.
        self.given: dict[str, str | float] = {"model": model} | {
            k: float(v)
            for k, v in {
                "alpha": alpha,
                "beta": beta,
                "young": young,
                "poisson": poisson,
                "density": density,
                "shear_viscosity": shear_viscosity,
                "bulk_viscosity": bulk_viscosity,
            }.items()
            if v is not None
        }
        #: The name of the scene file's [materials.NAME] table it came from (None from Python).
        self.name: str | None = None
        self._core = _core.Material(
            model,
            float(density),
            alpha=alpha,
            beta=beta,
            young=young,
            poisson=poisson,
            shear_viscosity=float(shear_viscosity),
            bulk_viscosity=float(bulk_viscosity),
        )

    @property
    def model(self) -> str:
        return self._core.model

    @property
    def allows_inversion(self) -> bool:
        """Whether tets of this material may invert: False for the barrier models
        (``liesenfeld-stolfi``, ``neo-hookean``), whose steps that would invert a tet are rejected."""
        return bool(self._core.allows_inversion)

    @property
    def density(self) -> float:
        """Mass density [kg/m³]."""
        return self._core.density

    @property
    def shear_viscosity(self) -> float:
        return self._core.shear_viscosity

    @property
    def bulk_viscosity(self) -> float:
        return self._core.bulk_viscosity

    @property
    def parameters(self) -> dict[str, float]:
        """The model's own coefficients [Pa]: alpha, beta (paper) or mu, lambda (neo-Hookean)."""
        return dict(self._core.parameters())

    @property
    def young(self) -> float:
        """Small-strain Young's modulus [Pa]."""
        return self._core.moduli()[0]

    @property
    def poisson(self) -> float:
        """Small-strain Poisson's ratio."""
        return self._core.moduli()[1]

    @property
    def bulk_modulus(self) -> float:
        return self._core.moduli()[2]

    @property
    def shear_modulus(self) -> float:
        return self._core.moduli()[3]

    def __repr__(self) -> str:
        params = ", ".join(f"{k}={v:.6g}" for k, v in self.parameters.items())
        return f"Material('{self.model}', {params}, density={self.density:g})"

    def energy_density(self, C: ArrayLike) -> NDArray[np.float64]:
        """ψ(C) [J/m³] for deformation gradients C of shape (k, 3, 3) (or one (3, 3)); shape (k,)."""
        c, single = _as_stack(C)
        psi = self._core.energy_density(c)
        return psi[0] if single else psi

    def stress(self, C: ArrayLike) -> NDArray[np.float64]:
        """First Piola–Kirchhoff stress P = ∂ψ/∂C [Pa], shape (k, 3, 3)."""
        c, single = _as_stack(C)
        p = self._core.stress(c)
        return p[0] if single else p

    def stress_derivative(self, C: ArrayLike) -> NDArray[np.float64]:
        """∂P/∂C [Pa], shape (k, 3, 3, 3, 3): entry [k, i, j, m, n] is ∂P_ij/∂C_mn."""
        c, single = _as_stack(C)
        d: NDArray[np.float64] = self._core.stress_derivative(c)
        return d[0] if single else d


def _as_stack(C: ArrayLike) -> tuple[NDArray[np.float64], bool]:
    c = np.ascontiguousarray(C, dtype=np.float64)
    if c.shape == (3, 3):
        return c[None], True
    if c.ndim != 3 or c.shape[1:] != (3, 3):
        raise GelatinaError(f"C must have shape (k, 3, 3) or (3, 3); got {c.shape}")
    return c, False
