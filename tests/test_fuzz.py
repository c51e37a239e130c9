"""Fuzzing the user-facing inputs (hypothesis): meshes of every wrong kind, scene files generated
from the schema's tables and keys and from the examples mutated, recordings cut at every byte and
with bytes flipped, CCD queries, triangle soups. Every case ends in a valid result or a clear
gelatina error — never a traceback from inside the package, a panic, a hang (each case has a
deadline) or a memory blow-up (the process's peak is bounded). The case counts are bounded so CI
runs them in about a minute; failures found become the `@example`s and regular tests below."""

from __future__ import annotations

import json
import math
import os
import resource
import textwrap
from datetime import timedelta
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import tomllib
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

import gelatina as gel
from conftest import EXAMPLES
from gelatina import scene_file
from gelatina.scene_file import parse_scene
from gelatina.vocabulary import (
    IMPACTS,
    INTEGRATORS,
    INTERPOLATIONS,
    LINEAR_SOLVERS,
    MASS_KINDS,
    MASS_SOLVERS,
    MATERIALS,
)

#: Every case must end within this (a hang is a failure).
CASE_DEADLINE = timedelta(seconds=5)
FUZZ = settings(max_examples=150, deadline=CASE_DEADLINE, suppress_health_check=[HealthCheck.too_slow])

# Meshes -------------------------------------------------------------------------------------

hostile_float = st.one_of(
    st.floats(-10, 10),
    st.sampled_from([0.0, -0.0, 1e-300, 5e-324, 1e300, -1e300, 1e154, math.nan, math.inf, -math.inf]),
)
array_like = st.one_of(
    st.lists(st.lists(hostile_float, min_size=0, max_size=5), max_size=8),  # ragged or wrong widths
    st.lists(st.tuples(hostile_float, hostile_float, hostile_float), max_size=10),
    st.just("vertices"),
    st.just(None),
    st.lists(st.text(max_size=2), max_size=3),
)
index_like = st.one_of(
    st.lists(st.tuples(*[st.integers(-3, 12)] * 4), max_size=6),
    st.lists(st.tuples(*[st.floats(-1, 12)] * 4), max_size=4),  # float indices, NaN included
    st.lists(st.lists(st.integers(0, 9), max_size=6), max_size=4),  # wrong widths
    st.lists(st.tuples(*[st.integers(2**40, 2**62)] * 4), max_size=2),  # huge indices
    st.just([[0, 1, 2, 3]]),
)


def _array(value: Any, dtype: Any) -> Any:
    try:
        return np.asarray(value, dtype=dtype)
    except (TypeError, ValueError, OverflowError):
        return value  # as given: the package must reject it itself


@FUZZ
@given(vertices=array_like, tets=index_like, as_arrays=st.booleans())
@example(vertices=[[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1e-300]], tets=[[0, 1, 2, 3]], as_arrays=True)
@example(vertices=[[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], tets=[[0, 1, 2, 3], [0, 1, 2, 3]], as_arrays=True)
def test_any_mesh_input_is_a_mesh_or_a_clear_error(vertices: Any, tets: Any, as_arrays: bool) -> None:
    v = _array(vertices, np.float64) if as_arrays else vertices
    t = _array(tets, np.int64) if as_arrays else tets
    try:
        mesh = gel.mesh.TetMesh(v, t)
    except gel.GelatinaError as e:
        assert str(e)
        return
    assert np.all(np.isfinite(mesh.vertices)) and np.all(mesh.tet_volumes > 0)
    scene = gel.Scene()
    try:
        scene.add_body(mesh, gel.Material(young=1e5, poisson=0.3))
        scene.build()
    except gel.GelatinaError as e:
        assert str(e)


@FUZZ
@given(
    points=st.lists(st.tuples(hostile_float, hostile_float, hostile_float), min_size=0, max_size=12),
    faces=st.lists(st.tuples(*[st.integers(-1, 12)] * 3), max_size=16),
)
def test_any_triangle_soup_is_repaired_or_refused_clearly(points: list[Any], faces: list[Any]) -> None:
    try:
        surface, report = gel.mesh.repair_surface(
            np.asarray(points, float).reshape(-1, 3), np.asarray(faces).reshape(-1, 3)
        )
    except gel.GelatinaError as e:
        assert str(e)
        return
    assert len(surface.faces) and report.faces == len(faces)


# Scene files --------------------------------------------------------------------------------

#: The examples as documents (those that read other files left out: their paths would point
#: nowhere from a temporary folder).
BASES = [tomllib.loads(p.read_text()) for p in sorted(EXAMPLES.glob("*.toml")) if "file =" not in p.read_text()]


def _key(k: str) -> str:
    return k if k and all(c.isalnum() or c in "_-" for c in k) else json.dumps(k)


def _value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf") if math.isinf(v) else repr(v)
    if isinstance(v, int):
        return str(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{_key(k)} = {_value(x)}" for k, x in v.items()) + " }"
    raise TypeError(v)


def toml_text(doc: dict[str, Any]) -> str:
    """A TOML document: top tables as [name], lists of tables as [[name]], the rest inline."""
    lines = []
    for name, table in doc.items():
        if isinstance(table, dict):
            lines.append(f"[{_key(name)}]")
            lines += [f"{_key(k)} = {_value(v)}" for k, v in table.items()]
        elif isinstance(table, list) and table and all(isinstance(t, dict) for t in table):
            for t in table:
                lines.append(f"[[{_key(name)}]]")
                lines += [f"{_key(k)} = {_value(v)}" for k, v in t.items()]
        else:
            lines.insert(0, f"{_key(name)} = {_value(table)}")
    return "\n".join(lines) + "\n"


def write_document(doc: dict[str, Any], folder: Path) -> tuple[str, Path] | None:
    """The document as TOML text, written to `folder`/scene.toml; None when TOML cannot express
    it."""
    try:
        text = toml_text(doc)
    except TypeError:
        return None
    path = folder / "scene.toml"
    path.write_text(text, encoding="utf-8")
    return text, path


leaf_values = st.one_of(
    hostile_float,
    st.integers(-(2**70), 2**70),
    st.booleans(),
    st.text(max_size=20),
    st.text(min_size=5000, max_size=6000, alphabet="aé漢🙂"),
    st.lists(hostile_float, max_size=4),
    st.just({}),
    st.just([]),
)


@st.composite
def mutated_documents(draw: st.DrawFn) -> dict[str, Any]:
    doc = json.loads(json.dumps(draw(st.sampled_from(BASES))))  # a deep copy
    for _ in range(draw(st.integers(1, 4))):
        # Walk to a random table (or list of tables) and mutate one of its entries.
        node: Any = doc
        for _ in range(draw(st.integers(0, 3))):
            children = list(node.items()) if isinstance(node, dict) else list(enumerate(node))
            containers = [c for _, c in children if isinstance(c, dict | list) and c]
            if not containers:
                break
            node = draw(st.sampled_from(containers))
        if isinstance(node, list):
            if node:
                node[draw(st.integers(0, len(node) - 1))] = draw(leaf_values)
            continue
        action = draw(st.sampled_from(["replace", "delete", "add", "unicode key"]))
        keys = list(node)
        if action == "replace" and keys:
            node[draw(st.sampled_from(keys))] = draw(leaf_values)
        elif action == "delete" and keys:
            del node[draw(st.sampled_from(keys))]
        elif action == "add":
            node[draw(st.sampled_from(["mystery", "fps", "young", "mesh", "bodies", "materials"]))] = draw(leaf_values)
        else:
            node["ключ ünïcode"] = draw(leaf_values)
    return doc


@FUZZ
@given(doc=mutated_documents())
def test_any_mutated_scene_file_is_a_scene_or_a_scene_error(
    doc: dict[str, Any], tmp_path_factory: pytest.TempPathFactory
) -> None:
    written = write_document(doc, tmp_path_factory.mktemp("fuzz"))
    if written is None:
        return
    text, path = written
    try:
        scene = parse_scene(text, path)
    except gel.GelatinaError as e:
        assert str(e)
        return
    assert scene.bodies


# Scene files generated from the schema itself: every table and key the parser knows, with values
# that are often plausible (so that the documents get past the first checks into the scene and the
# engine's model) and sometimes hostile.

#: Single tables and lists of tables of the schema, with their keys.
SCHEMA_TABLES = {
    "scene": scene_file.SCENE_KEYS,
    "simulation": scene_file.SIMULATION_KEYS,
    "drag": scene_file.DRAG_KEYS,
    "constraints": scene_file.CONSTRAINTS_KEYS,
}
SCHEMA_LISTS = {table: (keys, required) for table, keys, _, required, _ in scene_file._CALLS if table != "obstacles"}
#: The generated documents' bodies and their material.
BODY_NAMES = ["a", "b"]
MATERIAL_NAME = "soft"
#: The process's peak resident memory may not pass this during the fuzzing (a case asking for
#: unbounded memory, a box of 10^15 cells, fails it or is refused first).
FUZZ_MEMORY_LIMIT_BYTES = 4 << 30

_vec3 = st.lists(st.floats(-1, 1), min_size=3, max_size=3)
_vertices = st.one_of(st.integers(0, 3), st.lists(st.integers(0, 3), min_size=1, max_size=4, unique=True))
#: Values of the kind each key takes (by its name), so that documents get past the type checks.
TYPED_VALUES: dict[str, Any] = {
    **dict.fromkeys(
        ["position", "rotation", "velocity", "angular_velocity", "gravity", "point", "normal", "axis", "pivot"], _vec3
    ),
    **dict.fromkeys(["wind", "anchor", "force"], _vec3),
    "size": st.lists(st.floats(0.05, 1), min_size=3, max_size=3),
    "cells": st.lists(st.integers(1, 3), min_size=3, max_size=3),
    **dict.fromkeys(["segments", "sides"], st.integers(3, 10)),
    "tets_per_cube": st.sampled_from([5, 6]),
    **dict.fromkeys(["vertices", "vertex", "vertex_a", "vertex_b", "pin"], _vertices),
    "tet": st.integers(0, 10),
    **dict.fromkeys(["body", "body_a", "body_b", "host"], st.sampled_from(BODY_NAMES)),
    "name": st.sampled_from(["s1", "s2"]),
    "material": st.just(MATERIAL_NAME),
    "bodies": st.lists(st.sampled_from(BODY_NAMES), min_size=1, max_size=2),
    **dict.fromkeys(
        ["keyframes", "anchor_keyframes"], st.lists(st.tuples(st.floats(0, 1), _vec3).map(list), min_size=1, max_size=3)
    ),
    "young": st.floats(1e4, 1e6),
    "poisson": st.floats(0, 0.45),
    "density": st.floats(100, 2000),
    "fps": st.floats(10, 120),
    "duration": st.floats(0.01, 0.1),
    **dict.fromkeys(["collide", "store_velocities", "store_energy_density", "static"], st.booleans()),
    "model": st.sampled_from(MATERIALS),
    "integrator": st.sampled_from(INTEGRATORS),
    "impact": st.sampled_from(IMPACTS),
    "interpolation": st.sampled_from(INTERPOLATIONS),
    "rtol": st.floats(1e-6, 1e-2),
    "atol": st.floats(1e-9, 1e-4),
    **dict.fromkeys(["restitution", "friction", "static_friction", "newton_tolerance"], st.floats(0.01, 1)),
    "newton_max_iterations": st.integers(1, 50),
    **dict.fromkeys(["max_step", "fixed_step", "impulse_at"], st.floats(1e-3, 1e-2)),
    "major_radius": st.floats(0.5, 1),
    "minor_radius": st.floats(0.05, 0.3),
    "mass": st.sampled_from(MASS_KINDS),
    "mass_solver": st.sampled_from(MASS_SOLVERS),
    "linear_solver": st.sampled_from(LINEAR_SOLVERS),
}
#: Keys left out of generated documents: files (none exist beside them), tags of meshes that
#: have none, and parameter sets the materials get whole.
SCHEMA_SKIPPED = {
    *("file", "render_surface", "regions", "prim", "output", "alpha", "beta", "collision", "contact", "step_control")
}
#: The draw of 0…19 that makes a value hostile.
HOSTILE_DRAW = 7
#: Any other key: a number.
OTHER_VALUES = st.floats(0, 2)


def _table_of(draw: st.DrawFn, keys: dict[str, Any], most: int = 4, required: tuple[str, ...] = ()) -> dict[str, Any]:
    """The `required` keys and some others of `keys`, each with a value of its kind (one in
    twenty hostile)."""
    optional = sorted(set(keys) - SCHEMA_SKIPPED - set(required))
    chosen = (
        [*required, *draw(st.lists(st.sampled_from(optional), max_size=most, unique=True))] if optional else [*required]
    )
    return {
        # Hypothesis favours the ends of a range: the hostile choice is one in its middle.
        k: draw(leaf_values if draw(st.integers(0, 19)) == HOSTILE_DRAW else TYPED_VALUES.get(k, OTHER_VALUES))
        for k in chosen
    }


@st.composite
def schema_documents(draw: st.DrawFn) -> dict[str, Any]:
    # A valid parameter set (Young's modulus and Poisson's ratio) that other keys may change.
    materials = {MATERIAL_NAME: {"young": 1e5, "poisson": 0.3} | _table_of(draw, scene_file.MATERIAL_KEYS, 2)}
    bodies = []
    for name in BODY_NAMES:
        primitive = draw(st.sampled_from(sorted(scene_file.MESH_KEYS)))
        body = _table_of(draw, scene_file.BODY_KEYS, most=3)
        body["name"] = name
        body.setdefault("material", MATERIAL_NAME)
        body.setdefault("mesh", {"primitive": primitive} | _table_of(draw, scene_file.MESH_KEYS[primitive], most=3))
        bodies.append(body)
    doc: dict[str, Any] = {"materials": materials, "bodies": bodies}
    for table, keys in SCHEMA_TABLES.items():
        if draw(st.booleans()):
            doc[table] = _table_of(draw, keys, 2)
    for table, (keys, required) in SCHEMA_LISTS.items():
        if draw(st.integers(0, 9)) == HOSTILE_DRAW:
            doc[table] = [_table_of(draw, keys, 2, required) for _ in range(draw(st.integers(1, 2)))]
    return doc


@FUZZ
@given(doc=schema_documents())
def test_any_scene_file_from_the_schema_is_a_model_or_a_scene_error(
    doc: dict[str, Any], tmp_path_factory: pytest.TempPathFactory
) -> None:
    written = write_document(doc, tmp_path_factory.mktemp("schema"))
    if written is None:
        return
    text, path = written
    try:
        scene = parse_scene(text, path)
        model = scene.build()
    except gel.GelatinaError as e:
        assert str(e)
    else:
        assert model.vertex_count > 0
    assert resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024 < FUZZ_MEMORY_LIMIT_BYTES


def test_found_a_primitive_of_10_to_the_15_cells_is_refused_not_allocated(tmp_path: Path) -> None:
    # Found by the schema fuzzer's integers: a box of [100000, 100000, 100000] cells aborted the
    # process allocating 24 PB; now the engine's primitive limit refuses it by name.
    text = textwrap.dedent(
        """
        [materials.soft]
        young = 1e5
        poisson = 0.3
        [[bodies]]
        name = "a"
        material = "soft"
        mesh = { primitive = "box", cells = [100000, 100000, 100000] }
        """
    )
    with pytest.raises(gel.GelatinaError, match=r"cells.*at most 10,000,000 tets"):
        parse_scene(text, tmp_path / "scene.toml").build()


def test_every_example_document_round_trips_through_the_writer(tmp_path: Path) -> None:
    # The fuzzer's starting points are valid: its mutations are what make them invalid.
    for doc in BASES:
        parse_scene(toml_text(doc), tmp_path / "scene.toml")
    assert len(BASES) >= 8


# Recordings ---------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def small_recording(tmp_path_factory: pytest.TempPathFactory) -> bytes:
    scene = gel.Scene()
    scene.add_body(gel.mesh.single_tet(), gel.Material(young=1e5, poisson=0.3))
    out = tmp_path_factory.mktemp("small") / "small.h5"
    scene.simulate(duration=0.1, fps=20, output=out, store_velocities=False)
    return out.read_bytes()


def _load_or_clear_error(path: Path) -> gel.Recording | None:
    try:
        return gel.load(path)
    except gel.RecordingError as e:
        assert str(e).startswith(str(path))
        return None


def test_a_recording_cut_at_every_byte_offset_reads_or_says_it_is_damaged(
    small_recording: bytes, tmp_path: Path
) -> None:
    path = tmp_path / "cut.h5"
    path.write_bytes(small_recording)
    readable = 0
    # From the end down, one byte shorter each time (truncating is cheaper than rewriting).
    for k in range(len(small_recording) - 1, -1, -1):
        os.truncate(path, k)
        rec = _load_or_clear_error(path)
        if rec is not None:
            readable += 1
            assert rec.frame_count <= 3 and np.all(np.isfinite(rec.positions))
    print(f"{len(small_recording)} offsets, {readable} readable")
    assert readable == 0  # any cut loses the superblock's end-of-file, which is checked


@settings(max_examples=300, deadline=CASE_DEADLINE, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(flips=st.lists(st.tuples(st.integers(0, 10**9), st.integers(1, 255)), min_size=1, max_size=4))
def test_a_recording_with_bytes_flipped_reads_or_says_it_is_damaged(
    small_recording: bytes, tmp_path_factory: pytest.TempPathFactory, flips: list[tuple[int, int]]
) -> None:
    data = bytearray(small_recording)
    for offset, mask in flips:
        data[offset % len(data)] ^= mask
    path = tmp_path_factory.mktemp("flip") / "flipped.h5"
    path.write_bytes(bytes(data))
    rec = _load_or_clear_error(path)
    if rec is not None:
        assert rec.frame_count <= 3


# CCD queries --------------------------------------------------------------------------------


@FUZZ
@given(
    queries=st.one_of(
        st.lists(st.lists(st.tuples(hostile_float, hostile_float, hostile_float), min_size=8, max_size=8), max_size=6),
        st.lists(st.lists(hostile_float, max_size=5), max_size=3),
        st.just("queries"),
    ),
    min_distance=st.one_of(st.just(0.0), hostile_float),
)
def test_any_ccd_query_is_an_answer_or_a_clear_error(queries: Any, min_distance: float) -> None:
    for fn in (gel.collision.ccd_vertex_face, gel.collision.ccd_edge_edge):
        try:
            hit, toi = fn(_array(queries, np.float64), min_distance=min_distance)
        except gel.GelatinaError as e:
            assert str(e)
            continue
        q = np.asarray(queries, dtype=np.float64)
        finite = np.all(np.isfinite(q), axis=(1, 2))
        assert hit.shape == toi.shape == (len(q),)
        assert np.all((toi[hit & finite] >= 0) & (toi[hit & finite] <= 1))


def test_lookup3_matches_the_checksum_hdf5_wrote(small_recording: bytes) -> None:
    from gelatina.hdf5_check import lookup3

    # The superblock's last four bytes are HDF5's lookup3 of the 44 before (8-byte offsets).
    assert lookup3(small_recording[:44]) == int.from_bytes(small_recording[44:48], "little")
    # Jenkins' published check value: hashlittle("", 0) = 0xdeadbeef.
    assert lookup3(b"") == 0xDEADBEEF


# Failures the fuzzers found, kept as regular tests.


def test_found_non_numeric_mesh_arrays_are_a_clear_error() -> None:
    with pytest.raises(gel.GelatinaError, match=r"vertices must be an \(n, 3\) array of numbers"):
        gel.mesh.TetMesh("vertices", [[0, 1, 2, 3]])
    with pytest.raises(gel.GelatinaError, match=r"tets must be a \(k, 4\) array of vertex indices"):
        gel.mesh.TetMesh(np.eye(4, 3), [["a", "b", "c", "d"]])
    with pytest.raises(gel.GelatinaError, match="queries must be a"):
        gel.collision.ccd_vertex_face([[1, 2], [3]])


def test_found_a_table_as_primitive_name_is_a_scene_error(tmp_path: Path) -> None:
    text = '[materials.m]\nyoung = 1e5\npoisson = 0.3\n[[bodies]]\nmaterial = "m"\nmesh = { primitive = { a = 1 } }\n'
    with pytest.raises(gel.SceneError, match=r"bodies\[0\]\.mesh\.primitive: must be one of 'torus'"):
        parse_scene(text, tmp_path / "s.toml")


@pytest.mark.parametrize("offset", [8, 9, 10, 11, 20, 44])
def test_found_a_damaged_superblock_is_refused_not_opened(small_recording: bytes, tmp_path: Path, offset: int) -> None:
    # HDF5 waited forever on some of these (a cut inside the superblock, a changed version or
    # field); the superblock's checksum and fields are checked before HDF5 sees the file.
    data = bytearray(small_recording)
    data[offset] ^= 0x01
    path = tmp_path / "damaged.h5"
    path.write_bytes(bytes(data))
    with pytest.raises(gel.RecordingError, match="damaged"):
        gel.load(path)
    path.write_bytes(small_recording[:offset])
    with pytest.raises(gel.RecordingError, match="truncated or damaged"):
        gel.load(path)
