"""The built, read-only model (the engine's Model) with numpy and scipy views."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.sparse
from numpy.typing import ArrayLike, NDArray

from gelatina import _core

__all__ = ["BodyInfo", "Model"]


@dataclass(frozen=True)
class BodyInfo:
    """Where a body's vertices and tets lie in the model's global arrays."""

    name: str
    vertex_start: int
    vertex_count: int
    tet_start: int
    tet_count: int

    @property
    def vertices(self) -> slice:
        return slice(self.vertex_start, self.vertex_start + self.vertex_count)

    @property
    def tets(self) -> slice:
        return slice(self.tet_start, self.tet_start + self.tet_count)


def _positions(x: ArrayLike) -> NDArray[np.float64]:
    return np.ascontiguousarray(x, dtype=np.float64)


class Model:
    """Everything constant during a run: rest mesh, materials, mass matrix (factorized), pins.

    Arrays use global vertex indices; ``x`` and ``v`` are (vertex_count, 3) in m and m/s.
    """

    def __init__(self, core: _core.Model, spec: Any = None) -> None:
        self._core = core
        #: The :class:`gelatina.specs.ModelSpec` it was built from (None when not known).
        self.spec = spec
        self.bodies = [BodyInfo(*b) for b in core.bodies]

    @property
    def fingerprint(self) -> str | None:
        """The SHA-256 (hex) of everything the model was built from (see
        :mod:`gelatina.fingerprint`); None for a model built without a specification."""
        if self.spec is None:
            return None
        from gelatina.fingerprint import fingerprint

        return fingerprint(self.spec)

    @property
    def vertex_count(self) -> int:
        return self._core.vertex_count

    @property
    def has_contact(self) -> bool:
        """Whether bodies touch a plane, an obstacle or another body (not only themselves)."""
        return bool(self._core.has_contact)

    def barrier_start_problem(self) -> tuple[str, float] | None:
        """Why the implicit integrators' barrier contact cannot start from the initial state —
        a vertex or pair of surfaces closer than 0.9 d̂, named with its distance — and d̂ [m];
        None when it can."""
        return self._core.barrier_start_problem()

    @property
    def tet_count(self) -> int:
        return self._core.tet_count

    @property
    def rest_positions(self) -> NDArray[np.float64]:
        """Rest (initial) vertex positions [m], (n, 3)."""
        return self._core.rest_positions

    @property
    def tets(self) -> NDArray[np.int64]:
        """Global vertex indices of each tet, (k, 4)."""
        return self._core.tets

    @property
    def surface_faces(self) -> NDArray[np.int64]:
        """Boundary triangles of every body, outward (right-hand rule), global vertex indices,
        (f, 3): the engine's own surface, as its collisions use it."""
        return self._core.surface_faces

    @property
    def pinned_vertices(self) -> list[int]:
        return self._core.pinned_vertices

    @property
    def gravity(self) -> NDArray[np.float64]:
        return np.asarray(self._core.gravity)

    @property
    def total_mass(self) -> float:
        """[kg]"""
        return float(self._core.lumped_mass().sum())

    def mass_matrix(self) -> scipy.sparse.csr_array:
        """The scalar consistent mass matrix (n, n) [kg]; the full 3n×3n one is this ⊗ I₃."""
        rows, cols, vals = self._core.mass_matrix_coo()
        n = self.vertex_count
        return scipy.sparse.csr_array((vals, (rows, cols)), shape=(n, n))

    def lumped_mass(self) -> NDArray[np.float64]:
        """Row sums of the mass matrix [kg], (n,)."""
        return self._core.lumped_mass()

    def elastic_energy(self, x: ArrayLike) -> float:
        """Σ V0 ψ(C) [J] at positions x."""
        return self._core.elastic_energy(_positions(x))

    def elastic_forces(self, x: ArrayLike, v: ArrayLike | None = None) -> NDArray[np.float64]:
        """Elastic forces −∂E/∂x [N], (n, 3); with velocities v, internal viscous forces are added."""
        return self._core.elastic_forces(_positions(x), None if v is None else _positions(v))

    def energy_density(self, x: ArrayLike) -> NDArray[np.float64]:
        """Strain energy density ψ of each tet [J/m³], (k,)."""
        return self._core.energy_density(_positions(x))

    def kinetic_energy(self, v: ArrayLike) -> float:
        return self._core.kinetic_energy(_positions(v))

    def gravitational_energy(self, x: ArrayLike) -> float:
        return self._core.gravitational_energy(_positions(x))

    def linear_momentum(self, v: ArrayLike) -> NDArray[np.float64]:
        return np.asarray(self._core.linear_momentum(_positions(v)))

    def angular_momentum(self, x: ArrayLike, v: ArrayLike) -> NDArray[np.float64]:
        """About the origin [kg·m²/s]."""
        return np.asarray(self._core.angular_momentum(_positions(x), _positions(v)))

    def initial_state(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """(x, v) at t = 0."""
        return self._core.initial_state()

    @property
    def reaction_vertices(self) -> list[int]:
        """Vertices with a reaction force: the pinned ones, then the prescribed ones (global)."""
        return self._core.reaction_vertices

    @property
    def prescribed_vertices(self) -> list[int]:
        return self._core.prescribed_vertices

    @property
    def constraint_names(self) -> list[str]:
        return self._core.constraint_names

    def reactions(self, x: ArrayLike, v: ArrayLike, t: float = 0.0) -> NDArray[np.float64]:
        """Force each pin and prescribed path exerts on the body [N], (r, 3), in the order of
        reaction_vertices, at time t [s] and state (x, v)."""
        return self._core.reactions(_positions(x), _positions(v), t)
