"""Colour by strain energy density: per-vertex values from the tets around each surface vertex,
mapped through a fixed colour ramp on a log scale shared by all frames."""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray

__all__ = ["ENERGY_RAMP", "EnergyColouring"]

#: Colour ramp from low to high (RGB 0–255): dark blue, teal, green, yellow (viridis-like, so it
#: stays readable in grey and for colour-blind viewers).
ENERGY_RAMP = np.array([(68, 1, 84), (59, 82, 139), (33, 145, 140), (94, 201, 98), (253, 231, 37)], dtype=np.float64)
#: The colour scale tops out at this percentile of the non-zero values over the whole recording,
#: so a few extreme tets do not wash out the rest…
SCALE_TOP_PERCENTILE = 99.0
#: …and spans at most this many decades below it (values at rest, near zero, would otherwise
#: stretch the scale over many empty decades).
SCALE_DECADES = 3.0


class EnergyColouring:
    """Maps per-tet energy densities (F, k) [J/m³] to colours of the given vertices."""

    def __init__(
        self,
        tets: NDArray[np.int64],
        vertices: NDArray[np.int64],
        energy_density: NDArray[np.float32],
        weights: NDArray[np.float64] | None = None,
    ) -> None:
        """`vertices` (s,) are the mesh vertices shown; or (s, 4) with `weights` (s, 4), each shown
        vertex a weighted sum of four mesh vertices (a render surface)."""
        k = tets.shape[0]
        combos = vertices.reshape(len(vertices), -1)
        w = np.ones(combos.shape) if weights is None else weights.reshape(combos.shape)
        used = np.unique(combos)
        local = np.full(int(max(tets.max(), used.max())) + 1, -1, dtype=np.int64)
        local[used] = np.arange(used.size)
        rows = local[tets.ravel()]
        cols = np.repeat(np.arange(k), 4)
        keep = rows >= 0
        incidence = sp.csr_matrix((np.ones(int(keep.sum())), (rows[keep], cols[keep])), shape=(used.size, k))
        # Mean over the tets that share each vertex, then each shown vertex's weighted sum.
        counts = np.asarray(incidence.sum(axis=1)).ravel()
        mean = sp.diags(1.0 / np.maximum(counts, 1.0)) @ incidence
        shown = sp.csr_matrix(
            (w.ravel(), (np.repeat(np.arange(len(combos)), combos.shape[1]), local[combos.ravel()])),
            shape=(len(combos), used.size),
        )
        self._mean = shown @ mean
        self._density = energy_density
        positive = energy_density[energy_density > 0]
        top = float(np.percentile(positive, SCALE_TOP_PERCENTILE)) if positive.size else 1.0
        bottom = max(float(positive.min()) if positive.size else 0.0, top * 10**-SCALE_DECADES)
        #: log10 of the ends of the colour scale [J/m³].
        self.log_range = (float(np.log10(bottom)), float(np.log10(max(top, bottom * 10))))

    def colours(self, frame: int) -> NDArray[np.uint8]:
        """RGB colours (s, 3) of the vertices at `frame`."""
        values = np.maximum(self._mean @ self._density[frame].astype(np.float64), 0.0)
        lo, hi = self.log_range
        s = (np.log10(np.maximum(values, 10**lo)) - lo) / (hi - lo)
        x = np.clip(s, 0.0, 1.0) * (len(ENERGY_RAMP) - 1)
        i = np.minimum(x.astype(np.int64), len(ENERGY_RAMP) - 2)
        f = (x - i)[:, None]
        rgb: NDArray[np.uint8] = np.round(ENERGY_RAMP[i] * (1 - f) + ENERGY_RAMP[i + 1] * f).astype(np.uint8)
        return rgb

    def legend(self) -> str:
        lo, hi = self.log_range
        return f"strain energy density: purple {10**lo:.3g} → yellow {10**hi:.3g} J/m³ (log scale)"
