"""Rotations given the ways users write them."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from gelatina.errors import GelatinaError

#: A rotation matrix is accepted when |RᵀR − I| and |det R − 1| are below this.
ORTHONORMAL_TOLERANCE = 1e-9
#: Divisions by the norm :func:`unit_vector` tries before it keeps the last quotient.
UNIT_ROUNDS = 4
#: Below this length a vector is scaled by its largest entry before it is normalized (its
#: squared length would underflow).
UNIT_PRESCALE_BELOW = 1e-150


def unit_vector(v: ArrayLike) -> tuple[float, float, float]:
    """`v` divided by its length, divided again until the quotient no longer changes.

    One division is not idempotent in floating point (a unit vector's computed norm can be
    1 ± 1 ulp), so a normal written to a scene file and normalized again on reading could
    differ in its last bit. Repeated division ends on a fixed point, or on a cycle of two
    vectors each mapping to the other (norms 1 − ε and 1 + ε); of a cycle the one of smaller
    norm is returned. Either way the result maps to itself: normalized again, it is the same."""
    u = np.asarray(v, dtype=np.float64)
    with np.errstate(over="ignore", under="ignore"):
        norm = np.linalg.norm(u)
    if not (np.isfinite(norm) and norm > UNIT_PRESCALE_BELOW):
        # A length that overflows (or underflows) is measured after scaling by the largest entry.
        u = u / np.abs(u).max()
        norm = np.linalg.norm(u)
    seen = [u / norm]
    for _ in range(UNIT_ROUNDS):
        w = seen[-1] / np.linalg.norm(seen[-1])
        if np.array_equal(w, seen[-1]):
            break
        if len(seen) > 1 and np.array_equal(w, seen[-2]):
            # A cycle of two: the same choice whichever of them the divisions met first.
            w = min(seen[-1], w, key=lambda x: (float(np.linalg.norm(x)), tuple(x.tolist())))
            seen.append(w)
            break
        seen.append(w)
    u = seen[-1]
    return (float(u[0]), float(u[1]), float(u[2]))


def euler_degrees(angles: Sequence[float]) -> NDArray[np.float64]:
    """Rotation matrix for extrinsic rotations about x, then y, then z, by `angles` in degrees."""
    ax, ay, az = np.radians(np.asarray(angles, dtype=np.float64))
    cx, sx, cy, sy, cz, sz = np.cos(ax), np.sin(ax), np.cos(ay), np.sin(ay), np.cos(az), np.sin(az)
    rx = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    ry = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    rz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    return np.asarray(rz @ ry @ rx, dtype=np.float64)


def rotation_matrix(rotation: ArrayLike | None) -> NDArray[np.float64]:
    """A 3×3 rotation from None (identity), three Euler angles in degrees (x, y, z), or a matrix."""
    if rotation is None:
        return np.eye(3)
    r = np.asarray(rotation, dtype=np.float64)
    if r.shape == (3,):
        return euler_degrees(r.tolist())
    if r.shape == (3, 3):
        if not np.all(np.isfinite(r)):
            raise GelatinaError("rotation matrix has non-finite entries")
        if (
            np.abs(r.T @ r - np.eye(3)).max() > ORTHONORMAL_TOLERANCE
            or abs(np.linalg.det(r) - 1) > ORTHONORMAL_TOLERANCE
        ):
            raise GelatinaError("rotation matrix must be orthonormal with determinant +1")
        return r
    raise GelatinaError(
        f"rotation must be three Euler angles in degrees (about x, y, z) or a 3×3 matrix; got shape {r.shape}"
    )
