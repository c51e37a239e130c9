"""Scene files (TOML): parsing and validation with errors that name the file, key path and line.

See ``docs/scene-format.md`` for the format. Every table accepts only the keys listed here; a
wrong key, type or value raises :class:`SceneError` naming where it is and what is allowed.
"""

from __future__ import annotations

import dataclasses
import math
import re
from collections.abc import Callable
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np
import tomllib

from gelatina import selection
from gelatina.errors import GelatinaError, SceneError
from gelatina.material import Material
from gelatina.mesh import TetMesh, TriangleSurface, box, load, single_tet, torus
from gelatina.mesh.cache import CACHE_DIRECTORY
from gelatina.mesh.tetrahedralize import BACKENDS
from gelatina.scene import Scene
from gelatina.selection import Vertices
from gelatina.settings import CollisionParameters, ContactResponse, RunSettings, StepControl
from gelatina.vocabulary import (
    IMPACTS,
    INTEGRATOR_CHOICES,
    INTERPOLATIONS,
    LINEAR_SOLVERS,
    MASS_KINDS,
    MASS_SOLVERS,
    MATERIALS,
    RANGES,
)

__all__ = ["load_scene", "parse_scene"]

Check = Callable[[Any, str], Any]


class _Context:
    """Locates key paths in the file's text for messages (TOML parsers keep no line numbers)."""

    def __init__(self, path: Path, text: str) -> None:
        self.path = path
        self.lines = text.splitlines()

    def line_of(self, key_path: str) -> int | None:
        parts = [p for p in re.split(r"[.\[\]]", key_path) if p]
        # Find the table header of the first part (honouring the array index), then the last key.
        start = 0
        if parts:
            head = parts[0]
            index = int(parts[1]) if len(parts) > 1 and parts[1].isdigit() else None
            seen = -1
            for i, line in enumerate(self.lines):
                stripped = line.strip()
                if re.match(rf"^\[\[\s*{re.escape(head)}\s*\]\]", stripped) or re.match(
                    rf"^\[\s*{re.escape(head)}[\].]", stripped
                ):
                    seen += 1
                    if index is None or seen == index:
                        start = i
                        break
        key = next((p for p in reversed(parts) if not p.isdigit()), None)
        if key is None:
            return start + 1
        for i in range(start, len(self.lines)):
            if re.search(rf"(^|[\s{{,.]){re.escape(key)}\s*=", self.lines[i]) or re.match(
                rf"^\s*\[+[^\]]*\b{re.escape(key)}\b", self.lines[i]
            ):
                return i + 1
        return start + 1 if start else None

    def error(self, key_path: str, message: str) -> SceneError:
        line = self.line_of(key_path)
        where = f"{self.path}:{line}" if line else str(self.path)
        return SceneError(f"{where}: {key_path}: {message}")


def _number(lo: float | None = None, hi: float | None = None, *, lo_open: bool = False) -> Check:
    def check(v: Any, what: str) -> float:
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
            raise ValueError(f"expected a finite number ({what}); got {v!r}")
        if lo is not None and (v < lo or (lo_open and v == lo)):
            raise ValueError(f"must be {'>' if lo_open else '≥'} {lo:g} ({what}); got {v!r}")
        if hi is not None and v > hi:
            raise ValueError(f"must be ≤ {hi:g} ({what}); got {v!r}")
        return float(v)

    return check


def _ranged(name: str) -> Check:
    """A number in the engine's range `name` (:data:`gelatina.vocabulary.RANGES`): the scene
    file accepts exactly what the engine does."""
    r = RANGES[name]

    def check(v: Any, what: str) -> float:
        if isinstance(v, bool) or not isinstance(v, int | float):
            raise ValueError(f"expected a finite number ({what}); got {v!r}")
        if float(v) not in r:
            raise ValueError(f"{v!r} is invalid ({what}): use {r.allowed}")
        return float(v)

    return check


def _integer(lo: int) -> Check:
    def check(v: Any, what: str) -> int:
        if isinstance(v, bool) or not isinstance(v, int) or v < lo:
            raise ValueError(f"expected an integer ≥ {lo} ({what}); got {v!r}")
        return v

    return check


def _vector(length: int, item: Check, what_item: str = "number") -> Check:
    def check(v: Any, what: str) -> list[Any]:
        if not isinstance(v, list) or len(v) != length:
            raise ValueError(f"expected a list of {length} {what_item}s ({what}); got {v!r}")
        return [item(x, what) for x in v]

    return check


def _choice(options: tuple[str, ...]) -> Check:
    def check(v: Any, what: str) -> str:
        if v not in options:
            raise ValueError(f"must be one of {', '.join(map(repr, options))} ({what}); got {v!r}")
        return str(v)

    return check


def _string(v: Any, what: str) -> str:
    if not isinstance(v, str) or not v:
        raise ValueError(f"expected a non-empty string ({what}); got {v!r}")
    return v


def _index_list(v: Any, what: str) -> list[int]:
    if not isinstance(v, list) or any(isinstance(i, bool) or not isinstance(i, int) or i < 0 for i in v):
        raise ValueError(f"expected a list of vertex indices ≥ 0 ({what}); got {v!r}")
    return list(v)


def _fields(cls: Any, item: Check) -> Check:
    """A table whose keys are the fields of the dataclass `cls`, each checked by `item`; the
    dataclass itself checks the values against the engine's rules."""
    names = [f.name for f in dataclasses.fields(cls)]

    def check(v: Any, what: str) -> Any:
        if not isinstance(v, dict):
            raise ValueError(f"expected a table of {', '.join(names)} ({what}); got {v!r}")
        unknown = [k for k in v if k not in names]
        if unknown:
            raise ValueError(f"unknown key '{unknown[0]}' ({what}); allowed keys are {', '.join(names)}")
        try:
            return cls(**{k: item(x, f"{what}: {k}") for k, x in v.items()})
        except GelatinaError as e:
            raise ValueError(str(e)) from None

    return check


def _contact_value(v: Any, what: str) -> Any:
    """A ContactResponse field: an integer for the sweeps, a number for the rest."""
    return _integer(1)(v, what) if what.endswith(": sweeps") else _number()(v, what)


_VEC3 = _vector(3, _number())
SCENE_KEYS: dict[str, tuple[Check, str]] = {
    "gravity": (_VEC3, "gravitational acceleration [m/s²]"),
    "mass": (_choice(MASS_KINDS), "mass matrix"),
    "mass_solver": (_choice(MASS_SOLVERS), "how the consistent mass is solved"),
    "collision": (_fields(CollisionParameters, _number()), "surface thickness and touching distances"),
    "contact": (_fields(ContactResponse, _contact_value), "how contacts respond"),
}
SIMULATION_KEYS: dict[str, tuple[Check, str]] = {
    "duration": (_ranged("duration"), "simulated seconds"),
    "fps": (_ranged("fps"), "frames per second"),
    "integrator": (_choice(INTEGRATOR_CHOICES), "time integrator"),
    "rtol": (_ranged("rtol"), "relative tolerance"),
    "atol": (_ranged("atol"), "absolute tolerance"),
    "max_step": (_ranged("max_step"), "largest step [s]"),
    "fixed_step": (_ranged("fixed_step"), "fixed step [s]"),
    "output": (_string, "recording path, relative to the scene file"),
    "store_velocities": (lambda v, w: _bool(v, w), "store per-frame velocities"),
    "store_energy_density": (lambda v, w: _bool(v, w), "store per-frame strain energy density of each tet"),
    "step_control": (_fields(StepControl, _number()), "step-size controller factors"),
    "newton_tolerance": (_number(0, 1, lo_open=True), "Newton's tolerance, a fraction of the step's error tolerance"),
    "newton_max_iterations": (_integer(1), "Newton iterations before a stage fails"),
    "linear_solver": (_choice(LINEAR_SOLVERS), "how implicit methods solve Newton's systems"),
    "static": (lambda v, w: _bool(v, w), "solve for the static equilibrium instead of the motion"),
}
MATERIAL_KEYS: dict[str, tuple[Check, str]] = {
    "model": (_choice(MATERIALS), "elastic model"),
    "alpha": (_ranged("modulus"), "volume coefficient α [Pa]"),
    "beta": (_ranged("modulus"), "shape coefficient β [Pa]"),
    "young": (_ranged("young"), "Young's modulus [Pa]"),
    "poisson": (_ranged("poisson"), "Poisson's ratio"),
    "density": (_ranged("density"), "density [kg/m³]"),
    "shear_viscosity": (_ranged("viscosity"), "shear viscosity [Pa·s]"),
    "bulk_viscosity": (_ranged("viscosity"), "bulk viscosity [Pa·s]"),
}
BODY_KEYS: dict[str, tuple[Check, str]] = {
    "name": (_string, "unique body name"),
    "material": (
        lambda v, w: _material_names(v, w),
        "name of a [materials.NAME] table, or a table region → material name",
    ),
    "regions": (
        lambda v, w: _regions(v, w),
        "the mesh's cell tag naming each tet's region, a table region → box/plane_side selection of tets, "
        "or a list of each tet's region",
    ),
    "render_surface": (
        lambda v, w: _surface_value(v, w),
        "surface the tets carry for display: a file relative to the scene file, or { vertices, faces } "
        "(false: the simulation surface)",
    ),
    "mesh": (lambda v, w: v, "primitive or file mesh table"),
    "position": (_VEC3, "translation [m]"),
    "rotation": (_VEC3, "Euler angles in degrees about x, y, z"),
    "velocity": (_VEC3, "initial velocity [m/s]"),
    "angular_velocity": (_VEC3, "initial angular velocity [rad/s]"),
    "pin": (lambda v, w: _vertices(v, w), "vertices held fixed"),
    "friction": (_ranged("friction"), "the body's friction coefficient (combined with each collider's)"),
    "restitution": (_ranged("restitution"), "the body's coefficient of restitution"),
    "collide": (lambda v, w: _bool(v, w), "whether the body collides"),
    "impact": (_choice(IMPACTS), "how impacts act: on the touching vertices or the body's rigid motion"),
}
MESH_KEYS: dict[str, dict[str, tuple[Check, str]]] = {
    "torus": {
        "segments": (_integer(3), "cross-sections"),
        "sides": (_integer(3), "sides of each cross-section"),
        "major_radius": (_number(0, lo_open=True), "ring radius [m]"),
        "minor_radius": (_number(0, lo_open=True), "tube radius [m]"),
    },
    "box": {
        "size": (_vector(3, _number(0, lo_open=True)), "edge lengths [m]"),
        "cells": (_vector(3, _integer(1), "integer"), "cells per axis"),
        "tets_per_cube": (lambda v, w: _tets_per_cube(v, w), "tets per cube"),
    },
    "single_tet": {"edge": (_number(0, lo_open=True), "edge length [m]")},
}
TETRAHEDRALIZE_KEYS: dict[str, tuple[Check, str]] = {
    "edge_length": (_number(0, lo_open=True), "target tet edge length [m]"),
    "max_volume": (_number(0, lo_open=True), "largest tet volume [m³]"),
    "epsilon": (_number(0, 1, lo_open=True), "fTetWild's envelope, a fraction of the bounding-box diagonal"),
    "backend": (_choice(tuple(BACKENDS)), "tetrahedralizer: ftetwild (default) or tetgen (AGPL-3.0)"),
}
INLINE_MESH_KEYS: dict[str, tuple[Check, str]] = {
    "vertices": (lambda v, w: _rows(v, w, 3, float), "vertex positions [[x, y, z], ...] [m]"),
    "tets": (lambda v, w: _rows(v, w, 4, int), "tets [[a, b, c, d], ...] of vertex indices from 0"),
}
FILE_MESH_KEYS: dict[str, tuple[Check, str]] = {
    "file": (_string, "mesh file, relative to the scene file"),
    "scale": (_number(0, lo_open=True), "uniform scale factor"),
    "prim": (_string, "USD stages: the path of the TetMesh prim to read"),
    "tetrahedralize": (
        lambda v, w: v if isinstance(v, dict) else _bool(v, w),
        "tetrahedralize a surface file: true, or a table of options (edge_length, max_volume, epsilon, backend)",
    ),
}


def _rows(v: Any, what: str, width: int, kind: type) -> list[list[Any]]:
    """A list of rows of `width` numbers (floats) or indices ≥ 0 (ints), as meshes written inline
    by :meth:`Scene.to_toml` hold them."""
    if not isinstance(v, list) or not v:
        raise ValueError(f"expected a non-empty list of [{', '.join(['…'] * width)}] rows ({what}); got {v!r}")
    for k, row in enumerate(v):
        if not (isinstance(row, list) and len(row) == width) or any(
            isinstance(x, bool) or not isinstance(x, int | float) or (kind is int and not isinstance(x, int))
            for x in row
        ):
            item = "indices" if kind is int else "numbers"
            raise ValueError(f"row {k} must be {width} {item} ({what}); got {row!r}")
        if kind is float and not all(math.isfinite(x) for x in row):
            raise ValueError(f"row {k} has a non-finite value ({what}); got {row!r}")
        if kind is int and any(x < 0 for x in row):
            raise ValueError(f"row {k} has a negative index ({what}); got {row!r}")
    return v


def _surface_value(v: Any, what: str) -> Any:
    """A render surface: a file name, false, or inline { vertices, faces }."""
    if isinstance(v, bool):
        return v
    if isinstance(v, dict):
        if set(v) != {"vertices", "faces"}:
            raise ValueError(
                f"expected {{ vertices = [[x, y, z], ...], faces = [[a, b, c], ...] }} ({what}); got keys {sorted(v)}"
            )
        return (_rows(v["vertices"], f"{what}.vertices", 3, float), _rows(v["faces"], f"{what}.faces", 3, int))
    return _string(v, what)


def _material_error(name: str, opts: dict[str, Any], message: str) -> tuple[str, str]:
    """The key of [materials.NAME] an engine error is about, and its message: the parameter it
    names when that was given, else, for a coefficient the engine derives from Young's modulus
    and Poisson's ratio (alpha, beta: one that underflows to zero), the modulus — what the user
    can change."""
    named = [k for k in opts if f"`{k}`" in message]
    if named:
        return f"materials.{name}.{named[0]}", message
    if "young" in opts and ("`alpha`" in message or "`beta`" in message):
        return f"materials.{name}.young", f"{message} (derived from young and poisson: use a larger Young's modulus)"
    return f"materials.{name}", message


def _material_names(v: Any, what: str) -> str | dict[str, str]:
    if isinstance(v, dict):
        if not v:
            raise ValueError(f'give at least one region = "material" ({what})')
        return {str(k): _string(m, f"{what}.{k}") for k, m in v.items()}
    return _string(v, what)


def _regions(v: Any, what: str) -> str | list[str] | dict[str, Any]:
    if isinstance(v, list):
        if not v or any(not isinstance(x, str) or not x for x in v):
            raise ValueError(f"expected a list of region names, one per tet ({what}); got {v!r}"[:300])
        return v
    if isinstance(v, dict):
        out = {}
        for k, sel in v.items():
            chosen = _vertices(sel, f"{what}.{k}")
            if not isinstance(chosen, selection.BoxSelection | selection.PlaneSideSelection):
                raise ValueError(
                    "expected { box = { min, max } } or { plane_side = { point, normal } } "
                    f"({what}.{k}); got {sel!r}"
                )
            out[str(k)] = chosen
        return out
    return _string(v, what)


def _vertices(v: Any, what: str) -> Vertices:
    """A vertex index, a list of them, a selection's name, or {near = [x, y, z]} /
    {box = {min, max}} / {plane_side = {point, normal}}."""
    if isinstance(v, str) and v:
        return v
    if isinstance(v, int) and not isinstance(v, bool) and v >= 0:
        return selection.indices([v])
    if isinstance(v, list):
        return selection.indices(_index_list(v, what))
    if isinstance(v, dict) and len(v) == 1:
        ((kind, params),) = v.items()
        if kind == "box" and isinstance(params, dict) and set(params) == {"min", "max"}:
            return selection.box(_VEC3(params["min"], "box min"), _VEC3(params["max"], "box max"))
        if kind == "near":
            return selection.nearest(_VEC3(params, "point"))
        if kind == "plane_side" and isinstance(params, dict) and set(params) == {"point", "normal"}:
            return selection.plane_side(_VEC3(params["point"], "plane point"), _VEC3(params["normal"], "plane normal"))
    raise ValueError(
        f"expected vertex indices, a selection name, {{ near = [x, y, z] }}, {{ box = {{ min = [..], max = [..] }} }} "
        f"or {{ plane_side = {{ point = [..], normal = [..] }} }} ({what}); got {v!r}"
    )


def _keys(v: Any, what: str) -> list[tuple[float, list[float]]]:
    if not isinstance(v, list) or not v:
        raise ValueError(f"expected a list of [time, [x, y, z]] pairs ({what}); got {v!r}")
    out = []
    for k in v:
        if not isinstance(k, list) or len(k) != 2:
            raise ValueError(f"expected a list of [time, [x, y, z]] pairs ({what}); got {k!r}")
        out.append((_number()(k[0], "time"), _VEC3(k[1], what)))
    return out


def _angle_keys(v: Any, what: str) -> list[tuple[float, float]]:
    if not isinstance(v, list) or not v or any(not isinstance(k, list) or len(k) != 2 for k in v):
        raise ValueError(f"expected a list of [time, degrees] pairs ({what}); got {v!r}")
    return [(_number()(k[0], "time"), _number()(k[1], "degrees")) for k in v]


def _pair(v: Any, what: str, second: str) -> tuple[list[float], list[float]]:
    if not isinstance(v, dict) or set(v) != {"point", second}:
        raise ValueError(f"expected {{ point = [x, y, z], {second} = [x, y, z] }} ({what}); got {v!r}")
    return _VEC3(v["point"], what), _VEC3(v[second], what)


def _body_names(v: Any, what: str) -> list[str]:
    if isinstance(v, str):
        v = [v]
    if not (isinstance(v, list) and 1 <= len(v) <= 2 and all(isinstance(x, str) for x in v)):
        raise GelatinaError(f'{what}: expected one or two body names, as ["a", "b"]; got {v!r}')
    return list(v)


def _bool(v: Any, what: str) -> bool:
    if not isinstance(v, bool):
        raise ValueError(f"expected true or false ({what}); got {v!r}")
    return v


def _tets_per_cube(v: Any, what: str) -> int:
    if v not in (5, 6) or isinstance(v, bool):
        raise ValueError(f"must be 5 or 6 ({what}); got {v!r}")
    return int(v)


_INTERPOLATION = (_choice(INTERPOLATIONS), "keyframe interpolation")
_COMPLIANCE = (_number(0), "compliance [m/N]; 0 for a hard constraint")
PIN_KEYS: dict[str, tuple[Check, str]] = {
    "body": (_string, "body name"),
    "vertices": (_vertices, "vertices held fixed"),
}
SELECTION_KEYS: dict[str, tuple[Check, str]] = {
    "name": (_string, "selection name"),
    "body": (_string, "body name"),
    "vertices": (_vertices, "vertices"),
}
JOINT_KEYS: dict[str, tuple[Check, str]] = {
    "name": (_string, "constraint name"),
    "body_a": (_string, "first body"),
    "vertex_a": (_vertices, "vertex of the first body"),
    "body_b": (_string, "second body"),
    "vertex_b": (_vertices, "vertex of the second body (default: the one at the same place)"),
    "compliance": _COMPLIANCE,
}
ATTACH_KEYS: dict[str, tuple[Check, str]] = {
    "name": (_string, "constraint name"),
    "body": (_string, "body of the attached vertex"),
    "vertex": (_vertices, "the attached vertex"),
    "host": (_string, "host body"),
    "tet": (_integer(0), "host tet"),
    "barycentric": (_vector(4, _number()), "barycentric coordinates in the host tet (default: where the vertex is)"),
    "compliance": _COMPLIANCE,
}
SLIDE_KEYS: dict[str, tuple[Check, str]] = {
    "name": (_string, "constraint name"),
    "body": (_string, "body name"),
    "vertices": (_vertices, "vertices"),
    "plane": (lambda v, w: _pair(v, w, "normal"), "plane { point, normal }"),
    "line": (lambda v, w: _pair(v, w, "direction"), "line { point, direction }"),
    "compliance": _COMPLIANCE,
}
DISTANCE_KEYS: dict[str, tuple[Check, str]] = {
    k: JOINT_KEYS[k] for k in ("name", "body_a", "vertex_a", "body_b", "vertex_b", "compliance")
}
PRESCRIBE_KEYS: dict[str, tuple[Check, str]] = {
    "body": (_string, "body name"),
    "vertices": (_vertices, "vertices"),
    "keyframes": (_keys, "displacement keyframes [[t, [dx, dy, dz]], ...]"),
    "interpolation": _INTERPOLATION,
    "rotation": (lambda v, w: v, "rotation { pivot, axis, keyframes = [[t, degrees], ...] }"),
}
ROTATION_KEYS: dict[str, tuple[Check, str]] = {
    "pivot": (_VEC3, "point the rotation turns about [m]"),
    "axis": (_VEC3, "rotation axis"),
    "keyframes": (_angle_keys, "angle keyframes [[t, degrees], ...]"),
}
DRAG_KEYS: dict[str, tuple[Check, str]] = {
    "linear": (_number(0), "linear drag rate c [1/s]"),
    "quadratic": (_number(0), "quadratic drag coefficient C_d"),
    "medium_density": (_number(0), "medium density [kg/m³]"),
    "wind": (_VEC3, "wind velocity [m/s]"),
}
FORCE_KEYS: dict[str, tuple[Check, str]] = {
    "body": (_string, "body name"),
    "vertices": (_vertices, "vertices"),
    "force": (_VEC3, "force on each vertex [N] (an impulse [N·s] with impulse_at)"),
    "keyframes": (_keys, "force keyframes [[t, [fx, fy, fz]], ...]"),
    "impulse_at": (_number(0), "time of the impulse [s]"),
    "interpolation": _INTERPOLATION,
}
SPRING_KEYS: dict[str, tuple[Check, str]] = {
    "body": (_string, "body name"),
    "vertex": (_vertices, "vertex"),
    "anchor": (_VEC3, "fixed anchor [m]"),
    "anchor_keyframes": (_keys, "anchor keyframes [[t, [x, y, z]], ...]"),
    "stiffness": (_number(0), "stiffness [N/m]"),
    "damping": (_number(0), "damping [N·s/m]"),
    "interpolation": _INTERPOLATION,
}
PLANE_KEYS: dict[str, tuple[Check, str]] = {
    "point": (_VEC3, "a point of the plane [m]"),
    "normal": (_VEC3, "normal, pointing to the free side"),
    "friction": (_number(0), "kinetic friction coefficient"),
    "static_friction": (_number(0), "static friction coefficient (default: friction)"),
    "restitution": (_ranged("restitution"), "coefficient of restitution"),
}
OBSTACLE_KEYS: dict[str, tuple[Check, str]] = {
    "file": (_string, "surface mesh file (.obj, .ply, .stl, …), relative to the scene file"),
    "vertices": (
        lambda v, w: _rows(v, w, 3, float),
        "the mesh inline, instead of a file: vertices [[x, y, z], ...] [m]",
    ),
    "faces": (lambda v, w: _rows(v, w, 3, int), "with vertices: triangles [[a, b, c], ...]"),
    "position": (_VEC3, "translation [m]"),
    "rotation": (_VEC3, "Euler angles in degrees about x, y, z"),
    "scale": (_number(0, lo_open=True), "uniform scale factor"),
    "friction": (_number(0), "kinetic friction coefficient"),
    "static_friction": (_number(0), "static friction coefficient (default: friction)"),
    "restitution": (_ranged("restitution"), "coefficient of restitution"),
}
NO_COLLISION_KEYS: dict[str, tuple[Check, str]] = {
    "bodies": (_body_names, "one body name (no self-collision) or two (no collision between them)"),
}
CONSTRAINTS_KEYS: dict[str, tuple[Check, str]] = {
    "stabilization_frequency": (_number(0), "Baumgarte ω [rad/s]"),
    "stabilization_damping": (_number(0), "Baumgarte ζ"),
}


def _table(ctx: _Context, value: Any, path: str, keys: dict[str, tuple[Check, str]]) -> dict[str, Any]:
    if not isinstance(value, dict):
        raise ctx.error(path, f"expected a table; got {value!r}")
    out: dict[str, Any] = {}
    for key, v in value.items():
        if key not in keys:
            allowed = ", ".join(keys)
            raise ctx.error(f"{path}.{key}" if path else key, f"unknown key '{key}'; allowed keys are {allowed}")
        check, what = keys[key]
        try:
            out[key] = check(v, what)
        except ValueError as e:
            raise ctx.error(f"{path}.{key}" if path else key, str(e)) from None
    return out


def parse_scene(text: str, path: Path) -> Scene:
    """Builds a :class:`Scene` from TOML text; `path` locates relative files and names errors."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise SceneError(f"{path}: invalid TOML: {e}") from None
    ctx = _Context(path, text)
    top = {
        "scene",
        "simulation",
        "materials",
        "bodies",
        "selections",
        "pins",
        "joints",
        "attachments",
        "slides",
        "distances",
        "prescribed",
        "drag",
        "forces",
        "springs",
        "constraints",
        "planes",
        "obstacles",
        "no_collisions",
    }
    for key in data:
        if key not in top:
            raise ctx.error(key, f"unknown table '{key}'; allowed tables are {', '.join(sorted(top))}")
    scene_opts = _table(ctx, data.get("scene", {}), "scene", SCENE_KEYS)
    table = _table(ctx, data.get("simulation", {}), "simulation", SIMULATION_KEYS)
    if "output" in table:
        table["output"] = str((path.parent / table["output"]).resolve())
    try:
        settings = RunSettings(**table)
    except GelatinaError as e:
        # Each value passed its own range; what is left is a combination (none today).
        raise ctx.error("simulation", str(e)) from None
    scene = Scene(
        gravity=scene_opts.get("gravity", (0.0, 0.0, -9.81)),
        mass=scene_opts.get("mass", MASS_KINDS[0]),
        mass_solver=scene_opts.get("mass_solver", MASS_SOLVERS[0]),
        collision=scene_opts.get("collision"),
        contact=scene_opts.get("contact"),
    )
    scene.settings = settings
    scene.source_text = text

    materials_raw = data.get("materials", {})
    if not isinstance(materials_raw, dict) or not materials_raw:
        raise ctx.error("materials", "define at least one material as a [materials.NAME] table")
    materials: dict[str, Material] = {}
    for name, raw in materials_raw.items():
        opts = _table(ctx, raw, f"materials.{name}", MATERIAL_KEYS)
        model = opts.pop("model", "liesenfeld-stolfi")
        try:
            materials[name] = Material(model, **opts)
            materials[name].name = name
        except GelatinaError as e:
            raise ctx.error(*_material_error(name, opts, str(e))) from None

    bodies = data.get("bodies")
    if not isinstance(bodies, list) or not bodies:
        raise ctx.error("bodies", "define at least one body as a [[bodies]] table")
    for i, raw in enumerate(bodies):
        where = f"bodies[{i}]"
        opts = _table(ctx, raw, where, BODY_KEYS)
        for required in ("material", "mesh"):
            if required not in opts:
                raise ctx.error(where, f"missing key '{required}'")
        wanted = opts["material"] if isinstance(opts["material"], dict) else {opts["material"]: opts["material"]}
        for region, material_name in wanted.items():
            if material_name not in materials:
                key = f"{where}.material" if isinstance(opts["material"], str) else f"{where}.material.{region}"
                raise ctx.error(
                    key,
                    f"no material named '{material_name}'; defined materials are {', '.join(map(repr, materials))}",
                )
        if "regions" in opts and not isinstance(opts["material"], dict):
            raise ctx.error(
                f"{where}.regions", 'regions need materials by region: material = { soft = "a", hard = "b" }'
            )
        mesh = _mesh(ctx, opts["mesh"], f"{where}.mesh", path)
        try:
            chosen = (
                {region: materials[m] for region, m in opts["material"].items()}
                if isinstance(opts["material"], dict)
                else materials[opts["material"]]
            )
            render = opts.get("render_surface")
            if isinstance(render, tuple):
                render = TriangleSurface(np.asarray(render[0], np.float64), np.asarray(render[1], np.int64))
            body = scene.add_body(
                mesh,
                chosen,
                regions=opts.get("regions"),
                render_surface=path.parent / render if isinstance(render, str) else render,
                name=opts.get("name", f"body{i}"),
                position=opts.get("position", (0.0, 0.0, 0.0)),
                rotation=opts.get("rotation"),
                velocity=opts.get("velocity", (0.0, 0.0, 0.0)),
                angular_velocity=opts.get("angular_velocity", (0.0, 0.0, 0.0)),
                friction=opts.get("friction"),
                restitution=opts.get("restitution"),
                collide=opts.get("collide", True),
                impact=opts.get("impact", "vertex"),
            )
            if opts.get("pin"):
                scene.pin(body, opts["pin"])
        except GelatinaError as e:
            raise ctx.error(where, str(e)) from None
    _interactions(ctx, data, scene)
    return scene


def _entries(
    ctx: _Context, data: dict[str, Any], name: str, keys: dict[str, tuple[Check, str]]
) -> list[tuple[str, dict[str, Any]]]:
    raw = data.get(name, [])
    if not isinstance(raw, list):
        raise ctx.error(name, f"expected an array of tables written [[{name}]]")
    return [(f"{name}[{i}]", _table(ctx, item, f"{name}[{i}]", keys)) for i, item in enumerate(raw)]


def _require(ctx: _Context, where: str, opts: dict[str, Any], *keys: str) -> None:
    for key in keys:
        if key not in opts:
            raise ctx.error(where, f"missing key '{key}'")


#: Array tables that are calls of a Scene method, in the order they run (so that later tables can
#: use the selections' names): table name, its keys, the method, the keys it must have, and the
#: keys whose method keyword differs. Every other key is the method's keyword of the same name,
#: and a key left out takes the method's own default (defaults are not restated here).
_CALLS: tuple[tuple[str, dict[str, tuple[Check, str]], str, tuple[str, ...], dict[str, str]], ...] = (
    ("selections", SELECTION_KEYS, "select", ("name", "body", "vertices"), {}),
    ("pins", PIN_KEYS, "pin", ("body", "vertices"), {}),
    ("joints", JOINT_KEYS, "joint", ("body_a", "vertex_a", "body_b"), {}),
    ("attachments", ATTACH_KEYS, "attach", ("body", "vertex", "host", "tet"), {"host": "host_body", "tet": "host_tet"}),
    ("slides", SLIDE_KEYS, "slide", ("body", "vertices"), {}),
    ("distances", DISTANCE_KEYS, "distance", ("body_a", "vertex_a", "body_b", "vertex_b"), {}),
    ("prescribed", PRESCRIBE_KEYS, "prescribe", ("body", "vertices"), {}),
    ("forces", FORCE_KEYS, "add_force", ("body", "vertices"), {}),
    ("springs", SPRING_KEYS, "add_spring", ("body", "vertex", "stiffness"), {}),
    ("planes", PLANE_KEYS, "add_plane", (), {}),
    ("obstacles", OBSTACLE_KEYS, "add_obstacle", (), {"file": "mesh"}),
    ("no_collisions", NO_COLLISION_KEYS, "disable_collision", ("bodies",), {}),
)
#: Single tables that are one call of a Scene method: table name, keys, method, renamed keys.
_SETTINGS_CALLS: tuple[tuple[str, dict[str, tuple[Check, str]], str, dict[str, str]], ...] = (
    ("drag", DRAG_KEYS, "add_drag", {}),
    (
        "constraints",
        CONSTRAINTS_KEYS,
        "constraint_stabilization",
        {"stabilization_frequency": "frequency", "stabilization_damping": "damping_ratio"},
    ),
)


def _arguments(ctx: _Context, where: str, table: str, o: dict[str, Any]) -> dict[str, Any]:
    """A table's values as keyword arguments, for the few keys whose values need the file's
    context: paths relative to the scene file, a nested rotation table, a list of bodies."""
    if table == "obstacles":
        if ("file" in o) == ("vertices" in o) or ("vertices" in o) != ("faces" in o):
            raise ctx.error(where, 'give either file = "..." or vertices = [...] with faces = [...]')
        if "file" in o:
            o = o | {"file": ctx.path.parent / o["file"]}
        else:
            o = {k: v for k, v in o.items() if k not in ("vertices", "faces")} | {"file": (o["vertices"], o["faces"])}
    if table == "prescribed" and "rotation" in o:
        r = _table(ctx, o["rotation"], f"{where}.rotation", ROTATION_KEYS)
        _require(ctx, f"{where}.rotation", r, "pivot", "axis", "keyframes")
        o = o | {"rotation": (r["pivot"], r["axis"], r["keyframes"])}
    return o


def _interactions(ctx: _Context, data: dict[str, Any], scene: Scene) -> None:
    """Selections, constraints, prescribed motion, external forces and colliders, each table
    a call of the Scene method of the same meaning."""
    steps: list[tuple[str, Callable[[], Any]]] = []
    for table, keys, method, required, renamed in _CALLS:
        for where, o in _entries(ctx, data, table, keys):
            _require(ctx, where, o, *required)
            args = {renamed.get(k, k): v for k, v in _arguments(ctx, where, table, o).items()}
            if table == "no_collisions":
                steps.append((where, partial(scene.disable_collision, *args["bodies"])))
            else:
                steps.append((where, partial(getattr(scene, method), **args)))
    for table, keys, method, renamed in _SETTINGS_CALLS:
        if table in data:
            o = _table(ctx, data[table], table, keys)
            steps.append((table, partial(getattr(scene, method), **{renamed.get(k, k): v for k, v in o.items()})))
    for where, step in steps:
        try:
            step()
        except GelatinaError as e:
            raise ctx.error(where, str(e)) from None


def _mesh(ctx: _Context, raw: Any, where: str, scene_path: Path) -> TetMesh:
    if not isinstance(raw, dict):
        raise ctx.error(
            where, f'expected a table such as {{ primitive = "torus" }} or {{ file = "bar.msh" }}; got {raw!r}'
        )
    try:
        if "vertices" in raw or "tets" in raw:
            opts = _table(ctx, raw, where, INLINE_MESH_KEYS)
            _require(ctx, where, opts, "vertices", "tets")
            return TetMesh(opts["vertices"], opts["tets"])
        if "file" in raw:
            opts = _table(ctx, raw, where, FILE_MESH_KEYS)
            tetrahedralize = opts.get("tetrahedralize")
            if isinstance(tetrahedralize, dict):
                tetrahedralize = _table(ctx, tetrahedralize, f"{where}.tetrahedralize", TETRAHEDRALIZE_KEYS)
            # Tetrahedralized surfaces are cached beside the scene file, by content and options.
            mesh = load(
                scene_path.parent / opts["file"],
                tetrahedralize=tetrahedralize,
                cache=scene_path.parent / CACHE_DIRECTORY if tetrahedralize else None,
                prim=opts.get("prim"),
            )
            return mesh.scaled(opts["scale"]) if "scale" in opts else mesh
        kind = raw.get("primitive")
        if not isinstance(kind, str) or kind not in MESH_KEYS:
            raise ctx.error(
                f"{where}.primitive",
                f'must be one of {", ".join(map(repr, MESH_KEYS))}, or give file = "..."; got {kind!r}',
            )
        opts = _table(ctx, {k: v for k, v in raw.items() if k != "primitive"}, where, MESH_KEYS[kind])
        if kind == "torus":
            return torus(**opts)
        if kind == "box":
            return box(
                size=tuple(opts.get("size", (1.0, 1.0, 1.0))),
                cells=tuple(opts.get("cells", (1, 1, 1))),
                tets_per_cube=opts.get("tets_per_cube", 6),
            )
        return single_tet(**opts)
    except SceneError:
        raise
    except GelatinaError as e:
        raise ctx.error(where, str(e)) from None


def load_scene(path: Path) -> Scene:
    """Reads and validates a scene file."""
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise SceneError(f"{path}: no such scene file") from None
    except (OSError, UnicodeDecodeError) as e:
        raise SceneError(f"{path}: cannot read the scene file ({e})") from None
    return parse_scene(text, path)
