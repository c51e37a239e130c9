"""What a scene gives the engine, as small frozen values read on the Rust side by attribute
(``FromPyObject`` in ``crates/gelatina-py/src/specs.rs``): one class per thing, so the boundary has
no positional tuples and no ``kind + params`` lists. Vertex indices here are global (the scene
has resolved selections and bodies); every check of ranges and indices is the engine's.

Shapes and units: positions [m], velocities [m/s], forces [N], impulses [N·s], times [s],
angles [rad]; keyframes are ``((t, (x, y, z)), ...)``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "AttachSpec",
    "BodySpec",
    "ColliderMaterial",
    "ConstraintSpec",
    "DistanceSpec",
    "DragSpec",
    "ImpulseSpec",
    "JointSpec",
    "LineSpec",
    "ModelSpec",
    "ObstacleSpec",
    "PlaneColliderSpec",
    "PlaneSpec",
    "PointForceSpec",
    "PrescriptionSpec",
    "RotationSpec",
    "SpringSpec",
    "StabilizationSpec",
]

Vec3 = tuple[float, float, float]
#: Keyframes: ((t [s], (x, y, z)), ...), strictly increasing times.
Keys = tuple[tuple[float, Vec3], ...]


@dataclass(frozen=True)
class JointSpec:
    """Vertices `a` and `b` coincide (a ball joint); compliance [m/N] > 0 makes it a stiff spring."""

    #: The kind, as the engine names it.
    KIND: ClassVar[str] = "joint"

    name: str
    a: int
    b: int
    compliance: float = 0.0


@dataclass(frozen=True)
class AttachSpec:
    """`vertex` held at barycentric `weights` (summing to 1) of the tet with corners `host`."""

    #: The kind, as the engine names it.
    KIND: ClassVar[str] = "attach"

    name: str
    vertex: int
    host: tuple[int, int, int, int]
    weights: tuple[float, float, float, float]
    compliance: float = 0.0


@dataclass(frozen=True)
class PlaneSpec:
    """`vertex` kept on the plane through `point` with normal `normal` (any non-zero length)."""

    #: The kind, as the engine names it.
    KIND: ClassVar[str] = "plane"

    name: str
    vertex: int
    point: Vec3
    normal: Vec3
    compliance: float = 0.0


@dataclass(frozen=True)
class LineSpec:
    """`vertex` kept on the line through `point` along `direction` (any non-zero length)."""

    #: The kind, as the engine names it.
    KIND: ClassVar[str] = "line"

    name: str
    vertex: int
    point: Vec3
    direction: Vec3
    compliance: float = 0.0


@dataclass(frozen=True)
class DistanceSpec:
    """Vertices `a` and `b` kept at their rest distance (a rigid massless rod)."""

    #: The kind, as the engine names it.
    KIND: ClassVar[str] = "distance"

    name: str
    a: int
    b: int
    compliance: float = 0.0


#: Any constraint.
ConstraintSpec = JointSpec | AttachSpec | PlaneSpec | LineSpec | DistanceSpec


@dataclass(frozen=True)
class RotationSpec:
    """A keyframed rotation by `angles` ((t, angle [rad]), ...) about `axis` through `pivot`."""

    pivot: Vec3
    axis: Vec3
    angles: tuple[tuple[float, float], ...]
    #: The same keys in degrees, as the user gave them (the engine reads ``angles``): a scene is
    #: written back with these, since degrees → radians → degrees need not return the same float.
    degrees: tuple[tuple[float, float], ...] = ()


@dataclass(frozen=True)
class PrescriptionSpec:
    """`vertices` follow `translation` (displacement keyframes from rest), after `rotation`."""

    name: str
    vertices: tuple[int, ...]
    translation: Keys
    interpolation: str = "linear"
    rotation: RotationSpec | None = None


@dataclass(frozen=True)
class DragSpec:
    """Linear drag rate [1/s], quadratic coefficient, medium density [kg/m³], wind [m/s]."""

    linear: float = 0.0
    quadratic: float = 0.0
    medium_density: float = 0.0
    wind: Vec3 = (0.0, 0.0, 0.0)


@dataclass(frozen=True)
class PointForceSpec:
    """A constant or keyframed force on each of `vertices`."""

    vertices: tuple[int, ...]
    force: Keys
    interpolation: str = "linear"


@dataclass(frozen=True)
class ImpulseSpec:
    """An impulse on each of `vertices` at `time`."""

    vertices: tuple[int, ...]
    impulse: Vec3
    time: float


@dataclass(frozen=True)
class SpringSpec:
    """A spring [N/m] with damper [N·s/m] from `vertex` to a (keyframed) anchor."""

    vertex: int
    anchor: Keys
    stiffness: float
    damping: float = 0.0
    interpolation: str = "linear"


@dataclass(frozen=True)
class StabilizationSpec:
    """Baumgarte stabilization of hard constraints: ω [rad/s] and ζ."""

    frequency: float = 50.0
    damping_ratio: float = 1.0


@dataclass(frozen=True)
class ColliderMaterial:
    """A collider's static and kinetic friction coefficients and coefficient of restitution."""

    static_friction: float = 0.5
    kinetic_friction: float = 0.5
    restitution: float = 0.0


@dataclass(frozen=True)
class PlaneColliderSpec:
    """An infinite static plane through `point`; bodies stay on the side `normal` points to."""

    point: Vec3
    normal: Vec3
    material: ColliderMaterial = ColliderMaterial()


@dataclass(frozen=True, eq=False)
class ObstacleSpec:
    """A fixed triangle mesh: vertices (n, 3) [m], triangles (m, 3), normals to the free side."""

    vertices: NDArray[np.float64]
    faces: NDArray[np.int64]
    material: ColliderMaterial = ColliderMaterial()


@dataclass(frozen=True, eq=False)
class BodySpec:
    """One body in world coordinates, with its initial motion, pins and contact settings."""

    name: str
    vertices: NDArray[np.float64]
    tets: NDArray[np.int64]
    material: Any  # gelatina._core.Material
    #: Materials by region (empty: ``material`` for every tet), and each tet's index into them.
    region_materials: tuple[Any, ...] = ()
    tet_material: NDArray[np.int64] | None = None
    velocity: Vec3 = (0.0, 0.0, 0.0)
    angular_velocity: Vec3 = (0.0, 0.0, 0.0)
    #: Local indices of its pinned vertices.
    pinned: tuple[int, ...] = ()
    collide: bool = True
    friction: float | None = None
    restitution: float | None = None
    impact: str = "vertex"


@dataclass(frozen=True, eq=False)
class ModelSpec:
    """Everything `gelatina._core.Model` is built from."""

    bodies: tuple[BodySpec, ...]
    gravity: Vec3
    mass: str
    mass_solver: str
    #: (thickness_relative, contact_gap_relative, capture_depth_relative)
    collision: tuple[float, float, float]
    #: A gelatina.ContactResponse.
    contact: Any
    prescriptions: tuple[PrescriptionSpec, ...] = ()
    constraints: tuple[ConstraintSpec, ...] = ()
    stabilization: StabilizationSpec = StabilizationSpec()
    drag: DragSpec = DragSpec()
    point_forces: tuple[PointForceSpec, ...] = ()
    impulses: tuple[ImpulseSpec, ...] = ()
    springs: tuple[SpringSpec, ...] = ()
    callbacks: tuple[Any, ...] = ()
    planes: tuple[PlaneColliderSpec, ...] = ()
    obstacles: tuple[ObstacleSpec, ...] = ()
    #: Body index pairs (a ≤ b) that do not collide; (a, a): no self-collision.
    no_collisions: tuple[tuple[int, int], ...] = field(default_factory=tuple)
