"""Scenes: bodies placed in the world with materials and initial motion, held by pins, prescribed
motion and constraints, and pushed by external forces (docs/physics.md §6–7)."""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from gelatina import _core
from gelatina.errors import GelatinaError
from gelatina.material import Material
from gelatina.mesh import Embedding, TetMesh, TriangleSurface, embed, read_surface
from gelatina.model import Model
from gelatina.selection import (
    BoxSelection,
    IndexSelection,
    NearestSelection,
    PlaneSideSelection,
    Selection,
    Vertices,
    indices,
)
from gelatina.settings import CollisionParameters, ContactResponse, RunSettings
from gelatina.specs import (
    AttachSpec,
    BodySpec,
    ColliderMaterial,
    ConstraintSpec,
    DistanceSpec,
    DragSpec,
    ImpulseSpec,
    JointSpec,
    LineSpec,
    ModelSpec,
    ObstacleSpec,
    PlaneColliderSpec,
    PlaneSpec,
    PointForceSpec,
    PrescriptionSpec,
    RotationSpec,
    SpringSpec,
    StabilizationSpec,
)
from gelatina.transforms import rotation_matrix, unit_vector
from gelatina.vocabulary import IMPACTS, INTEGRATORS, INTERPOLATIONS, MASS_KINDS, MASS_SOLVERS

if TYPE_CHECKING:
    from gelatina.recording import Recording
    from gelatina.simulate import Progress

__all__ = ["IMPACTS", "INTEGRATORS", "INTERPOLATIONS", "Body", "ForceCallback", "Scene"]

#: Default drift stabilization of hard constraints (the engine's Baumgarte defaults).
BAUMGARTE_FREQUENCY = 50.0
BAUMGARTE_DAMPING_RATIO = 1.0
#: A vertex given by position matches a vertex of the other body within this distance [m]
#: relative to the scene's size.
COINCIDENT_RELATIVE = 1e-6

#: A user force field: f(t [s], x (n,3) [m], v (n,3) [m/s]) -> forces (n,3) [N].
ForceCallback = Callable[[float, np.ndarray, np.ndarray], ArrayLike]


@dataclass
class Body:
    """A body of a scene. ``mesh`` is in world coordinates (after position and rotation)."""

    index: int
    name: str
    mesh: TetMesh
    #: Its (first) material.
    material: Material
    velocity: tuple[float, float, float]
    angular_velocity: tuple[float, float, float]
    pinned: list[int] = field(default_factory=list)
    #: Whether the body collides at all: with colliders, with other bodies and with itself.
    collide: bool = True
    #: The body's own friction and restitution (None: each collider's own).
    friction: float | None = None
    restitution: float | None = None
    #: How its impacts act: on the touching vertices ("vertex") or on its rigid motion ("rigid").
    impact: str = "vertex"
    #: Its materials by name (one, or one per region).
    materials: dict[str, Material] = field(default_factory=dict)
    #: Index into ``materials`` (in order) of each tet, (k,) int64.
    tet_material: NDArray[np.int64] = field(default_factory=lambda: np.zeros(0, np.int64))
    #: Its render surface carried by the tets (None: the simulation surface is shown).
    render: Embedding | None = None
    #: How its mesh was placed: the primitive's call (``TetMesh.primitive``), position [m] and
    #: Euler angles [degrees] as given, so that :meth:`Scene.to_toml` writes the same call; None
    #: when the mesh is not a primitive or was rotated by a matrix (then it is written placed).
    placement: tuple[dict[str, Any], tuple[float, float, float], tuple[float, float, float] | None] | None = None
    #: The render surface as given, in the mesh's own coordinates (None: the default), and
    #: placed with the mesh.
    render_source: TriangleSurface | None = None
    render_placed: TriangleSurface | None = None


def _vec3(value: ArrayLike, what: str) -> tuple[float, float, float]:
    try:
        a = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise GelatinaError(f"{what} must be three finite numbers; got {value!r}") from None
    if a.shape != (3,) or not np.all(np.isfinite(a)):
        raise GelatinaError(f"{what} must be three finite numbers; got {value!r}")
    return (float(a[0]), float(a[1]), float(a[2]))


def _scalar(value: float, what: str, *, minimum: float = 0.0) -> float:
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise GelatinaError(f"{what} must be a number; got {value!r}") from None
    if not (math.isfinite(x) and x >= minimum):
        raise GelatinaError(f"{what} = {value!r} is invalid: use a finite number ≥ {minimum:g}")
    return x


def _keyframes(keys: Sequence[tuple[float, ArrayLike]], what: str) -> list[tuple[float, list[float]]]:
    """[(t, xyz), ...] with finite, strictly increasing times."""
    try:
        out = [(float(t), list(_vec3(v, f"{what}: keyframe {k} value"))) for k, (t, v) in enumerate(keys)]
    except GelatinaError:
        raise
    except (TypeError, ValueError):
        raise GelatinaError(f"{what}: keyframes must be a list of (time, (x, y, z)) pairs; got {keys!r}") from None
    if not out:
        raise GelatinaError(f"{what}: give at least one keyframe (time, (x, y, z))")
    for k, (t, _) in enumerate(out):
        if not math.isfinite(t):
            raise GelatinaError(f"{what}: keyframe {k} has a non-finite time {t}")
        if k and t <= out[k - 1][0]:
            raise GelatinaError(
                f"{what}: keyframe times must increase strictly; keyframe {k} has t = {t} after {out[k - 1][0]}"
            )
    return out


def _read_triangles(path: Path, what: str) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """The triangles of a surface mesh file, with meshio."""
    import meshio

    if not path.is_file():
        raise GelatinaError(f"{what}: no such file {path}")
    try:
        m = meshio.read(path)
    except Exception as e:  # meshio raises many kinds for unreadable files
        raise GelatinaError(f"{what}: {path}: cannot read a surface mesh ({e})") from None
    triangles = [c.data for c in m.cells if c.type == "triangle"]
    if not triangles:
        raise GelatinaError(
            f"{what}: {path} has no triangles (cell types: {', '.join(c.type for c in m.cells) or 'none'})"
        )
    return np.asarray(m.points[:, :3], dtype=np.float64), np.concatenate(triangles).astype(np.int64)


def _keys(keys: list[tuple[float, list[float]]]) -> tuple[tuple[float, tuple[float, float, float]], ...]:
    """Keyframes as the specs hold them."""
    return tuple((t, (v[0], v[1], v[2])) for t, v in keys)


def _restitution(value: float, what: str) -> float:
    e = _scalar(value, f"{what}: restitution")
    if e > 1.0:
        raise GelatinaError(f"{what}: restitution = {value!r} is invalid: use a number between 0 and 1")
    return e


def _constant_or_keyframes(
    value: ArrayLike | None,
    keyframes: Sequence[tuple[float, ArrayLike]] | None,
    what: str,
    value_name: str,
    keys_name: str,
) -> list[tuple[float, list[float]]]:
    """Exactly one of a constant 3-vector and keyframes, as keyframes (a constant is one key)."""
    if (value is None) == (keyframes is None):
        raise GelatinaError(f"{what}: give either {value_name}=(x, y, z) or {keys_name}=[(t, (x, y, z)), ...]")
    if keyframes is not None:
        return _keyframes(keyframes, f"{what}: {keys_name}")
    return [(0.0, list(_vec3(value, f"{what}: {value_name}")))]  # type: ignore[arg-type]


def _coefficients(
    friction: float, static_friction: float | None, restitution: float, what: str
) -> tuple[float, float, float]:
    """A collider's (static friction, kinetic friction, restitution); static defaults to kinetic."""
    mu = _scalar(friction, f"{what}: friction")
    mu_s = mu if static_friction is None else _scalar(static_friction, f"{what}: static_friction")
    return (mu_s, mu, _restitution(restitution, what))


def _interpolation(value: str, what: str) -> str:
    if value not in INTERPOLATIONS:
        raise GelatinaError(f"{what}: interpolation = {value!r} is invalid: use 'linear' or 'smooth'")
    return value


def _regions(
    mesh: TetMesh,
    material: Material | Mapping[str, Material],
    regions: ArrayLike | str | Mapping[str, Selection] | None,
    body: str,
) -> tuple[dict[str, Material], NDArray[np.int64]]:
    """The body's materials by name and each tet's index into them."""
    if isinstance(material, Material):
        if regions is not None:
            raise GelatinaError(f"body '{body}': regions need materials by name, e.g. {{'soft': m1, 'hard': m2}}")
        return {body: material}, np.zeros(mesh.tet_count, np.int64)
    if not isinstance(material, Mapping) or not material:
        raise GelatinaError(
            f"body '{body}': add_body needs a gelatina.Material or a mapping name → Material; got {material!r}"
        )
    for key, m in material.items():
        if not isinstance(m, Material):
            raise GelatinaError(f"body '{body}': material '{key}' is a {type(m).__name__}, not a gelatina.Material")
    names = [str(k) for k in material]
    if regions is None:
        if len(names) == 1:
            return {names[0]: next(iter(material.values()))}, np.zeros(mesh.tet_count, np.int64)
        raise GelatinaError(
            f"body '{body}': {len(names)} materials need regions=: a per-tet array of their names or the name "
            f"of a cell tag of the mesh ({', '.join(map(repr, mesh.cell_data)) or 'the mesh has none'})"
        )
    if isinstance(regions, Mapping):
        # Every tet starts with the first material; each selection, in order, gives the tets
        # whose centroids it holds its region's material.
        centroids = mesh.vertices[mesh.tets].mean(axis=1)
        tolerance = 1e-9 * float(np.ptp(mesh.vertices, axis=0).max())
        labels = [names[0]] * mesh.tet_count
        for label, sel in regions.items():
            if not isinstance(sel, BoxSelection | PlaneSideSelection):
                raise GelatinaError(
                    f"body '{body}': region '{label}' must be a box or plane_side selection of tets (by centroid); "
                    f"got {sel!r}"
                )
            for tet in np.flatnonzero(sel.contains(centroids, tolerance)).tolist():
                labels[tet] = str(label)
    elif isinstance(regions, str):
        if regions not in mesh.cell_data:
            tags = ", ".join(map(repr, mesh.cell_data)) or "none"
            raise GelatinaError(f"body '{body}': the mesh has no cell tag '{regions}'; its cell tags are {tags}")
        labels = [mesh.tag_names.get(int(t), str(int(t))) for t in mesh.cell_data[regions]]
    else:
        a = np.asarray(regions)
        if a.shape != (mesh.tet_count,):
            raise GelatinaError(f"body '{body}': regions has shape {a.shape}; give one per tet ({mesh.tet_count},)")
        labels = [str(int(x)) if isinstance(x, np.integer) else str(x) for x in a.tolist()]
    index = {n: i for i, n in enumerate(names)}
    tet_material = np.empty(mesh.tet_count, np.int64)
    for tet, label in enumerate(labels):
        if label not in index:
            raise GelatinaError(
                f"body '{body}': tet {tet} is in region '{label}', which has no material; materials are "
                f"{', '.join(map(repr, names))}"
            )
        tet_material[tet] = index[label]
    return {n: material[n] for n in names}, tet_material


def _render_surface(
    mesh: TetMesh, given: TriangleSurface | tuple[ArrayLike, ArrayLike] | str | Path | bool | None, body: str
) -> tuple[Embedding | None, TriangleSurface | None]:
    """The body's render surface embedded in its rest mesh (None: its simulation surface), and
    that surface in the mesh's own coordinates."""
    if given is False:
        return None, None
    if given is None or given is True:
        if mesh.source_surface is None:
            if given is True:
                raise GelatinaError(f"body '{body}': render_surface=True needs a mesh tetrahedralized from a surface")
            return None, None
        given = mesh.source_surface
    if isinstance(given, str | Path):
        given = read_surface(given)
    try:
        embedding = embed(mesh, given)
    except GelatinaError as e:
        raise GelatinaError(f"body '{body}': render surface: {e}") from None
    if not isinstance(given, TriangleSurface):
        given = TriangleSurface(np.asarray(given[0], dtype=np.float64), np.asarray(given[1], dtype=np.int64))
    return embedding, given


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
        self,
        gravity: ArrayLike = (0.0, 0.0, -9.81),
        *,
        mass: str = MASS_KINDS[0],
        mass_solver: str = MASS_SOLVERS[0],
        collision: CollisionParameters | None = None,
        contact: ContactResponse | None = None,
    ) -> None:
        self.gravity = _vec3(gravity, "gravity")
        if mass not in MASS_KINDS:
            raise GelatinaError(f"mass = {mass!r} is invalid: use {' or '.join(map(repr, MASS_KINDS))}")
        self.mass = mass
        if mass_solver not in MASS_SOLVERS:
            raise GelatinaError(
                f"mass_solver = {mass_solver!r} is invalid: use one of {', '.join(map(repr, MASS_SOLVERS))}"
            )
        #: How the consistent mass is solved: "auto" (by size), "cholesky" or "chebyshev".
        self.mass_solver = mass_solver
        if collision is not None and not isinstance(collision, CollisionParameters):
            raise GelatinaError(f"collision must be a gelatina.CollisionParameters; got {collision!r}")
        #: How far apart surfaces are kept and when they touch (fractions of the scene's size).
        self.collision = collision or CollisionParameters()
        if contact is not None and not isinstance(contact, ContactResponse):
            raise GelatinaError(f"contact must be a gelatina.ContactResponse; got {contact!r}")
        #: How contacts respond (solver sweeps, bounce and stick speeds, friction rates).
        self.contact = contact or ContactResponse()
        self.bodies: list[Body] = []
        #: Named vertex selections: name -> (body name, local indices).
        self.selections: dict[str, tuple[str, NDArray[np.int64]]] = {}
        #: Constraints as given to the engine (global vertex indices).
        self.constraints: list[ConstraintSpec] = []
        #: Prescribed motions (global vertex indices).
        self.prescriptions: list[PrescriptionSpec] = []
        #: Resistance of the medium.
        self.drag = DragSpec()
        self.point_forces: list[PointForceSpec] = []
        self.impulses: list[ImpulseSpec] = []
        self.springs: list[SpringSpec] = []
        self.force_callbacks: list[ForceCallback] = []
        #: Triangle-mesh obstacles, placed.
        self.obstacles: list[ObstacleSpec] = []
        #: Body pairs (index a ≤ b) that do not collide with each other; (a, a): no self-collision.
        self.no_collisions: list[tuple[int, int]] = []
        #: Plane colliders.
        self.planes: list[PlaneColliderSpec] = []
        #: Drift stabilization of hard constraints.
        self.stabilization = StabilizationSpec(BAUMGARTE_FREQUENCY, BAUMGARTE_DAMPING_RATIO)
        #: The TOML text this scene came from, stored in recordings.
        self.source_text: str | None = None
        #: How :meth:`simulate` runs by default: the engine's defaults, or a scene file's
        #: [simulation] table.
        self.settings = RunSettings()

    def add_body(
        self,
        mesh: TetMesh,
        material: Material | Mapping[str, Material],
        *,
        name: str | None = None,
        position: ArrayLike = (0.0, 0.0, 0.0),
        rotation: ArrayLike | None = None,
        velocity: ArrayLike = (0.0, 0.0, 0.0),
        angular_velocity: ArrayLike = (0.0, 0.0, 0.0),
        friction: float | None = None,
        restitution: float | None = None,
        collide: bool = True,
        impact: str = "vertex",
        regions: ArrayLike | str | Mapping[str, Selection] | None = None,
        render_surface: TriangleSurface | tuple[ArrayLike, ArrayLike] | str | Path | bool | None = None,
    ) -> Body:
        """Adds a body.

        ``material`` is a :class:`Material`, or a mapping name → Material for a body whose tets
        take materials by region: ``regions`` is then a per-tet array of those names (or of
        integer tags), or the name of one of the mesh's cell tags (``mesh.cell_data``, e.g.
        ``"gmsh:physical"``, whose values name the materials through gmsh's physical names or
        as decimal strings), or a mapping name → box or plane-side selection (every tet starts
        with the first material; each selection, in order, gives the tets whose centroids it
        holds, in the mesh's own coordinates, its material).

        ``render_surface`` is a detailed surface the tets carry and the viewer and exporters
        show: (vertices, faces) or a file, in the mesh's own coordinates (before ``position``
        and ``rotation``). A mesh tetrahedralized from a surface renders that surface by
        default; ``render_surface=False`` shows the simulation surface instead.

        The mesh is rotated about its own origin (Euler angles in degrees about x, y, z, or a
        3×3 matrix), then translated by ``position`` [m]. ``velocity`` [m/s] and
        ``angular_velocity`` [rad/s, about the body's centre of mass] set the initial motion.
        ``friction`` and ``restitution`` are the body's own contact coefficients (combined with
        each collider's: friction by geometric mean, restitution by the larger; by default the
        collider's are used; between two bodies, the default friction is 0.5 and restitution 0);
        ``collide=False`` lets it pass through colliders and other bodies. Bodies collide with
        each other and with themselves (see :meth:`disable_collision`).

        ``impact`` says how impacts act on the body. ``"vertex"`` (the paper's, the default):
        impulses on the touching vertices through the mass matrix; the rest of the body runs on
        into them and springs back, as a soft body does, so a dropped body bounces higher than
        restitution alone says (and bounces a little even with restitution 0). ``"rigid"``: the
        impulses act on the body's rigid motion (its momentum and angular momentum), leaving its
        deformation as it was; a stiff body then bounces to e² of its drop height. Rigid
        impacts need a free body (no pinned or prescribed vertex); they apply against colliders
        and other rigid-impact bodies, and vertex impulses take the other contacts.
        """
        if not isinstance(mesh, TetMesh):
            raise GelatinaError(f"add_body needs a gelatina.mesh.TetMesh; got {type(mesh).__name__}")
        name = name if name is not None else f"body{len(self.bodies)}"
        materials, tet_material = _regions(mesh, material, regions, name)
        if impact not in IMPACTS:
            valid = ", ".join(map(repr, IMPACTS))
            raise GelatinaError(f"body '{name}': impact = {impact!r} is invalid: use one of {valid}")
        if any(b.name == name for b in self.bodies):
            raise GelatinaError(f"a body named '{name}' already exists; body names must be unique")
        r = rotation_matrix(rotation)
        offset = _vec3(position, "position")
        placed = mesh.transformed(r, offset)
        render, render_source = _render_surface(mesh, render_surface, name)
        euler = None if rotation is None else np.asarray(rotation, dtype=np.float64)
        placement = (
            (dict(mesh.primitive), offset, None if euler is None else _vec3(euler, "rotation"))
            if mesh.primitive is not None and (euler is None or euler.shape == (3,))
            else None
        )
        body = Body(
            len(self.bodies),
            name,
            placed,
            next(iter(materials.values())),
            _vec3(velocity, "velocity"),
            _vec3(angular_velocity, "angular_velocity"),
            collide=bool(collide),
            friction=None if friction is None else _scalar(friction, f"body '{name}': friction"),
            restitution=None if restitution is None else _restitution(restitution, f"body '{name}'"),
            impact=impact,
            materials=materials,
            tet_material=tet_material,
            render=render,
            placement=placement,
            render_source=render_source,
            render_placed=None if render_source is None else render_source.transformed(r, offset),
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

    def _body(self, body: Body | str) -> Body:
        if isinstance(body, Body):
            if body.index >= len(self.bodies) or self.bodies[body.index] is not body:
                raise GelatinaError(f"body '{body.name}' does not belong to this scene")
            return body
        if isinstance(body, str):
            return self.body(body)
        raise GelatinaError(f"expected a body or a body name; got {body!r}")

    def _offset(self, b: Body) -> int:
        return sum(x.mesh.vertex_count for x in self.bodies[: b.index])

    def vertices(self, body: Body | str, vertices: Vertices, what: str = "selection") -> NDArray[np.int64]:
        """Resolves a selection to local vertex indices of `body` (sorted, unique); one that
        matches no vertex is an error naming it."""
        b = self._body(body)
        if isinstance(vertices, str):
            if vertices not in self.selections:
                known = ", ".join(map(repr, self.selections)) or "none"
                raise GelatinaError(f"{what}: no selection named '{vertices}'; named selections are {known}")
            owner, idx = self.selections[vertices]
            if owner != b.name:
                raise GelatinaError(f"{what}: selection '{vertices}' is of body '{owner}', not '{b.name}'")
            return idx
        sel: Selection
        if isinstance(vertices, IndexSelection | BoxSelection | PlaneSideSelection | NearestSelection):
            sel = vertices
        else:
            try:
                # (`indices` converts to int64 itself, and names an index beyond it.)
                sel = indices([vertices] if isinstance(vertices, int) else vertices)
            except GelatinaError as e:
                raise GelatinaError(f"{what} of body '{b.name}': {e}") from None
            except (TypeError, ValueError):
                raise GelatinaError(
                    f"{what}: expected vertex indices, a selection or a selection name; got {vertices!r}"
                ) from None
        try:
            idx = sel.resolve(b.mesh)
        except GelatinaError as e:
            raise GelatinaError(f"{what} of body '{b.name}': {e}") from None
        if idx.size == 0:
            raise GelatinaError(f"{what} ({sel.describe()}) matches no vertex of body '{b.name}'")
        return idx

    def _vertex(self, body: Body | str, vertex: Vertices, what: str) -> int:
        idx = self.vertices(body, vertex, what)
        if idx.size != 1:
            raise GelatinaError(f"{what} must be one vertex; the selection matches {idx.size}")
        return int(idx[0])

    def _global(self, b: Body, local: NDArray[np.int64] | int) -> list[int]:
        return [int(i) + self._offset(b) for i in np.atleast_1d(local)]

    def select(self, name: str, body: Body | str, vertices: Vertices) -> NDArray[np.int64]:
        """Names a vertex selection of `body` so that later calls (and scene files) can use the
        name; returns the local indices it matches."""
        if not isinstance(name, str) or not name:
            raise GelatinaError(f"a selection name must be a non-empty string; got {name!r}")
        if name in self.selections:
            raise GelatinaError(f"a selection named '{name}' already exists")
        b = self._body(body)
        idx = self.vertices(b, vertices, f"selection '{name}'")
        self.selections[name] = (b.name, idx)
        return idx

    def pin(self, body: Body | str, vertices: Vertices) -> None:
        """Holds the given vertices of `body` (indices local to the body, or a selection) fixed
        for the whole run."""
        b = self._body(body)
        idx = self.vertices(b, vertices, "pin")
        # A set union, not a membership test per vertex: linear on large bodies.
        b.pinned = sorted(set(b.pinned).union(int(v) for v in idx))

    def _name(self, kind: str, name: str | None) -> str:
        """The constraint's name: the user's, which must be new, or the first free "KIND k"."""
        taken = {c.name: (k, c.KIND) for k, c in enumerate(self.constraints)}
        if name is None:
            k = 0
            while f"{kind} {k}" in taken or any(n.startswith(f"{kind} {k}/") for n in taken):
                k += 1
            return f"{kind} {k}"
        clash = next((n for n in taken if n == name or n.startswith(name + "/")), None)
        if clash is not None:
            index, other = taken[clash]
            raise GelatinaError(
                f"a {kind} cannot be named '{name}': constraint {index} ({other}) is already named '{clash}'; "
                "constraint names must be unique"
            )
        return name

    def _add_constraint(self, spec: ConstraintSpec) -> str:
        self.constraints.append(spec)
        return spec.name

    def _coincident(self, b: Body, point: NDArray[np.float64], what: str) -> int:
        extent = float(np.linalg.norm(np.ptp(np.vstack([x.mesh.vertices for x in self.bodies]), axis=0)))
        d = np.linalg.norm(b.mesh.vertices - point, axis=1)
        k = int(np.argmin(d))
        if d[k] > COINCIDENT_RELATIVE * extent:
            raise GelatinaError(
                f"{what}: body '{b.name}' has no vertex at {point.tolist()} "
                f"(the nearest, vertex {k}, is {d[k]:.3g} m away)"
            )
        return k

    def joint(
        self,
        body_a: Body | str,
        vertex_a: Vertices,
        body_b: Body | str,
        vertex_b: Vertices | None = None,
        *,
        name: str | None = None,
        compliance: float = 0.0,
    ) -> str:
        """Joins vertex `vertex_a` of `body_a` to `vertex_b` of `body_b`: the two coincide for the
        whole run (a ball joint). Without `vertex_b`, the vertex of `body_b` at the same place is
        used. ``compliance`` [m/N] > 0 makes it a stiff spring instead. Returns its name."""
        a, b = self._body(body_a), self._body(body_b)
        name = self._name("joint", name)
        va = self._vertex(a, vertex_a, f"joint '{name}': vertex_a")
        vb = (
            self._coincident(b, a.mesh.vertices[va], f"joint '{name}'")
            if vertex_b is None
            else self._vertex(b, vertex_b, f"joint '{name}': vertex_b")
        )
        ga, gb = self._global(a, va)[0], self._global(b, vb)[0]
        return self._add_constraint(JointSpec(name, ga, gb, _scalar(compliance, f"constraint '{name}': compliance")))

    def attach(
        self,
        body: Body | str,
        vertex: Vertices,
        host_body: Body | str,
        host_tet: int,
        barycentric: ArrayLike | None = None,
        *,
        name: str | None = None,
        compliance: float = 0.0,
    ) -> str:
        """Holds `vertex` of `body` at barycentric coordinates (4, summing to 1) inside tet
        `host_tet` of `host_body`; without them, at the vertex's current place in that tet."""
        b, h = self._body(body), self._body(host_body)
        name = self._name("attach", name)
        v = self._vertex(b, vertex, f"attach '{name}': vertex")
        if not 0 <= int(host_tet) < h.mesh.tet_count:
            raise GelatinaError(
                f"attach '{name}': body '{h.name}' has {h.mesh.tet_count} tets (valid 0..{h.mesh.tet_count - 1}); "
                f"there is no tet {host_tet}"
            )
        corners = h.mesh.tets[int(host_tet)]
        if barycentric is None:
            p = h.mesh.vertices[corners]
            w123 = np.linalg.solve((p[1:] - p[0]).T, b.mesh.vertices[v] - p[0])
            w = np.concatenate([[1.0 - w123.sum()], w123])
        else:
            w = np.asarray(barycentric, dtype=np.float64)
            if w.shape != (4,) or not np.all(np.isfinite(w)) or abs(w.sum() - 1.0) > 1e-9:
                raise GelatinaError(
                    f"attach '{name}': barycentric must be 4 finite numbers summing to 1; got {barycentric!r}"
                )
        host = self._global(h, corners.astype(np.int64))
        return self._add_constraint(
            AttachSpec(
                name,
                self._global(b, v)[0],
                (host[0], host[1], host[2], host[3]),
                (float(w[0]), float(w[1]), float(w[2]), float(w[3])),
                _scalar(compliance, f"constraint '{name}': compliance"),
            )
        )

    def slide(
        self,
        body: Body | str,
        vertices: Vertices,
        *,
        plane: tuple[ArrayLike, ArrayLike] | None = None,
        line: tuple[ArrayLike, ArrayLike] | None = None,
        name: str | None = None,
        compliance: float = 0.0,
    ) -> list[str]:
        """Keeps each of `vertices` on a plane ``(point, normal)`` or a line ``(point,
        direction)``; the vertices must start on it. One constraint per vertex, named
        ``"NAME/v<index>"``; returns the names."""
        b = self._body(body)
        if (plane is None) == (line is None):
            raise GelatinaError("slide needs exactly one of plane=(point, normal) or line=(point, direction)")
        kind = "plane" if plane is not None else "line"
        point, direction = plane if plane is not None else line  # type: ignore[misc]
        base = self._name("slide", name)
        p = _vec3(point, f"slide '{base}': {kind} point")
        d = np.asarray(_vec3(direction, f"slide '{base}': {kind} {'normal' if kind == 'plane' else 'direction'}"))
        if not np.linalg.norm(d) > 0:
            raise GelatinaError(f"slide '{base}': the {kind}'s {'normal' if kind == 'plane' else 'direction'} is zero")
        d = np.asarray(unit_vector(d))
        names = []
        for v in self.vertices(b, vertices, f"slide '{base}'"):
            vertex, where = self._global(b, int(v))[0], f"{base}/v{int(v)}"
            stiffness = _scalar(compliance, f"constraint '{where}': compliance")
            direction = (float(d[0]), float(d[1]), float(d[2]))
            spec: ConstraintSpec = (
                PlaneSpec(where, vertex, p, direction, stiffness)
                if kind == "plane"
                else LineSpec(where, vertex, p, direction, stiffness)
            )
            names.append(self._add_constraint(spec))
        return names

    def distance(
        self,
        body_a: Body | str,
        vertex_a: Vertices,
        body_b: Body | str,
        vertex_b: Vertices,
        *,
        name: str | None = None,
        compliance: float = 0.0,
    ) -> str:
        """Keeps the current distance between two vertices (a rigid massless rod)."""
        a, b = self._body(body_a), self._body(body_b)
        name = self._name("distance", name)
        va = self._vertex(a, vertex_a, f"distance '{name}': vertex_a")
        vb = self._vertex(b, vertex_b, f"distance '{name}': vertex_b")
        ga, gb = self._global(a, va)[0], self._global(b, vb)[0]
        return self._add_constraint(DistanceSpec(name, ga, gb, _scalar(compliance, f"constraint '{name}': compliance")))

    def prescribe(
        self,
        body: Body | str,
        vertices: Vertices,
        keyframes: Sequence[tuple[float, ArrayLike]] | None = None,
        *,
        interpolation: str = "linear",
        rotation: tuple[ArrayLike, ArrayLike, Sequence[tuple[float, float]]] | None = None,
    ) -> None:
        """Moves `vertices` along a path, exactly (they are eliminated like pins and their
        reaction forces are recorded). ``keyframes`` [(t [s], displacement (x, y, z) [m]), ...]
        from the rest position; ``rotation=(pivot, axis, [(t, angle [degrees]), ...])`` adds a
        rotation about ``axis`` through ``pivot`` (applied before the displacement), making the
        motion rigid. Outside the keys the motion holds still."""
        b = self._body(body)
        what = f"prescription {len(self.prescriptions)}"
        idx = self.vertices(b, vertices, what)
        interpolation = _interpolation(interpolation, what)
        translation = _keyframes(keyframes if keyframes is not None else [(0.0, (0.0, 0.0, 0.0))], f"{what}: keyframes")
        rot = None
        if rotation is not None:
            try:
                pivot, axis, angles = rotation
            except (TypeError, ValueError):
                raise GelatinaError(f"{what}: rotation must be (pivot, axis, [(t, degrees), ...])") from None
            keys = _keyframes([(t, (a, 0.0, 0.0)) for t, a in angles], f"{what}: rotation keyframes")
            rot = RotationSpec(
                _vec3(pivot, f"{what}: pivot"),
                _vec3(axis, f"{what}: axis"),
                tuple((t, math.radians(v[0])) for t, v in keys),
                tuple((t, v[0]) for t, v in keys),
            )
        self.prescriptions.append(
            PrescriptionSpec(what, tuple(self._global(b, idx)), _keys(translation), interpolation, rot)
        )

    def add_drag(
        self,
        linear: float | None = None,
        *,
        quadratic: float | None = None,
        medium_density: float | None = None,
        wind: ArrayLike | None = None,
    ) -> None:
        """Resistance of the medium, which moves at ``wind`` [m/s]. ``linear=c`` [1/s] gives the
        force −c·m_i·(v_i − wind) on every vertex (m_i its lumped mass): terminal speed g/c.
        ``quadratic=C_d`` with ``medium_density=ρ`` [kg/m³] pushes each surface triangle moving
        into the medium with ½ρC_d·A·v_n² against its normal. Later calls change only what they give."""
        lin, quad, rho, w = self.drag.linear, self.drag.quadratic, self.drag.medium_density, self.drag.wind
        lin = _scalar(linear, "linear drag") if linear is not None else lin
        quad = _scalar(quadratic, "quadratic drag") if quadratic is not None else quad
        rho = _scalar(medium_density, "medium density") if medium_density is not None else rho
        w = _vec3(wind, "wind") if wind is not None else w
        if quad > 0 and rho == 0:
            raise GelatinaError("quadratic drag needs medium_density (for air, about 1.2 kg/m³)")
        self.drag = DragSpec(lin, quad, rho, w)

    def add_force(
        self,
        body: Body | str,
        vertices: Vertices,
        force: ArrayLike | None = None,
        *,
        keyframes: Sequence[tuple[float, ArrayLike]] | None = None,
        impulse_at: float | None = None,
        interpolation: str = "linear",
    ) -> None:
        """A force [N] on each of `vertices`: constant ``force``, or keyframed
        ``[(t, (fx, fy, fz)), ...]``; with ``impulse_at=t`` [s], ``force`` is instead an impulse
        [N·s] on each vertex at that instant."""
        b = self._body(body)
        what = f"force {len(self.point_forces) + len(self.impulses)}"
        g = self._global(b, self.vertices(b, vertices, what))
        if impulse_at is not None:
            if force is None or keyframes is not None:
                raise GelatinaError(f"{what}: an impulse needs force=(Jx, Jy, Jz) [N·s] and no keyframes")
            self.impulses.append(
                ImpulseSpec(tuple(g), _vec3(force, f"{what}: impulse"), _scalar(impulse_at, f"{what}: impulse_at"))
            )
            return
        keys = _constant_or_keyframes(force, keyframes, what, "force", "keyframes")
        self.point_forces.append(PointForceSpec(tuple(g), _keys(keys), _interpolation(interpolation, what)))

    def add_spring(
        self,
        body: Body | str,
        vertex: Vertices,
        anchor: ArrayLike | None = None,
        *,
        stiffness: float,
        damping: float = 0.0,
        anchor_keyframes: Sequence[tuple[float, ArrayLike]] | None = None,
        interpolation: str = "linear",
    ) -> None:
        """A spring [N/m] with damper [N·s/m] from `vertex` to a fixed ``anchor`` [m] or one that
        moves through ``anchor_keyframes`` [(t, (x, y, z)), ...] — interactive dragging."""
        b = self._body(body)
        what = f"spring {len(self.springs)}"
        v = self._vertex(b, vertex, f"{what}: vertex")
        keys = _constant_or_keyframes(anchor, anchor_keyframes, what, "anchor", "anchor_keyframes")
        self.springs.append(
            SpringSpec(
                self._global(b, v)[0],
                _keys(keys),
                _scalar(stiffness, f"{what}: stiffness"),
                _scalar(damping, f"{what}: damping"),
                _interpolation(interpolation, what),
            )
        )

    def add_plane(
        self,
        point: ArrayLike = (0.0, 0.0, 0.0),
        normal: ArrayLike = (0.0, 0.0, 1.0),
        *,
        friction: float = 0.5,
        static_friction: float | None = None,
        restitution: float = 0.0,
    ) -> int:
        """Adds an infinite static plane through ``point`` [m]; bodies stay on the side
        ``normal`` points to. ``friction`` is the kinetic Coulomb coefficient (``static_friction``
        defaults to it), ``restitution`` the coefficient of restitution in [0, 1]. Returns its
        index."""
        k = len(self.planes)
        p, n = _vec3(point, f"plane {k}: point"), np.asarray(_vec3(normal, f"plane {k}: normal"))
        if not np.linalg.norm(n) > 0:
            raise GelatinaError(f"plane {k}: the normal must be a non-zero vector")
        coefficients = _coefficients(friction, static_friction, restitution, f"plane {k}")
        self.planes.append(PlaneColliderSpec(p, unit_vector(n), ColliderMaterial(*coefficients)))
        return k

    def add_obstacle(
        self,
        mesh: str | Path | tuple[ArrayLike, ArrayLike],
        *,
        position: ArrayLike = (0.0, 0.0, 0.0),
        rotation: ArrayLike | None = None,
        scale: float = 1.0,
        friction: float = 0.5,
        static_friction: float | None = None,
        restitution: float = 0.0,
    ) -> int:
        """Adds a fixed triangle mesh that bodies collide with: a file meshio reads (.obj, .ply,
        .stl, …) or (vertices (n, 3), triangles (m, 3)); scaled, rotated (Euler degrees, as
        add_body) and moved. Its triangles' normals (right-hand rule) must point to the free
        side. Body vertices collide with its faces, and its vertices and convex edges with the
        bodies' faces and edges: by continuous detection and impulses under the explicit
        integrators (a soft body pressed hard onto a sharp feature can still end up pierced by
        about a millimetre), by the barrier under the implicit ones (never pierced; see
        docs/physics.md §9.5). Returns its index."""
        k = len(self.obstacles)
        what = f"obstacle {k}"
        if isinstance(mesh, str | Path):
            vertices, faces = _read_triangles(Path(mesh), what)
        else:
            try:
                vertices, faces = np.asarray(mesh[0], dtype=np.float64), np.asarray(mesh[1], dtype=np.int64)
            except (TypeError, ValueError, IndexError):
                raise GelatinaError(f"{what}: give a mesh file or (vertices (n, 3), triangles (m, 3))") from None
        if vertices.ndim != 2 or vertices.shape[1] != 3 or faces.ndim != 2 or faces.shape[1] != 3 or not len(faces):
            raise GelatinaError(f"{what}: needs vertices (n, 3) and at least one triangle (m, 3)")
        s = _scalar(scale, f"{what}: scale")
        placed = (vertices * s) @ rotation_matrix(rotation).T + np.asarray(_vec3(position, f"{what}: position"))
        coefficients = _coefficients(friction, static_friction, restitution, what)
        self.obstacles.append(ObstacleSpec(placed, faces, ColliderMaterial(*coefficients)))
        return k

    def disable_collision(self, a: Body | str, b: Body | str | None = None) -> None:
        """Switches off collisions between bodies ``a`` and ``b``, or, with ``b`` left out (or the
        same body), ``a``'s collisions with itself. Bodies held together by a joint, attachment
        or distance constraint never collide with each other; ``add_body(collide=False)`` takes
        a body out of every collision."""
        ba = self._body(a)
        bb = ba if b is None else self._body(b)
        pair = (min(ba.index, bb.index), max(ba.index, bb.index))
        if pair not in self.no_collisions:
            self.no_collisions.append(pair)

    def add_force_callback(self, fn: ForceCallback) -> None:
        """Adds forces computed by ``fn(t, x, v) -> (n, 3)`` [N] for all n vertices of the scene
        (global order), called at every evaluation of the equations of motion — the slow path
        (about a thousand times per simulated second): prefer the built-in forces where they do.
        An exception in ``fn`` stops the run and is raised with the time it happened."""
        if not callable(fn):
            raise GelatinaError(f"add_force_callback needs a callable f(t, x, v); got {fn!r}")
        self.force_callbacks.append(fn)

    def constraint_stabilization(
        self, frequency: float = BAUMGARTE_FREQUENCY, damping_ratio: float = BAUMGARTE_DAMPING_RATIO
    ) -> None:
        """Baumgarte stabilization of hard constraints: drift h obeys ḧ + 2ζω ḣ + ω² h = 0, with
        ω = ``frequency`` [rad/s] and ζ = ``damping_ratio``. Higher ω holds tighter but needs
        smaller steps (keep ω·step ≲ 1)."""
        self.stabilization = StabilizationSpec(_scalar(frequency, "frequency"), _scalar(damping_ratio, "damping_ratio"))

    def build(self) -> Model:
        """Finalizes the scene into a read-only :class:`Model` (mass matrix factorized once)."""
        if not self.bodies:
            raise GelatinaError("the scene has no bodies; add one with scene.add_body(...)")
        spec = ModelSpec(
            bodies=tuple(
                BodySpec(
                    b.name,
                    b.mesh.vertices,
                    b.mesh.tets,
                    b.material._core,
                    tuple(m._core for m in b.materials.values()) if len(b.materials) > 1 else (),
                    b.tet_material if len(b.materials) > 1 else None,
                    b.velocity,
                    b.angular_velocity,
                    tuple(b.pinned),
                    b.collide,
                    b.friction,
                    b.restitution,
                    b.impact,
                )
                for b in self.bodies
            ),
            gravity=self.gravity,
            mass=self.mass,
            mass_solver=self.mass_solver,
            collision=self.collision.as_tuple(),
            contact=self.contact,
            prescriptions=tuple(self.prescriptions),
            constraints=tuple(self.constraints),
            stabilization=self.stabilization,
            drag=self.drag,
            point_forces=tuple(self.point_forces),
            impulses=tuple(self.impulses),
            springs=tuple(self.springs),
            callbacks=tuple(self.force_callbacks),
            planes=tuple(self.planes),
            obstacles=tuple(self.obstacles),
            no_collisions=tuple(self.no_collisions),
        )
        core = _core.Model(spec)
        return Model(core, spec)

    def simulate(
        self,
        duration: float | None = None,
        fps: float | None = None,
        *,
        integrator: str | None = None,
        rtol: float | None = None,
        atol: float | None = None,
        max_step: float | None = None,
        fixed_step: float | None = None,
        output: str | Path | None = None,
        overwrite: bool | None = None,
        store_velocities: bool | None = None,
        store_energy_density: bool | None = None,
        newton_tolerance: float | None = None,
        newton_max_iterations: int | None = None,
        linear_solver: str | None = None,
        static: bool | None = None,
        settings: RunSettings | None = None,
        progress: Progress | bool | None = None,
        model: Model | None = None,
        resume: str | Path | None = None,
    ) -> Recording:
        """Runs the scene and returns the recording. It runs with ``settings`` (default: the
        scene's :attr:`settings`, that is a scene file's [simulation] table or the engine's
        defaults), with each keyword given here replacing that field. With an ``output``, the
        recording is written frame by frame to that HDF5 file (a killed run keeps every frame
        written so far); an existing file there is refused unless ``overwrite=True``, and so is a
        file another run is writing. Ctrl-C or SIGTERM stops the run after the frame in progress
        (the file closed, marked interrupted) with :class:`gelatina.interruption.RunInterrupted`,
        a ``KeyboardInterrupt``; a second one stops at once. ``store_velocities`` and
        ``store_energy_density`` (per-tet strain energy density, float32) add those series. The
        implicit integrators (``implicit-euler``, ``bdf2``, ``tr-bdf2``) take ``newton_tolerance``,
        ``newton_max_iterations`` and ``linear_solver``; ``static=True`` solves for the equilibrium instead (see
        :meth:`solve_static`).

        ``resume="out.h5"`` (the output) goes on with a run that was killed or interrupted there,
        from its last checkpoint (after its last whole frame, or close to it), and finishes the same
        recording, bit for bit as the uninterrupted run; it is refused, saying why, for a file of
        another scene, other settings or another gelatina. A complete recording there is returned
        as it is, and a missing one is started, so a job may always pass ``resume``.

        ``progress`` is a callable ``(frame, frame_count, t, stats)`` called after each frame, or
        False for none; by default (None or True) a run shows its progress in a Jupyter
        notebook's cell and in a terminal (on standard error), and nothing when its output goes
        elsewhere."""
        from contextlib import nullcontext

        from gelatina.progress import automatic
        from gelatina.simulate import run

        if resume is not None:
            if output is not None and Path(output) != Path(resume):
                raise GelatinaError(
                    f"resume = {resume} and output = {output} differ: a resumed run goes on in its file"
                )
            output = resume
        base = settings if settings is not None else self.settings
        run_settings = base.replace(
            duration=duration,
            fps=fps,
            integrator=integrator,
            rtol=rtol,
            atol=atol,
            max_step=max_step,
            fixed_step=fixed_step,
            output=None if output is None else str(output),
            overwrite=overwrite,
            store_velocities=store_velocities,
            store_energy_density=store_energy_density,
            newton_tolerance=newton_tolerance,
            newton_max_iterations=newton_max_iterations,
            linear_solver=linear_solver,
            static=static,
        )
        wanted = progress is None or progress is True
        shown = automatic(float(run_settings.duration)) if wanted and not run_settings.static else None
        with shown if shown is not None else nullcontext():
            report = shown if shown is not None else (None if isinstance(progress, bool) else progress)
            return run(self, model or self.build(), run_settings, progress=report, resume=resume is not None)

    def _repr_html_(self) -> str:
        from gelatina.notebook import scene_html

        return scene_html(self)

    def solve_static(
        self,
        *,
        output: str | Path | None = None,
        overwrite: bool | None = None,
        newton_tolerance: float | None = None,
        newton_max_iterations: int | None = None,
        linear_solver: str | None = None,
        settings: RunSettings | None = None,
        model: Model | None = None,
    ) -> Recording:
        """The scene's static equilibrium under its loads (gravity, point forces, springs, the
        plane colliders), by Newton's method on the potential energy with load stepping when the
        full load fails, as a one-frame recording that the viewer and exporters read: its
        positions, the reactions at pinned and prescribed vertices (``rec.reactions[0]``), and in
        ``rec.stats`` the largest force imbalance left (``residual`` [N], beside ``load_scale``,
        the largest load on a vertex), ``load_steps`` and ``newton_iterations``."""
        from gelatina.simulate import run_static

        base = settings if settings is not None else self.settings
        run_settings = base.replace(
            output=None if output is None else str(output),
            overwrite=overwrite,
            newton_tolerance=newton_tolerance,
            newton_max_iterations=newton_max_iterations,
            linear_solver=linear_solver,
            static=True,
        )
        return run_static(self, model or self.build(), run_settings)

    def to_toml(self, path: str | Path | None = None) -> str:
        """The scene as scene-file text, which :meth:`from_toml` reads back as this scene: the same
        model to the bit (bodies, materials as given, pins, constraints, prescribed motion, forces,
        colliders, collision and contact settings) and its :attr:`settings` as [simulation].

        Primitives are written as their call with the position and rotation given; other meshes
        (files, tetrahedralized surfaces, transformed or glued meshes) placed, inline — or, with a
        `path`, as ``.vtu`` files beside it (``STEM.BODY.vtu``), named relative to it. With a
        `path` the text is also written there. Force callbacks have no scene-file form: a scene
        with them is refused, naming them."""
        from gelatina.scene_writer import scene_text

        if path is None:
            return scene_text(self)
        target = Path(path)
        text = scene_text(self, folder=target.parent, stem=target.stem)
        target.write_text(text, encoding="utf-8")
        return text

    @classmethod
    def from_toml(cls, source: str | Path) -> Scene:
        """Reads a scene file (see ``docs/scene-format.md``): a path, or the text itself (a string
        holding a newline or ``=``, such as :meth:`to_toml` returns; relative file names in it are
        relative to the working directory)."""
        from gelatina.scene_file import load_scene, parse_scene

        if isinstance(source, str) and ("\n" in source or "=" in source):
            return parse_scene(source, Path("<text>"))
        return load_scene(Path(source))
