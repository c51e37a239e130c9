"""Scene files (TOML): parsing and validation with errors that name the file, key path and line.

See ``docs/scene-format.md`` for the format. Every table accepts only the keys listed here; a
wrong key, type or value raises :class:`SceneError` naming where it is and what is allowed.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable
from pathlib import Path
from typing import Any

import tomllib

from gelatina.errors import GelatinaError, SceneError
from gelatina.material import MODELS, Material
from gelatina.mesh import TetMesh, box, load, single_tet, torus
from gelatina.scene import INTEGRATORS, Scene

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


_VEC3 = _vector(3, _number())
SCENE_KEYS: dict[str, tuple[Check, str]] = {
    "gravity": (_VEC3, "gravitational acceleration [m/s²]"),
    "mass": (_choice(("consistent", "lumped")), "mass matrix"),
    "mass_solver": (_choice(("auto", "cholesky", "chebyshev")), "how the consistent mass is solved"),
}
SIMULATION_KEYS: dict[str, tuple[Check, str]] = {
    "duration": (_number(0, lo_open=True), "simulated seconds"),
    "fps": (_number(0, lo_open=True), "frames per second"),
    "integrator": (_choice(INTEGRATORS), "time integrator"),
    "rtol": (_number(0, 1, lo_open=True), "relative tolerance"),
    "atol": (_number(0, lo_open=True), "absolute tolerance"),
    "max_step": (_number(0, lo_open=True), "largest step [s]"),
    "fixed_step": (_number(0, lo_open=True), "fixed step [s]"),
    "output": (_string, "recording path, relative to the scene file"),
    "store_velocities": (lambda v, w: _bool(v, w), "store per-frame velocities"),
    "store_energy_density": (lambda v, w: _bool(v, w), "store per-frame strain energy density of each tet"),
}
MATERIAL_KEYS: dict[str, tuple[Check, str]] = {
    "model": (_choice(tuple(MODELS)), "elastic model"),
    "alpha": (_number(0, lo_open=True), "volume coefficient α [Pa]"),
    "beta": (_number(0, lo_open=True), "shape coefficient β [Pa]"),
    "young": (_number(0, lo_open=True), "Young's modulus [Pa]"),
    "poisson": (_number(-1, 0.5), "Poisson's ratio, below 0.5"),
    "density": (_number(0, lo_open=True), "density [kg/m³]"),
    "shear_viscosity": (_number(0), "shear viscosity [Pa·s]"),
    "bulk_viscosity": (_number(0), "bulk viscosity [Pa·s]"),
}
BODY_KEYS: dict[str, tuple[Check, str]] = {
    "name": (_string, "unique body name"),
    "material": (_string, "name of a [materials.NAME] table"),
    "mesh": (lambda v, w: v, "primitive or file mesh table"),
    "position": (_VEC3, "translation [m]"),
    "rotation": (_VEC3, "Euler angles in degrees about x, y, z"),
    "velocity": (_VEC3, "initial velocity [m/s]"),
    "angular_velocity": (_VEC3, "initial angular velocity [rad/s]"),
    "pin": (_index_list, "vertices held fixed"),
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
FILE_MESH_KEYS: dict[str, tuple[Check, str]] = {
    "file": (_string, "mesh file, relative to the scene file"),
    "scale": (_number(0, lo_open=True), "uniform scale factor"),
}


def _bool(v: Any, what: str) -> bool:
    if not isinstance(v, bool):
        raise ValueError(f"expected true or false ({what}); got {v!r}")
    return v


def _tets_per_cube(v: Any, what: str) -> int:
    if v not in (5, 6) or isinstance(v, bool):
        raise ValueError(f"must be 5 or 6 ({what}); got {v!r}")
    return int(v)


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
    top = {"scene", "simulation", "materials", "bodies"}
    for key in data:
        if key not in top:
            raise ctx.error(key, f"unknown table '{key}'; allowed tables are {', '.join(sorted(top))}")
    scene_opts = _table(ctx, data.get("scene", {}), "scene", SCENE_KEYS)
    settings = _table(ctx, data.get("simulation", {}), "simulation", SIMULATION_KEYS)
    if "output" in settings:
        settings["output"] = str((path.parent / settings["output"]).resolve())
    scene = Scene(
        gravity=scene_opts.get("gravity", (0.0, 0.0, -9.81)),
        mass=scene_opts.get("mass", "consistent"),
        mass_solver=scene_opts.get("mass_solver", "auto"),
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
        except GelatinaError as e:
            raise ctx.error(f"materials.{name}", str(e)) from None

    bodies = data.get("bodies")
    if not isinstance(bodies, list) or not bodies:
        raise ctx.error("bodies", "define at least one body as a [[bodies]] table")
    for i, raw in enumerate(bodies):
        where = f"bodies[{i}]"
        opts = _table(ctx, raw, where, BODY_KEYS)
        for required in ("material", "mesh"):
            if required not in opts:
                raise ctx.error(where, f"missing key '{required}'")
        if opts["material"] not in materials:
            raise ctx.error(
                f"{where}.material",
                f"no material named '{opts['material']}'; defined materials are {', '.join(map(repr, materials))}",
            )
        mesh = _mesh(ctx, opts["mesh"], f"{where}.mesh", path)
        try:
            body = scene.add_body(
                mesh,
                materials[opts["material"]],
                name=opts.get("name", f"body{i}"),
                position=opts.get("position", (0.0, 0.0, 0.0)),
                rotation=opts.get("rotation"),
                velocity=opts.get("velocity", (0.0, 0.0, 0.0)),
                angular_velocity=opts.get("angular_velocity", (0.0, 0.0, 0.0)),
            )
            if opts.get("pin"):
                scene.pin(body, opts["pin"])
        except GelatinaError as e:
            raise ctx.error(where, str(e)) from None
    return scene


def _mesh(ctx: _Context, raw: Any, where: str, scene_path: Path) -> TetMesh:
    if not isinstance(raw, dict):
        raise ctx.error(
            where, f'expected a table such as {{ primitive = "torus" }} or {{ file = "bar.msh" }}; got {raw!r}'
        )
    try:
        if "file" in raw:
            opts = _table(ctx, raw, where, FILE_MESH_KEYS)
            mesh = load(scene_path.parent / opts["file"])
            return mesh.scaled(opts["scale"]) if "scale" in opts else mesh
        kind = raw.get("primitive")
        if kind not in MESH_KEYS:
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
