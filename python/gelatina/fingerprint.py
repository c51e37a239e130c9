"""A scene's fingerprint: the SHA-256 of everything its model is built from, so that a resumed run
can tell that it goes on with the scene that wrote the recording (docs/reliability.md).

The model's specification (:class:`gelatina.specs.ModelSpec`: every body's vertices, tets,
materials and contact settings, the loads, constraints, prescribed paths, colliders and
tunables) is walked into one canonical byte string: floats by their exact bits, arrays by dtype,
shape and bytes, mappings in key order. Force callbacks are identified by their code, constants
and the numbers and arrays they capture (a change to a global they read is not seen).
"""

from __future__ import annotations

import dataclasses
import enum
import functools
import hashlib
import inspect
import struct
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from gelatina import _core

__all__ = ["fingerprint"]

#: The getters that say everything about an engine material.
MATERIAL_FIELDS = ("model", "parameters", "moduli", "density", "shear_viscosity", "bulk_viscosity")


def fingerprint(value: Any) -> str:
    """The SHA-256 (hex) of `value`'s canonical bytes."""
    digest = hashlib.sha256()
    _feed(value, digest.update)
    return digest.hexdigest()


def _feed(value: Any, out: Callable[[bytes], object]) -> None:
    """Writes `value` as tagged, length-prefixed bytes: two different values never write the same
    bytes (each item says its kind and, for containers, its size)."""

    def tagged(tag: bytes, payload: bytes) -> None:
        out(tag + struct.pack("<Q", len(payload)) + payload)

    if value is None:
        out(b"N")
    elif isinstance(value, bool | np.bool_):
        out(b"B1" if value else b"B0")
    elif isinstance(value, int | np.integer):
        tagged(b"I", str(int(value)).encode())
    elif isinstance(value, float | np.floating):
        out(b"F" + struct.pack("<d", float(value)))
    elif isinstance(value, str):
        tagged(b"S", value.encode())
    elif isinstance(value, bytes):
        tagged(b"Y", value)
    elif isinstance(value, enum.Enum):
        tagged(b"E", f"{type(value).__qualname__}.{value.name}".encode())
    elif isinstance(value, np.ndarray):
        array = np.ascontiguousarray(value)
        tagged(b"A", f"{array.dtype.str}{array.shape}".encode() + array.tobytes())
    elif isinstance(value, _core.Material):
        out(b"M")
        for name in MATERIAL_FIELDS:
            field = getattr(value, name)
            _feed(field() if callable(field) else field, out)
    elif dataclasses.is_dataclass(value) and not isinstance(value, type):
        tagged(b"D", type(value).__qualname__.encode())
        for f in dataclasses.fields(value):
            _feed(f.name, out)
            _feed(getattr(value, f.name), out)
    elif isinstance(value, Mapping):
        tagged(b"m", str(len(value)).encode())
        for key in sorted(value, key=repr):
            _feed(key, out)
            _feed(value[key], out)
    elif isinstance(value, list | tuple):
        tagged(b"L", str(len(value)).encode())
        for item in value:
            _feed(item, out)
    elif callable(value):
        _feed_callable(value, out)
    else:
        # Anything else by its type and text: an address in it makes the fingerprint differ
        # from process to process, so a resume is refused rather than run with another scene.
        tagged(b"R", f"{type(value).__qualname__}:{value!r}".encode())


def _feed_callable(fn: Callable[..., Any], out: Callable[[bytes], object]) -> None:
    """A function by its name, code and constants, and what its closure captures (numbers,
    strings and arrays; other captured objects by their type)."""
    out(b"C")
    if isinstance(fn, functools.partial):
        _feed_callable(fn.func, out)
        _feed(tuple(_plain(a) for a in fn.args), out)
        _feed({k: _plain(v) for k, v in fn.keywords.items()}, out)
        return
    _feed(f"{getattr(fn, '__module__', '')}.{getattr(fn, '__qualname__', type(fn).__qualname__)}", out)
    owner = getattr(fn, "__self__", None)
    if owner is not None and hasattr(owner, "__dict__"):
        # A bound method: its object's fields too.
        _feed({k: _plain(v) for k, v in vars(owner).items()}, out)
    code = getattr(fn, "__code__", None)
    if code is None:
        # A callable object: its class's __call__ (when written in Python) and its own fields.
        call = inspect.getattr_static(type(fn), "__call__", None)
        if getattr(call, "__code__", None) is not None:
            _feed_callable(call, out)
        _feed({k: _plain(v) for k, v in vars(fn).items()} if hasattr(fn, "__dict__") else None, out)
        return
    _feed(code.co_code, out)
    _feed(tuple(_plain(c) for c in code.co_consts), out)
    _feed(tuple(_plain(cell.cell_contents) for cell in fn.__closure__ or ()), out)


def _plain(value: Any) -> Any:
    """Captured values that fingerprint as themselves (numbers, strings, arrays, containers of
    them); a code object by its bytes; the rest by their type's name."""
    if isinstance(value, type(_plain.__code__)):
        return value.co_code
    if value is None or isinstance(value, bool | int | float | str | bytes | np.ndarray | np.generic):
        return value
    if isinstance(value, list | tuple):
        return tuple(_plain(v) for v in value)
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    return f"<{type(value).__qualname__}>"
