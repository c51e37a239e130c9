"""TOML text for the documents gelatina writes (scene files): tables, arrays of tables, and
values that are booleans, integers, floats, strings, lists and inline tables.

Written here rather than with a TOML library because of the layout: a scene file's vectors on
one line (``position = [-1.3, 0.0, 0.0]``) and an inline mesh one row per line, which is how
people write them and read them; ``tomli-w`` puts every array element on its own line. The
output is checked by reading it back with :mod:`tomllib` (tests/test_scene_writer.py): floats
are Python's shortest round-trip text, so each reads back as the same double.
"""

from __future__ import annotations

import math
import re
from typing import Any

__all__ = ["dumps"]

#: Keys written bare; others are quoted.
_BARE_KEY = re.compile(r"[A-Za-z0-9_-]+")
#: Characters a basic string escapes, and the short escapes TOML has.
_ESCAPED = re.compile(r'[\\"\x00-\x1f\x7f]')
_ESCAPES = {"\\": "\\\\", '"': '\\"', "\n": "\\n", "\t": "\\t", "\r": "\\r", "\b": "\\b", "\f": "\\f"}


def dumps(document: dict[str, Any]) -> str:
    """The document as TOML: scalars and inline values of the top level first, then each
    table (``[name]``, its own sub-tables ``[name.sub]``) and array of tables (``[[name]]``)."""
    out: list[str] = []
    _table(document, [], out)
    return "\n".join(out).lstrip("\n") + "\n"


def _table(table: dict[str, Any], path: list[str], out: list[str]) -> None:
    # A table of tables (materials) writes each as [materials.NAME]; below the top level other
    # dicts are inline (mesh = { primitive = "torus" }).
    namespace = bool(path) and bool(table) and all(isinstance(v, dict) for v in table.values())
    nested = {
        k: v
        for k, v in table.items()
        if (isinstance(v, dict) and (not path or namespace)) or (not path and _is_table_array(v))
    }
    for key, value in table.items():
        if key not in nested:
            out.append(f"{_key(key)} = {_value(value)}")
    for key, value in nested.items():
        name = ".".join(_key(p) for p in [*path, key])
        if isinstance(value, dict):
            if not (value and all(isinstance(v, dict) for v in value.values())):
                out.extend(["", f"[{name}]"])
            _table(value, [*path, key], out)
        else:
            for item in value:
                out.extend(["", f"[[{name}]]"])
                _table(item, [*path, key], out)


def _is_table_array(v: Any) -> bool:
    return isinstance(v, list) and bool(v) and all(isinstance(x, dict) for x in v)


def _key(k: str) -> str:
    return k if _BARE_KEY.fullmatch(k) else _string(k)


def _string(s: str) -> str:
    """A TOML basic string: backslash, quote and the control characters TOML forbids raw
    (U+0000–U+001F, U+007F) escaped."""
    return '"' + _ESCAPED.sub(lambda m: _ESCAPES.get(m[0], f"\\u{ord(m[0]):04x}"), s) + '"'


def _value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return _string(v)
    if isinstance(v, list | tuple):
        if len(v) > 1 and all(isinstance(x, list | tuple) and x for x in v):
            # Rows (a mesh's vertices or tets, keyframes): one per line.
            return "[\n" + "".join(f"    {_value(x)},\n" for x in v) + "]"
        return "[" + ", ".join(_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{_key(k)} = {_value(x)}" for k, x in v.items()) + " }" if v else "{}"
    raise TypeError(f"a {type(v).__name__} has no TOML form: {v!r}")
