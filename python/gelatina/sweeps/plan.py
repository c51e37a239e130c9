"""A sweep's plan: the parameters (dotted paths into the scene file and their values), the
points they make (a grid, a zip, or random draws), and each point's scene-file document.

Paths name keys of the scene file as :meth:`Scene.to_toml` writes it, with list items by index
or, for arrays of tables with names, by name: ``materials.jelly.young``, ``simulation.rtol``,
``bodies.torus.velocity``, ``bodies.0.mesh.segments``, ``planes.0.friction``.
"""

from __future__ import annotations

import copy
import itertools
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import tomllib

from gelatina.errors import GelatinaError

__all__ = ["MODES", "Range", "apply", "base_document", "parse_set", "points"]

#: How lists of values combine: every combination, or the i-th values together.
MODES = ("grid", "zip")


@dataclass(frozen=True)
class Range:
    """Values drawn at random between `low` and `high` (uniformly, or uniformly in the
    logarithm with `log`), one per sample of a sweep with ``samples``."""

    low: float
    high: float
    log: bool = False

    def __post_init__(self) -> None:
        if not (math.isfinite(self.low) and math.isfinite(self.high) and self.low < self.high):
            raise GelatinaError(f"a range needs finite low < high; got {self.low}..{self.high}")
        if self.log and self.low <= 0:
            raise GelatinaError(f"a logarithmic range needs low > 0; got {self.low}..{self.high}")

    def draw(self, rng: np.random.Generator, count: int) -> list[float]:
        if self.log:
            return [float(x) for x in np.exp(rng.uniform(math.log(self.low), math.log(self.high), count))]
        return [float(x) for x in rng.uniform(self.low, self.high, count)]

    def __str__(self) -> str:
        return f"{self.low:g}..{self.high:g}" + (":log" if self.log else "")


def parse_set(text: str) -> tuple[str, list[Any] | Range]:
    """``PATH=V1,V2,…`` (each value TOML: numbers, true/false, [lists], strings with or without
    quotes) or ``PATH=LOW..HIGH`` (a range, ``:log`` after it for a logarithmic one)."""
    path, sep, values = text.partition("=")
    path, values = path.strip(), values.strip()
    if not sep or not path or not values:
        raise GelatinaError(
            f"--set {text!r}: write PATH=V1,V2,... or PATH=LOW..HIGH, e.g. materials.jelly.young=1e4,1e5"
        )
    body, log = (values[: -len(":log")], True) if values.endswith(":log") else (values, False)
    if ".." in body and not body.startswith(("[", '"', "'")):
        low, _, high = body.partition("..")
        try:
            bounds = float(low), float(high)
        except ValueError:
            raise GelatinaError(f"--set {text!r}: a range is LOW..HIGH with two numbers") from None
        return path, Range(*bounds, log)
    return path, [_value(item) for item in _split(values)]


def _split(values: str) -> list[str]:
    """Splits at the commas outside brackets and quotes."""
    items, depth, quote, start = [], 0, "", 0
    for i, c in enumerate(values):
        if quote:
            quote = "" if c == quote else quote
        elif c in "\"'":
            quote = c
        elif c in "[{":
            depth += 1
        elif c in "]}":
            depth -= 1
        elif c == "," and depth == 0:
            items.append(values[start:i].strip())
            start = i + 1
    items.append(values[start:].strip())
    return [item for item in items if item]


def _value(item: str) -> Any:
    """A TOML value, or the text itself (``rkf45`` needs no quotes)."""
    try:
        return tomllib.loads(f"v = {item}")["v"]
    except tomllib.TOMLDecodeError:
        return item


def points(
    parameters: Mapping[str, Sequence[Any] | Range],
    *,
    mode: str = "grid",
    samples: int | None = None,
    seed: int = 0,
) -> list[dict[str, Any]]:
    """The sweep's points, in order: each a mapping path → value. Lists combine by `mode`
    (``grid``: every combination, the last path varying fastest; ``zip``: the i-th values
    together, lists of one length); ranges give `samples` random draws (seeded by `seed`),
    each drawn point combined with the lists' points."""
    if mode not in MODES:
        raise GelatinaError(f"mode = {mode!r} is invalid: use one of {', '.join(map(repr, MODES))}")
    if not parameters:
        raise GelatinaError("a sweep needs at least one parameter, e.g. {'materials.jelly.young': [1e4, 1e5]}")
    lists = {p: list(v) for p, v in parameters.items() if not isinstance(v, Range)}
    ranges = {p: v for p, v in parameters.items() if isinstance(v, Range)}
    for p, v in lists.items():
        if not v:
            raise GelatinaError(f"parameter {p}: give at least one value")
    if ranges and not samples:
        raise GelatinaError(f"parameters {', '.join(ranges)} are ranges: give the number of samples to draw")
    if samples is not None and samples < 1:
        raise GelatinaError(f"samples = {samples} is invalid: use a positive number")
    if mode == "zip":
        lengths = {p: len(v) for p, v in lists.items()}
        if len(set(lengths.values())) > 1:
            shown = ", ".join(f"{p}: {n}" for p, n in lengths.items())
            raise GelatinaError(f"zip needs lists of one length; got {shown}")
        listed = [dict(zip(lists, row, strict=True)) for row in zip(*lists.values(), strict=True)] if lists else [{}]
    else:
        listed = [dict(zip(lists, row, strict=True)) for row in itertools.product(*lists.values())]
    if not ranges:
        return listed
    rng = np.random.default_rng(seed)
    draws = {p: r.draw(rng, samples or 0) for p, r in ranges.items()}
    drawn = [{p: draws[p][k] for p in ranges} for k in range(samples or 0)]
    return [d | point for d in drawn for point in listed]


def base_document(source: Any) -> dict[str, Any]:
    """The scene file's document of a Scene or a scene file's path, complete (meshes inline), so
    that each point's scene stands alone wherever it runs."""
    from gelatina.scene import Scene

    scene = source if isinstance(source, Scene) else Scene.from_toml(Path(source))
    return tomllib.loads(scene.to_toml())


def apply(document: dict[str, Any], point: Mapping[str, Any]) -> dict[str, Any]:
    """A copy of `document` with each path of `point` set to its value."""
    out = copy.deepcopy(document)
    for path, value in point.items():
        parts = path.split(".")
        node: Any = out
        for k, part in enumerate(parts):
            last = k == len(parts) - 1
            where = ".".join(parts[: k + 1])
            if isinstance(node, list):
                index = _list_index(node, part, where)
                if last:
                    node[index] = value
                else:
                    node = node[index]
            elif isinstance(node, dict):
                if last:
                    node[part] = value
                elif part not in node:
                    if k == 0:
                        node[part] = {}
                    else:
                        raise GelatinaError(f"parameter {path}: the scene has no {where} (it has {', '.join(node)})")
                node = node[part] if not last else node
            else:
                raise GelatinaError(f"parameter {path}: {'.'.join(parts[:k])} is a value, not a table")
    return out


def _list_index(items: list[Any], part: str, where: str) -> int:
    if part.isdigit() and int(part) < len(items):
        return int(part)
    for i, item in enumerate(items):
        if isinstance(item, dict) and item.get("name") == part:
            return i
    names = [str(x.get("name")) for x in items if isinstance(x, dict) and "name" in x]
    raise GelatinaError(
        f"parameter path {where}: no item {part!r}; use an index below {len(items)}"
        + (f" or a name ({', '.join(names)})" if names else "")
    )
