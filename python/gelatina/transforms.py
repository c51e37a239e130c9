"""Rotations given the ways users write them."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from gelatina.errors import GelatinaError

#: A rotation matrix is accepted when |RᵀR − I| and |det R − 1| are below this.
ORTHONORMAL_TOLERANCE = 1e-9
#: Divisions by the norm :func:`unit_vector` tries (one is always enough: a quotient's computed
#: length is within 2 ulps of 1, inside `UNIT_SLACK`).
UNIT_ROUNDS = 4
#: How far from 1 the computed length of a unit vector may be: the norm of three entries is
#: rounded in five operations, each within half an ulp.
UNIT_SLACK = 4 * float(np.finfo(np.float64).eps)
#: Below this length a vector is scaled by its largest entry before it is normalized (its
#: squared length would underflow).
UNIT_PRESCALE_BELOW = 1e-150


def unit_vector(v: ArrayLike) -> tuple[float, float, float]:
    """`v` divided by its length, unless its length is already 1 to within rounding.

    One division is not idempotent in floating point (a unit vector's computed norm can be
    1 ± 1 ulp, and dividing by it moves the vector), so a normal written to a scene file and
    normalized again on reading could differ in its last bits; repeating the division does not
    settle either (hypothesis found vectors whose small entries drift an ulp a round for
    longer than any bound). So a vector whose computed length is within `UNIT_SLACK` of 1 is a
    unit vector and is kept as it is: the quotient always is one, so normalized again, it is
    the same."""
    u = np.asarray(v, dtype=np.float64)
    with np.errstate(over="ignore", under="ignore"):
        norm = np.linalg.norm(u)
    if not (np.isfinite(norm) and norm > UNIT_PRESCALE_BELOW):
        # A length that overflows (or underflows) is measured after scaling by the largest entry.
        u = u / np.abs(u).max()
        norm = np.linalg.norm(u)
    for _ in range(UNIT_ROUNDS):
        if abs(norm - 1.0) <= UNIT_SLACK:
            break
        u = u / norm
        norm = np.linalg.norm(u)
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
