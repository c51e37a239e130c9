"""Scenes: bodies placed in the world with materials, initial motion and pins."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike

from gelatina import _core
from gelatina.errors import GelatinaError
from gelatina.material import Material
from gelatina.mesh import TetMesh
from gelatina.model import Model
from gelatina.transforms import rotation_matrix

if TYPE_CHECKING:
    from gelatina.recording import Recording
    from gelatina.simulate import Progress

__all__ = ["INTEGRATORS", "Body", "Scene"]

#: Integrators the engine provides.
INTEGRATORS = ("rkf45", "dopri5")


@dataclass
class Body:
    """A body of a scene. ``mesh`` is in world coordinates (after position and rotation)."""

    index: int
    name: str
    mesh: TetMesh
    material: Material
    velocity: tuple[float, float, float]
    angular_velocity: tuple[float, float, float]
    pinned: list[int] = field(default_factory=list)


def _vec3(value: ArrayLike, what: str) -> tuple[float, float, float]:
    a = np.asarray(value, dtype=np.float64)
    if a.shape != (3,) or not np.all(np.isfinite(a)):
        raise GelatinaError(f"{what} must be three finite numbers; got {value!r}")
    return (float(a[0]), float(a[1]), float(a[2]))


class Scene:
    """What to simulate: bodies, materials, pins and gravity [m/s²].

    >>> import gelatina as gel
    >>> scene = gel.Scene(gravity=(0, 0, -9.81))
    >>> body = scene.add_body(gel.mesh.torus(), gel.Material(young=1e5, poisson=0.3), name="torus")
    >>> scene.pin(body, vertices=[0])
    >>> scene.build().vertex_count
    180
    """

    def __init__(
        self, gravity: ArrayLike = (0.0, 0.0, -9.81), *, mass: str = "consistent", mass_solver: str = "auto"
    ) -> None:
        self.gravity = _vec3(gravity, "gravity")
        if mass not in ("consistent", "lumped"):
            raise GelatinaError(f"mass = {mass!r} is invalid: use 'consistent' or 'lumped'")
        self.mass = mass
        if mass_solver not in ("auto", "cholesky", "chebyshev"):
            raise GelatinaError(f"mass_solver = {mass_solver!r} is invalid: use 'auto', 'cholesky' or 'chebyshev'")
        #: How the consistent mass is solved: "auto" (by size), "cholesky" or "chebyshev".
        self.mass_solver = mass_solver
        self.bodies: list[Body] = []
        #: The TOML text this scene came from, stored in recordings.
        self.source_text: str | None = None
        #: Run settings read from a scene file's [simulation] table.
        self.settings: dict[str, Any] = {}

    def add_body(
        self,
        mesh: TetMesh,
        material: Material,
        *,
        name: str | None = None,
        position: ArrayLike = (0.0, 0.0, 0.0),
        rotation: ArrayLike | None = None,
        velocity: ArrayLike = (0.0, 0.0, 0.0),
        angular_velocity: ArrayLike = (0.0, 0.0, 0.0),
    ) -> Body:
        """Adds a body.

        The mesh is rotated about its own origin (Euler angles in degrees about x, y, z, or a
        3×3 matrix), then translated by ``position`` [m]. ``velocity`` [m/s] and
        ``angular_velocity`` [rad/s, about the body's centre of mass] set the initial motion.
        """
        if not isinstance(mesh, TetMesh):
            raise GelatinaError(f"add_body needs a gelatina.mesh.TetMesh; got {type(mesh).__name__}")
        if not isinstance(material, Material):
            raise GelatinaError(f"add_body needs a gelatina.Material; got {type(material).__name__}")
        name = name if name is not None else f"body{len(self.bodies)}"
        if any(b.name == name for b in self.bodies):
            raise GelatinaError(f"a body named '{name}' already exists; body names must be unique")
        r = rotation_matrix(rotation)
        placed = TetMesh(mesh.vertices @ r.T + np.asarray(_vec3(position, "position")), mesh.tets)
        body = Body(
            len(self.bodies),
            name,
            placed,
            material,
            _vec3(velocity, "velocity"),
            _vec3(angular_velocity, "angular_velocity"),
        )
        self.bodies.append(body)
        return body

    def body(self, name: str) -> Body:
        """The body named `name`."""
        for b in self.bodies:
            if b.name == name:
                return b
        names = ", ".join(repr(b.name) for b in self.bodies) or "none"
        raise GelatinaError(f"no body named '{name}'; bodies are {names}")

    def pin(self, body: Body | str, vertices: Sequence[int]) -> None:
        """Holds the given vertices of `body` (indices local to the body) fixed for the whole run."""
        b = self.body(body) if isinstance(body, str) else body
        idx = [int(v) for v in np.asarray(vertices, dtype=np.int64).ravel()]
        for v in idx:
            if not 0 <= v < b.mesh.vertex_count:
                raise GelatinaError(
                    f"body '{b.name}' has {b.mesh.vertex_count} vertices (valid indices 0..{b.mesh.vertex_count - 1}); "
                    f"cannot pin vertex {v}"
                )
        b.pinned.extend(v for v in idx if v not in b.pinned)

    def build(self) -> Model:
        """Finalizes the scene into a read-only :class:`Model` (mass matrix factorized once)."""
        if not self.bodies:
            raise GelatinaError("the scene has no bodies; add one with scene.add_body(...)")
        core = _core.Model(
            [
                (b.name, b.mesh.vertices, b.mesh.tets, b.material._core, list(b.velocity), list(b.angular_velocity))
                for b in self.bodies
            ],
            [(b.index, b.pinned) for b in self.bodies if b.pinned],
            list(self.gravity),
            self.mass,
            self.mass_solver,
        )
        return Model(core)

    def simulate(
        self,
        duration: float = 1.0,
        fps: float = 60.0,
        *,
        integrator: str = "rkf45",
        rtol: float = 1e-6,
        atol: float = 1e-9,
        max_step: float | None = None,
        fixed_step: float | None = None,
        output: str | Path | None = None,
        store_velocities: bool = True,
        store_energy_density: bool = True,
        progress: Progress | None = None,
        model: Model | None = None,
    ) -> Recording:
        """Runs the scene and returns the recording; with ``output``, it is written frame by frame
        to that HDF5 file (a killed run keeps every frame written so far). ``store_velocities`` and
        ``store_energy_density`` (per-tet strain energy density, float32) add those series."""
        from gelatina.simulate import run

        return run(
            self,
            model or self.build(),
            duration=duration,
            fps=fps,
            integrator=integrator,
            rtol=rtol,
            atol=atol,
            max_step=max_step,
            fixed_step=fixed_step,
            output=output,
            store_velocities=store_velocities,
            store_energy_density=store_energy_density,
            progress=progress,
        )

    @classmethod
    def from_toml(cls, path: str | Path) -> Scene:
        """Reads a scene file (see ``docs/scene-format.md``)."""
        from gelatina.scene_file import load_scene

        return load_scene(Path(path))
