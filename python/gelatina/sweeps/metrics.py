"""What a sweep measures in each run, beside its status and counts: named built-ins, or any
function of the recording returning a number or a mapping name → number (one column each)."""

from __future__ import annotations

import importlib
from collections.abc import Callable, Mapping
from typing import TYPE_CHECKING, Any

import numpy as np

from gelatina.errors import GelatinaError

if TYPE_CHECKING:
    from gelatina.recording import Recording

__all__ = ["BUILTIN", "Metric", "evaluate", "resolve"]

#: A metric: recording → a number, or a mapping name → number.
Metric = Callable[["Recording"], "float | Mapping[str, float]"]


def lowest_point(rec: Recording) -> float:
    """The lowest z any vertex reached over the run [m]."""
    return float(rec.positions[..., 2].min())


def final_centre(rec: Recording) -> dict[str, float]:
    """The mean vertex position of the last frame [m], as x, y, z."""
    c = rec.positions[-1].mean(axis=0)
    return {"x": float(c[0]), "y": float(c[1]), "z": float(c[2])}


def max_strain_energy(rec: Recording) -> float:
    """The largest elastic (strain) energy of any frame [J]."""
    return float(np.max(rec.energy.elastic))


def final_kinetic_energy(rec: Recording) -> float:
    """The kinetic energy of the last frame [J]."""
    return float(rec.energy.kinetic[-1])


#: The built-in metrics by the name `--metric` takes.
BUILTIN: dict[str, Metric] = {
    "lowest_point": lowest_point,
    "final_centre": final_centre,
    "max_strain_energy": max_strain_energy,
    "final_kinetic_energy": final_kinetic_energy,
}


def resolve(spec: str | Metric) -> tuple[str, Metric]:
    """A metric's column name and function: a built-in's name, ``module:function`` (importable
    where the runs run), or a function (named by its ``__name__``)."""
    if callable(spec):
        return str(getattr(spec, "__name__", "metric")), spec
    if spec in BUILTIN:
        return spec, BUILTIN[spec]
    module, sep, name = spec.partition(":")
    if not sep:
        raise GelatinaError(
            f"unknown metric {spec!r}: use one of {', '.join(BUILTIN)} or module:function (a function of the recording)"
        )
    try:
        fn = getattr(importlib.import_module(module), name)
    except (ImportError, AttributeError) as e:
        raise GelatinaError(f"metric {spec!r}: cannot import it ({e})") from None
    if not callable(fn):
        raise GelatinaError(f"metric {spec!r} is not a function")
    return name, fn


def evaluate(specs: tuple[str | Metric, ...], rec: Recording) -> dict[str, Any]:
    """Each metric's column(s) for `rec`: NAME, or NAME_KEY for a metric returning a mapping. A
    metric that raises gives its error as the column's value, so one bad metric keeps the run."""
    out: dict[str, Any] = {}
    for spec in specs:
        name, fn = resolve(spec)
        try:
            value = fn(rec)
        except Exception as e:  # a user's function: any error is reported in its column
            out[name] = f"error: {type(e).__name__}: {e}"
            continue
        if isinstance(value, Mapping):
            out |= {f"{name}_{k}": float(v) for k, v in value.items()}
        else:
            out[name] = float(value)
    return out
