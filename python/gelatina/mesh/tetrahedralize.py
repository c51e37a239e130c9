"""Tet meshes from triangle surfaces: fTetWild (``pytetwild``, MPL-2.0) by default, TetGen
(``tetgen``, AGPL-3.0) on request.

fTetWild is robust to dirty input (self-intersections, near-degenerate triangles): it meshes
the inside of the surface by winding number and keeps the boundary within an envelope ε of the
input. TetGen conforms exactly to the input but needs a clean, non-self-intersecting surface;
its licence (AGPL-3.0) binds programs that link it, which is why it is only an opt-in extra.

The surface is checked and repaired first (:func:`gelatina.mesh.repair_surface`); the
result's ``source_surface`` is the repaired input, which a body uses as its render surface.
"""

from __future__ import annotations

import importlib.machinery
import importlib.util
import math
import os
import tempfile
import warnings
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from gelatina import _core
from gelatina.errors import GelatinaError
from gelatina.mesh.surface_check import repair_surface
from gelatina.mesh.tet_mesh import TetMesh

__all__ = [
    "BACKENDS",
    "DEFAULT_EDGE_FRACTION",
    "DEFAULT_EPSILON",
    "SurfaceWarning",
    "TetrahedralizeOptions",
    "tetrahedralize",
]


class SurfaceWarning(UserWarning):
    """A surface was repaired before tetrahedralizing, or has something worth knowing."""


#: The tetrahedralizers: name → (Python package, licence, extra that installs it).
BACKENDS = {
    "ftetwild": ("pytetwild", "MPL-2.0", "mesh"),
    "tetgen": ("tetgen", "AGPL-3.0", "tetgen"),
}
#: The most tets a tetrahedralization may make: the engine's limit for primitives.
MAX_TETS: int = _core.MAX_PRIMITIVE_TETS
#: fTetWild's defaults: target edge length as a fraction of the bounding-box diagonal, and the
#: envelope, the largest distance of the output's boundary from the input surface, as the same
#: fraction.
DEFAULT_EDGE_FRACTION = 0.05
DEFAULT_EPSILON = 1e-3
#: fTetWild stops optimizing once every tet's AMIPS energy is below this (its default, 10, keeps
#: dihedral angles well away from 0°: the smallest altitude, hence the explicit step, stays
#: a fair fraction of the edge length).
FTETWILD_STOP_ENERGY = 10.0
#: fTetWild's optimization passes (its default).
FTETWILD_ITERATIONS = 80
#: TetGen's radius–edge ratio bound for quality tets (its -q default).
TETGEN_RADIUS_EDGE = 2.0
#: fTetWild's log level: 6 is silent.
FTETWILD_SILENT = 6


def regular_tet_edge(volume: float) -> float:
    """Edge length of the regular tet of `volume`: V = a³ / (6√2)."""
    return float((6.0 * math.sqrt(2.0) * volume) ** (1.0 / 3.0))


class TetrahedralizeOptions:
    """The knobs, checked: at most one of ``edge_length`` [m] and ``max_volume`` [m³] (the
    latter taken as the regular tet's edge), ``epsilon`` (envelope, fraction of the
    bounding-box diagonal, fTetWild only) and ``backend``."""

    KEYS = ("edge_length", "max_volume", "epsilon", "backend")

    def __init__(
        self,
        edge_length: float | None = None,
        max_volume: float | None = None,
        epsilon: float | None = None,
        backend: str = "ftetwild",
    ) -> None:
        if edge_length is not None and max_volume is not None:
            raise GelatinaError("give edge_length or max_volume, not both")
        for name, value in (("edge_length", edge_length), ("max_volume", max_volume), ("epsilon", epsilon)):
            if value is not None and not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise GelatinaError(f"{name} = {value!r} is invalid: use a positive number")
        if epsilon is not None and epsilon >= 1:
            raise GelatinaError(
                f"epsilon = {epsilon!r} is invalid: it is a fraction of the bounding box, use one below 1"
            )
        if backend not in BACKENDS:
            raise GelatinaError(f"backend = {backend!r} is invalid: use one of {', '.join(map(repr, BACKENDS))}")
        if backend == "tetgen" and epsilon is not None:
            raise GelatinaError("epsilon is fTetWild's envelope; TetGen keeps the input surface exactly")
        self.edge_length = edge_length if max_volume is None else regular_tet_edge(max_volume)
        self.max_volume = max_volume
        self.epsilon = epsilon
        self.backend = backend

    @classmethod
    def from_mapping(cls, options: dict[str, Any]) -> TetrahedralizeOptions:
        unknown = sorted(set(options) - set(cls.KEYS))
        if unknown:
            raise GelatinaError(
                f"unknown tetrahedralize option(s) {', '.join(unknown)}; valid are {', '.join(cls.KEYS)}"
            )
        return cls(**options)

    def as_dict(self) -> dict[str, Any]:
        return {"edge_length": self.edge_length, "epsilon": self.epsilon, "backend": self.backend}


def _require(backend: str) -> None:
    package, licence, extra = BACKENDS[backend]
    if importlib.util.find_spec(package) is None:
        raise GelatinaError(
            f"tetrahedralizing with {backend} needs the optional package '{package}' ({licence}): install it with "
            f"`.venv/bin/pip install 'gelatina[{extra}]'` (or `pip install {package}`)"
        )


def _ftetwild_wrapper() -> ModuleType:
    """pytetwild's compiled wrapper. The package's ``__init__`` (0.4) imports PyVista for an
    accessor gelatina does not use, though PyVista is not among its requirements; the compiled
    module is loaded directly so that PyVista (and VTK) are not needed."""
    spec = importlib.util.find_spec("pytetwild")
    assert spec is not None and spec.submodule_search_locations
    folder = Path(next(iter(spec.submodule_search_locations)))
    library = next(
        (
            folder / f"PyfTetWildWrapper{suffix}"
            for suffix in importlib.machinery.EXTENSION_SUFFIXES
            if (folder / f"PyfTetWildWrapper{suffix}").is_file()
        ),
        None,
    )
    if library is None:
        raise GelatinaError(f"pytetwild at {folder} has no compiled PyfTetWildWrapper module; reinstall it")
    module_spec = importlib.util.spec_from_file_location("pytetwild.PyfTetWildWrapper", library)
    assert module_spec is not None and module_spec.loader is not None
    module = importlib.util.module_from_spec(module_spec)
    module_spec.loader.exec_module(module)
    return module


@contextmanager
def _in_scratch_directory() -> Iterator[None]:
    """Runs the block in a temporary working directory: fTetWild writes a file of its own
    (``__tracked_surface.stl``) into the current directory, which must not land in the user's.
    The working directory is process-wide, so tetrahedralizations do not run in parallel threads."""
    here = os.getcwd()
    with tempfile.TemporaryDirectory(prefix="gelatina-ftetwild-") as scratch:
        os.chdir(scratch)
        try:
            yield
        finally:
            os.chdir(here)


def _ftetwild(
    v: NDArray[np.float64], f: NDArray[np.int64], options: TetrahedralizeOptions, threads: int
) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    wrapper = _ftetwild_wrapper()
    with _in_scratch_directory():
        nodes, tets = wrapper.tetrahedralize_mesh(
            np.ascontiguousarray(v),
            np.ascontiguousarray(f, dtype=np.uint32),
            True,  # optimize
            False,  # skip_simplify
            DEFAULT_EDGE_FRACTION,
            options.edge_length or 0.0,  # absolute edge length; 0 keeps the relative one
            options.epsilon or DEFAULT_EPSILON,
            FTETWILD_STOP_ENERGY,
            False,  # coarsen
            threads,
            FTETWILD_ITERATIONS,
            FTETWILD_SILENT,
            True,  # quiet
            False,  # vtk_ordering
            False,  # disable_filtering
            np.zeros((0, 3)),
            np.zeros((0, 4), dtype=np.int32),
            np.zeros(0),
        )
    return np.asarray(nodes, dtype=np.float64), np.asarray(tets, dtype=np.int64)


def _tetgen(
    v: NDArray[np.float64], f: NDArray[np.int64], options: TetrahedralizeOptions
) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    import tetgen

    # TetGen's -a bound: the volume asked, or the regular tet's of the edge length asked. Its mesh
    # improvement after refinement moves vertices and can leave a few tets above it (on a
    # 320-face sphere with a bound of 2e-6 m³: 25 of 3,981 tets, the largest 1.25×).
    if options.max_volume is not None:
        volume = options.max_volume
    elif options.edge_length is not None:
        volume = options.edge_length**3 / (6.0 * math.sqrt(2.0))
    else:
        volume = -1.0
    try:
        nodes, tets, *_ = tetgen.TetGen(v, f.astype(np.int32)).tetrahedralize(
            quality=True, minratio=TETGEN_RADIUS_EDGE, maxvolume=volume, fixedvolume=volume > 0, quiet=True
        )
    except RuntimeError as e:
        raise GelatinaError(
            f"TetGen failed on the surface ({e}); fTetWild (the default backend) is robust to such input"
        ) from None
    return np.asarray(nodes, dtype=np.float64), np.asarray(tets, dtype=np.int64)


def _check_size(v: NDArray[np.float64], f: NDArray[np.int64], options: TetrahedralizeOptions) -> None:
    """Refuses an edge length that would fill the surface with more tets than a mesh may have
    (:data:`MAX_TETS`, the engine's primitive limit), before fTetWild or TetGen try (they would
    run for hours or exhaust the memory): the enclosed volume over a regular tet's."""
    if options.edge_length is None:
        return
    a, b, c = (v[f[:, k]] for k in range(3))
    volume = abs(float(np.einsum("ij,ij->", a, np.cross(b, c)))) / 6.0
    tets = volume / (options.edge_length**3 / (6.0 * math.sqrt(2.0)))
    if tets > MAX_TETS:
        asked = options.max_volume
        what = f"max_volume = {asked:g} m³" if asked else f"edge_length = {options.edge_length:g} m"
        raise GelatinaError(
            f"{what} would fill the surface's {volume:.3g} m³ with about {tets:.3g} tets, more than the "
            f"{MAX_TETS:,} a mesh may have here; use a larger one (the default is 1/20 of the bounding box's diagonal)"
        )


def tetrahedralize(
    vertices: ArrayLike,
    faces: ArrayLike,
    edge_length: float | None = None,
    max_volume: float | None = None,
    epsilon: float | None = None,
    *,
    backend: str = "ftetwild",
    threads: int = 0,
    label: str = "surface",
) -> TetMesh:
    """A tet mesh of the inside of a closed triangle surface: ``vertices`` (n, 3) [m], ``faces``
    (f, 3) vertex indices.

    ``edge_length`` [m] is the target edge length (default: 1/20 of the bounding-box diagonal);
    ``max_volume`` [m³] asks instead for tets no larger than that (the regular tet's edge);
    ``epsilon`` is fTetWild's envelope, the largest distance of the result's boundary from the
    input as a fraction of the bounding-box diagonal (default 1e-3). ``backend`` is "ftetwild" or
    "tetgen" (AGPL-3.0, opt-in); ``threads`` = 0 uses every core (fTetWild only).
    What the repair did and what it warns about is also issued as one :class:`SurfaceWarning`
    starting with ``label``.

    The surface is checked and repaired first; the result's ``surface_report`` says what was
    done and ``source_surface`` is the repaired surface. fTetWild does not give the same mesh on
    every run (its optimization is multithreaded), so a scene file caches its result."""
    opts = TetrahedralizeOptions(edge_length, max_volume, epsilon, backend)
    _require(backend)
    surface, report = repair_surface(vertices, faces, allow_self_intersections=backend == "ftetwild")
    _check_size(surface.vertices, surface.faces, opts)
    if backend == "ftetwild":
        nodes, tets = _ftetwild(surface.vertices, surface.faces, opts, threads)
    else:
        nodes, tets = _tetgen(surface.vertices, surface.faces, opts)
    if not len(tets):
        raise GelatinaError(
            f"{backend} produced no tets from the surface ({report.faces} faces); is it closed and of non-zero volume?"
        )
    mesh = TetMesh(nodes, tets, drop_unreferenced=True, source_surface=surface)
    mesh.surface_report = report
    notes = report.repairs + report.warnings
    if notes:
        # Said once, where the user sees it; the full report stays on the mesh.
        warnings.warn(f"{label}: {'; '.join(notes)}", SurfaceWarning, stacklevel=2)
    return mesh
