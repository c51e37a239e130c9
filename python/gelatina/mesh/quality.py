"""Tet quality: dihedral angles, radius ratios, the smallest altitude and the explicit step it
implies.

A sliver (four nearly coplanar vertices) has a tiny altitude while its edges stay long: its
stiffest mode, whose frequency is about the dilatational wave speed over that altitude, sets the
step an explicit integrator can take, and its stiffness matrix is near-singular for implicit
ones. ``radius ratio`` ρ = 3 r_in / R_circ is 1 for the regular tet and 0 for a flat one.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from gelatina.material import Material
from gelatina.mesh.tet_mesh import TetMesh

__all__ = ["REFERENCE_MATERIAL", "MeshQuality", "quality"]

#: A tet with a dihedral angle below this [degrees] or a radius ratio below
#: `SLIVER_RADIUS_RATIO` counts as a sliver.
SLIVER_DIHEDRAL_DEGREES = 5.0
SLIVER_RADIUS_RATIO = 0.05
#: Histogram bin edges: dihedral angles [degrees] and radius ratios.
DIHEDRAL_BINS = np.linspace(0.0, 180.0, 19)
RADIUS_RATIO_BINS = np.linspace(0.0, 1.0, 11)
#: Characters of the longest histogram bar.
BAR_WIDTH = 30
#: The material the implied step is quoted for when none is given: the torus demo's (E = 100 kPa,
#: ν = 0.3, 1000 kg/m³; dilatational wave speed 11.6 m/s).
REFERENCE_MATERIAL = dict(young=1e5, poisson=0.3, density=1000.0)
#: The vertex pairs of a tet's six edges, and for each the two vertices opposite it: the faces
#: that meet at edge (i, j) are the faces opposite vertices k and l.
EDGES = ((0, 1), (0, 2), (0, 3), (1, 2), (1, 3), (2, 3))
OPPOSITE = ((2, 3), (1, 3), (1, 2), (0, 3), (0, 2), (0, 1))
#: The faces opposite vertex 0, 1, 2, 3, each wound outward for a positive tet.
FACES = ((1, 2, 3), (0, 3, 2), (0, 1, 3), (0, 2, 1))


def wave_speed(material: Material) -> float:
    """Dilatational (P-) wave speed √((K + 4μ/3)/ρ) [m/s]."""
    return math.sqrt((material.bulk_modulus + 4.0 * material.shear_modulus / 3.0) / material.density)


@dataclass(frozen=True)
class MeshQuality:
    """A tet mesh's size and shape figures (angles in degrees, lengths in metres)."""

    tets: int
    vertices: int
    volume: float
    min_dihedral: float
    max_dihedral: float
    #: Dihedral angles per bin of `DIHEDRAL_BINS` (six per tet).
    dihedral_histogram: NDArray[np.int64]
    min_radius_ratio: float
    mean_radius_ratio: float
    #: Tet counts per bin of `RADIUS_RATIO_BINS`.
    radius_ratio_histogram: NDArray[np.int64]
    min_altitude: float
    #: The tet with the smallest altitude.
    min_altitude_tet: int
    mean_edge: float
    slivers: int
    #: The dilatational wave speed the step is quoted for [m/s], and that step: the smallest
    #: altitude over the wave speed [s], the scale of the largest step an explicit method is
    #: stable at.
    wave_speed: float
    explicit_step: float

    @property
    def warnings(self) -> list[str]:
        out = []
        if self.slivers:
            out.append(
                f"{self.slivers} sliver tets (a dihedral angle below {SLIVER_DIHEDRAL_DEGREES:g}° or radius ratio "
                f"below {SLIVER_RADIUS_RATIO:g}): they bound the explicit step and stiffen Newton's systems; "
                "remesh with a larger edge length or let fTetWild optimize longer"
            )
        return out

    def __str__(self) -> str:
        def bars(hist: NDArray[np.int64], edges: NDArray[np.float64], fmt: str) -> list[str]:
            top = max(int(hist.max()), 1)
            return [
                f"    {fmt.format(edges[i])}–{fmt.format(edges[i + 1])} {'█' * math.ceil(BAR_WIDTH * c / top)} {c}"
                for i, c in enumerate(hist.tolist())
                if c
            ]

        lines = [
            f"tets {self.tets}, vertices {self.vertices}, volume {self.volume:.6g} m³, "
            f"mean edge {self.mean_edge:.4g} m",
            f"dihedral angles: min {self.min_dihedral:.2f}°, max {self.max_dihedral:.2f}°",
            *bars(self.dihedral_histogram, DIHEDRAL_BINS, "{:5.0f}°"),
            f"radius ratio (1 = regular): min {self.min_radius_ratio:.3f}, mean {self.mean_radius_ratio:.3f}",
            *bars(self.radius_ratio_histogram, RADIUS_RATIO_BINS, "{:4.1f}"),
            f"smallest altitude {self.min_altitude:.4g} m (tet {self.min_altitude_tet}): with a wave speed of "
            f"{self.wave_speed:.4g} m/s an explicit step of about {self.explicit_step:.3g} s "
            f"({1.0 / self.explicit_step:.3g} steps per simulated second)",
        ]
        lines += [f"warning: {w}" for w in self.warnings]
        return "\n".join(lines)


def tet_shape(vertices: NDArray[np.float64], tets: NDArray[np.int64]) -> dict[str, NDArray[np.float64]]:
    """Per tet: volume (k,), the six dihedral angles (k, 6) [degrees], the radius ratio (k,),
    the smallest altitude (k,) and the mean edge length (k,)."""
    x = vertices[tets]  # (k, 4, 3)
    volume = np.einsum("ij,ij->i", x[:, 1] - x[:, 0], np.cross(x[:, 2] - x[:, 0], x[:, 3] - x[:, 0])) / 6.0
    normals = np.stack([np.cross(x[:, b] - x[:, a], x[:, c] - x[:, a]) for a, b, c in FACES], axis=1)  # (k, 4, 3)
    areas = 0.5 * np.linalg.norm(normals, axis=2)
    unit = normals / np.maximum(2.0 * areas[..., None], 1e-300)
    cosines = np.stack([np.einsum("ij,ij->i", unit[:, a], unit[:, b]) for a, b in OPPOSITE], axis=1)
    dihedral = 180.0 - np.degrees(np.arccos(np.clip(cosines, -1.0, 1.0)))
    a, b, c = x[:, 1] - x[:, 0], x[:, 2] - x[:, 0], x[:, 3] - x[:, 0]

    def sq(u: NDArray[np.float64]) -> NDArray[np.float64]:
        return np.asarray(np.einsum("ij,ij->i", u, u)[:, None])

    circum = np.linalg.norm(sq(a) * np.cross(b, c) + sq(b) * np.cross(c, a) + sq(c) * np.cross(a, b), axis=1)
    safe = np.maximum(np.abs(volume), 1e-300)
    circumradius = circum / (12.0 * safe)
    inradius = 3.0 * np.abs(volume) / np.maximum(areas.sum(axis=1), 1e-300)
    edges = np.stack([np.linalg.norm(x[:, j] - x[:, i], axis=1) for i, j in EDGES], axis=1)
    return {
        "volume": volume,
        "dihedral": dihedral,
        "radius_ratio": 3.0 * inradius / np.maximum(circumradius, 1e-300),
        "altitude": 3.0 * np.abs(volume) / np.maximum(areas.max(axis=1), 1e-300),
        "mean_edge": edges.mean(axis=1),
    }


def quality(mesh: TetMesh, material: Material | None = None) -> MeshQuality:
    """The quality figures of `mesh`; the explicit step is quoted for `material` (default:
    `REFERENCE_MATERIAL`)."""
    m = material or Material(**REFERENCE_MATERIAL)  # type: ignore[arg-type]
    shape = tet_shape(mesh.vertices, mesh.tets)
    dihedral, ratio, altitude = shape["dihedral"], shape["radius_ratio"], shape["altitude"]
    sliver = (dihedral.min(axis=1) < SLIVER_DIHEDRAL_DEGREES) | (ratio < SLIVER_RADIUS_RATIO)
    lowest = int(np.argmin(altitude))
    c = wave_speed(m)
    return MeshQuality(
        tets=mesh.tet_count,
        vertices=mesh.vertex_count,
        volume=float(shape["volume"].sum()),
        min_dihedral=float(dihedral.min()),
        max_dihedral=float(dihedral.max()),
        dihedral_histogram=np.histogram(dihedral.ravel(), DIHEDRAL_BINS)[0].astype(np.int64),
        min_radius_ratio=float(ratio.min()),
        mean_radius_ratio=float(ratio.mean()),
        radius_ratio_histogram=np.histogram(ratio, RADIUS_RATIO_BINS)[0].astype(np.int64),
        min_altitude=float(altitude[lowest]),
        min_altitude_tet=lowest,
        mean_edge=float(shape["mean_edge"].mean()),
        slivers=int(np.count_nonzero(sliver)),
        wave_speed=c,
        explicit_step=float(altitude[lowest]) / c,
    )
