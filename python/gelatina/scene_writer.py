"""Writing a scene back as a scene file (:meth:`gelatina.Scene.to_toml`).

The text is a scene file that :func:`gelatina.scene_file.parse_scene` turns into the same scene:
the same model to the bit (its :mod:`fingerprint <gelatina.fingerprint>` equal), the same
settings, the same render surfaces (re-embedded, so their weights equal to rounding). Each table
is the call of the Scene method that made that part, with the values the scene holds: vertex
indices local to their body, keyframes and coefficients as given. Floats are written as Python's
shortest round-trip text, which TOML reads back as the same double.

Primitives are written as their call with the position and Euler angles given; any other mesh
(from a file, tetrahedralized, transformed, glued, or placed by a rotation matrix) is written
placed, in world coordinates: inline as ``{ vertices, tets }``, or, with a folder to write into,
as a ``.vtu`` file beside the scene (meshio writes float64 exactly). Obstacles likewise.
Python force callbacks have no scene-file form: a scene with them is refused, or written with a
comment saying what is missing where the caller allows it (recordings).
"""

from __future__ import annotations

import dataclasses
import re
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from gelatina import toml_text
from gelatina.errors import GelatinaError
from gelatina.material import Material
from gelatina.settings import CollisionParameters, ContactResponse, RunSettings
from gelatina.specs import (
    AttachSpec,
    DistanceSpec,
    DragSpec,
    JointSpec,
    LineSpec,
    PlaneSpec,
    StabilizationSpec,
)

if TYPE_CHECKING:
    from gelatina.scene import Body, Scene

__all__ = ["INCOMPLETE_MARK", "scene_document", "scene_text"]

#: The first line of a scene text written without parts a scene file cannot hold.
INCOMPLETE_MARK = "# gelatina: incomplete scene:"
#: The name a slide's vertices get: "BASE/v<local index>" (Scene.slide).
_SLIDE_NAME = re.compile(r"^(?P<base>.+)/v(?P<vertex>\d+)$")
#: Fields of RunSettings that belong to a run's invocation, not to the scene.
_NOT_WRITTEN_SETTINGS = ("output", "overwrite")


def scene_text(
    scene: Scene,
    *,
    settings: RunSettings | None = None,
    folder: Path | None = None,
    stem: str = "scene",
    allow_incomplete: bool = False,
) -> str:
    """The scene as scene-file text (see the module's notes). `settings` replaces the scene's
    own [simulation] table (a recording writes the run's). With `folder`, meshes that are not
    primitives are written there as ``{stem}.{body}.vtu`` (obstacles ``{stem}.obstacle{k}.vtu``)
    and named relative to it; otherwise they are inline. A scene with force callbacks is refused
    unless `allow_incomplete`, which writes the rest under a first line saying what is left out."""
    missing = []
    if scene.force_callbacks:
        missing.append(f"{len(scene.force_callbacks)} Python force callback(s) (scene.add_force_callback)")
    if missing and not allow_incomplete:
        raise GelatinaError(
            f"the scene cannot be written as a scene file: it has {'; '.join(missing)}, which only Python holds"
        )
    document = scene_document(scene, settings=settings, folder=folder, stem=stem)
    text = toml_text.dumps(document)
    if missing:
        text = f"{INCOMPLETE_MARK} {'; '.join(missing)} left out\n" + text
    return text


def scene_document(
    scene: Scene, *, settings: RunSettings | None = None, folder: Path | None = None, stem: str = "scene"
) -> dict[str, Any]:
    """The scene as a scene file's document (tables as dicts), without its force callbacks."""
    writer = _Writer(scene, folder, stem)
    doc: dict[str, Any] = {"scene": writer.scene_table(), "simulation": _settings_table(settings or scene.settings)}
    bodies = [writer.body_table(b) for b in scene.bodies]
    doc["materials"] = writer.materials
    doc["bodies"] = bodies
    for name, rows in writer.interactions().items():
        if rows:
            doc[name] = rows
    if scene.drag != DragSpec():
        d = scene.drag
        doc["drag"] = {
            "linear": d.linear,
            "quadratic": d.quadratic,
            "medium_density": d.medium_density,
            "wind": list(d.wind),
        }
    if scene.stabilization != StabilizationSpec(*_default_stabilization()):
        doc["constraints"] = {
            "stabilization_frequency": scene.stabilization.frequency,
            "stabilization_damping": scene.stabilization.damping_ratio,
        }
    return doc


def _default_stabilization() -> tuple[float, float]:
    from gelatina.scene import BAUMGARTE_DAMPING_RATIO, BAUMGARTE_FREQUENCY

    return (BAUMGARTE_FREQUENCY, BAUMGARTE_DAMPING_RATIO)


def _settings_table(settings: RunSettings) -> dict[str, Any]:
    """The [simulation] table: every field but where the recording goes."""
    return {k: v for k, v in _fields(settings).items() if k not in _NOT_WRITTEN_SETTINGS and v is not None}


def _fields(value: Any) -> dict[str, Any]:
    """A settings dataclass as a table, nested ones as tables, each float field as a float (an
    int given for one, such as ``fps=100``, reads back as 100.0: the same text both ways)."""
    out: dict[str, Any] = {}
    for f in dataclasses.fields(value):
        v = getattr(value, f.name)
        if dataclasses.is_dataclass(v):
            v = _fields(v)
        elif isinstance(v, int) and not isinstance(v, bool) and "float" in str(f.type):
            v = float(v)
        out[f.name] = v
    return out


def _rows(a: NDArray[Any]) -> list[list[Any]]:
    """An array's rows as lists of Python numbers (floats stay float, indices int)."""
    return [list(r) for r in a.tolist()]


class _Writer:
    """Writes one scene: its materials named once, its global vertex indices made local."""

    def __init__(self, scene: Scene, folder: Path | None, stem: str) -> None:
        self.scene, self.folder, self.stem = scene, folder, stem
        #: Material tables by name, and each written material's name by its given arguments.
        self.materials: dict[str, dict[str, Any]] = {}
        self._names: dict[tuple[tuple[str, Any], ...], str] = {}
        counts = [b.mesh.vertex_count for b in scene.bodies]
        self._starts = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)

    # -- [scene] and materials ---------------------------------------------------------------

    def scene_table(self) -> dict[str, Any]:
        s = self.scene
        table: dict[str, Any] = {"gravity": list(s.gravity), "mass": s.mass, "mass_solver": s.mass_solver}
        if s.collision != CollisionParameters():
            table["collision"] = _fields(s.collision)
        if s.contact != ContactResponse():
            table["contact"] = _fields(s.contact)
        return table

    def material_name(self, material: Material, wanted: str) -> str:
        """The table name of `material`: the one it was written under, else `wanted` (made unique)."""
        key = tuple(sorted(material.given.items()))
        if key in self._names:
            return self._names[key]
        wanted = material.name or wanted
        name, k = wanted, 2
        while name in self.materials:
            name, k = f"{wanted}_{k}", k + 1
        self._names[key] = name
        self.materials[name] = dict(material.given)
        return name

    # -- bodies ----------------------------------------------------------------------------------

    def body_table(self, b: Body) -> dict[str, Any]:
        table: dict[str, Any] = {"name": b.name}
        if len(b.materials) > 1:
            table["material"] = {region: self.material_name(m, region) for region, m in b.materials.items()}
            names = list(b.materials)
            table["regions"] = [names[i] for i in b.tet_material.tolist()]
        else:
            table["material"] = self.material_name(b.material, next(iter(b.materials), b.name))
        if b.placement is not None:
            primitive, position, rotation = b.placement
            table["mesh"] = dict(primitive)
            table["position"] = list(position)
            if rotation is not None:
                table["rotation"] = list(rotation)
        else:
            table["mesh"] = self._mesh_value(f"{b.name}", b.mesh.vertices, b.mesh.tets, "tetra")
        if b.render_source is not None:
            # A mesh written placed has its render surface written placed too.
            surface = b.render_source if b.placement is not None else b.render_placed
            assert surface is not None
            table["render_surface"] = self._surface_value(f"{b.name}.render", surface.vertices, surface.faces)
        table["velocity"] = list(b.velocity)
        table["angular_velocity"] = list(b.angular_velocity)
        if b.pinned:
            table["pin"] = [int(v) for v in b.pinned]
        if b.friction is not None:
            table["friction"] = b.friction
        if b.restitution is not None:
            table["restitution"] = b.restitution
        table["collide"] = b.collide
        table["impact"] = b.impact
        return table

    def _mesh_value(self, name: str, vertices: NDArray[np.float64], cells: NDArray[np.int64], kind: str) -> Any:
        key = "tets" if kind == "tetra" else "faces"
        if self.folder is None:
            return {"vertices": _rows(vertices), key: _rows(cells)}
        import meshio

        file = f"{self.stem}.{_file_part(name)}.vtu"
        meshio.write(self.folder / file, meshio.Mesh(np.asarray(vertices), [(kind, np.asarray(cells))]))
        return {"file": file}

    def _surface_value(self, name: str, vertices: NDArray[np.float64], faces: NDArray[np.int64]) -> Any:
        value = self._mesh_value(name, vertices, faces, "triangle")
        return value.get("file", value)

    # -- the other tables: each a Scene call with local indices ----------------------------------------

    def _local(self, vertex: int) -> tuple[str, int]:
        """(body name, local index) of a global vertex."""
        k = int(np.searchsorted(self._starts, vertex, side="right")) - 1
        return self.scene.bodies[k].name, int(vertex - self._starts[k])

    def _locals(self, vertices: tuple[int, ...] | list[int]) -> tuple[str, list[int]]:
        owners = {self._local(v)[0] for v in vertices}
        if len(owners) != 1:
            raise GelatinaError(f"vertices {list(vertices)[:8]} span bodies {sorted(owners)}; a table takes one body")
        return owners.pop(), [self._local(v)[1] for v in vertices]

    def interactions(self) -> dict[str, list[dict[str, Any]]]:
        s = self.scene
        out: dict[str, list[dict[str, Any]]] = {
            name: []
            for name in (
                "joints",
                "attachments",
                "slides",
                "distances",
                "prescribed",
                "forces",
                "springs",
                "planes",
                "obstacles",
                "no_collisions",
            )
        }
        writers: dict[type, Callable[[Any], tuple[str, dict[str, Any]]]] = {
            JointSpec: self._joint,
            AttachSpec: self._attach,
            DistanceSpec: self._distance,
        }
        for c in s.constraints:
            if isinstance(c, PlaneSpec | LineSpec):
                self._slide(c, out["slides"])
                continue
            table, entry = writers[type(c)](c)
            out[table].append(entry)
        for p in s.prescriptions:
            body, local = self._locals(p.vertices)
            row: dict[str, Any] = {
                "body": body,
                "vertices": local,
                "keyframes": _keyframes(p.translation),
                "interpolation": p.interpolation,
            }
            if p.rotation is not None:
                row["rotation"] = {
                    "pivot": list(p.rotation.pivot),
                    "axis": list(p.rotation.axis),
                    "keyframes": [[t, a] for t, a in p.rotation.degrees],
                }
            out["prescribed"].append(row)
        for f in s.point_forces:
            body, local = self._locals(f.vertices)
            out["forces"].append(
                {"body": body, "vertices": local, "keyframes": _keyframes(f.force), "interpolation": f.interpolation}
            )
        for i in s.impulses:
            body, local = self._locals(i.vertices)
            out["forces"].append({"body": body, "vertices": local, "force": list(i.impulse), "impulse_at": i.time})
        for sp in s.springs:
            body, local_vertex = self._local(sp.vertex)
            out["springs"].append(
                {
                    "body": body,
                    "vertex": local_vertex,
                    "anchor_keyframes": _keyframes(sp.anchor),
                    "stiffness": sp.stiffness,
                    "damping": sp.damping,
                    "interpolation": sp.interpolation,
                }
            )
        for pl in s.planes:
            out["planes"].append({"point": list(pl.point), "normal": list(pl.normal)} | _coefficients(pl.material))
        for k, ob in enumerate(s.obstacles):
            value = self._mesh_value(f"obstacle{k}", ob.vertices, ob.faces, "triangle")
            out["obstacles"].append(value | _coefficients(ob.material))
        for a, b in s.no_collisions:
            names = [s.bodies[a].name] if a == b else [s.bodies[a].name, s.bodies[b].name]
            out["no_collisions"].append({"bodies": names})
        return out

    def _two_vertices(self, c: JointSpec | DistanceSpec) -> dict[str, Any]:
        """A joint's or a distance's row: both hold vertices a and b with a compliance."""
        (ba, va), (bb, vb) = self._local(c.a), self._local(c.b)
        return {"name": c.name, "body_a": ba, "vertex_a": va, "body_b": bb, "vertex_b": vb, "compliance": c.compliance}

    def _joint(self, c: JointSpec) -> tuple[str, dict[str, Any]]:
        return "joints", self._two_vertices(c)

    def _distance(self, c: DistanceSpec) -> tuple[str, dict[str, Any]]:
        return "distances", self._two_vertices(c)

    def _attach(self, c: AttachSpec) -> tuple[str, dict[str, Any]]:
        body, vertex = self._local(c.vertex)
        host, corners = self._locals(list(c.host))
        hb = self.scene.body(host)
        matches = np.flatnonzero((hb.mesh.tets == np.asarray(corners)).all(axis=1))
        if matches.size == 0:
            raise GelatinaError(f"attachment '{c.name}': its host vertices are no tet of body '{host}'")
        row = {
            "name": c.name,
            "body": body,
            "vertex": vertex,
            "host": host,
            "tet": int(matches[0]),
            "barycentric": list(c.weights),
            "compliance": c.compliance,
        }
        return "attachments", row

    def _slide(self, c: PlaneSpec | LineSpec, rows: list[dict[str, Any]]) -> None:
        """One [[slides]] per Scene.slide call: its per-vertex constraints grouped back."""
        m = _SLIDE_NAME.match(c.name)
        body, vertex = self._local(c.vertex)
        if m is None or int(m["vertex"]) != vertex:
            raise GelatinaError(f"constraint '{c.name}' is not named as Scene.slide names its vertices")
        kind, second = ("plane", "normal") if isinstance(c, PlaneSpec) else ("line", "direction")
        direction = c.normal if isinstance(c, PlaneSpec) else c.direction
        shape = {"point": list(c.point), second: list(direction)}
        last = rows[-1] if rows else None
        if (
            last is not None
            and last["name"] == m["base"]
            and last["body"] == body
            and last.get(kind) == shape
            and last["compliance"] == c.compliance
        ):
            last["vertices"].append(vertex)
            return
        rows.append({"name": m["base"], "body": body, "vertices": [vertex], kind: shape, "compliance": c.compliance})


def _keyframes(keys: tuple[tuple[float, tuple[float, float, float]], ...]) -> list[list[Any]]:
    return [[t, list(v)] for t, v in keys]


def _coefficients(material: Any) -> dict[str, float]:
    return {
        "friction": material.kinetic_friction,
        "static_friction": material.static_friction,
        "restitution": material.restitution,
    }


def _file_part(name: str) -> str:
    """A body name as part of a file name."""
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", name)
