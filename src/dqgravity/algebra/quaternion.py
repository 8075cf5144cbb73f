"""Quaternions as NumPy arrays (paper section II-A).

A quaternion ``q = w + x i + y j + z k`` is an array of shape ``(..., 4)`` in the order
``(w, x, y, z)``. A 3-vector ``v`` stands for the pure quaternion ``0 + v``. Every function
broadcasts over the leading batch dimensions.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from .._typing import Array

__all__ = [
    "qconj",
    "qfrom_axis_angle",
    "qfrom_matrix",
    "qfrom_rpy",
    "qmul",
    "qrotate",
    "qrotate_inverse",
    "qto_matrix",
]


def qmul(a: ArrayLike, b: ArrayLike) -> Array:
    """Hamilton product ``a b`` of quaternions (..., 4); ``i^2 = j^2 = k^2 = ijk = -1`` (eq. 2)."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    aw, ax, ay, az = np.moveaxis(a, -1, 0)
    bw, bx, by, bz = np.moveaxis(b, -1, 0)
    return np.stack(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ],
        axis=-1,
    )


def qconj(a: ArrayLike) -> Array:
    """Conjugate ``a^* = w - (x, y, z)``; the inverse of a unit quaternion."""
    out: Array = np.asarray(a, dtype=float) * np.array([1.0, -1.0, -1.0, -1.0])
    return out


def _pure(v: ArrayLike) -> Array:
    v = np.asarray(v, dtype=float)
    return np.concatenate([np.zeros(v.shape[:-1] + (1,)), v], axis=-1)


def qrotate(r: ArrayLike, v: ArrayLike) -> Array:
    """Rotate 3-vectors ``v`` (..., 3) by unit quaternions ``r``: ``r v r^*`` (eq. 4)."""
    return qmul(qmul(r, _pure(v)), qconj(r))[..., 1:]


def qrotate_inverse(r: ArrayLike, v: ArrayLike) -> Array:
    """Apply the inverse rotation: ``r^* v r`` (the gravity step of eq. 34)."""
    return qmul(qmul(qconj(r), _pure(v)), r)[..., 1:]


def qfrom_axis_angle(axis: ArrayLike, angle: ArrayLike) -> Array:
    """Unit quaternion ``cos(angle/2) + sin(angle/2) axis`` (eq. 3); ``axis`` must be unit."""
    axis = np.asarray(axis, dtype=float)
    half = 0.5 * np.asarray(angle, dtype=float)[..., None]
    return np.concatenate([np.cos(half), np.sin(half) * axis], axis=-1)


def qfrom_rpy(rpy: ArrayLike) -> Array:
    """Quaternion of URDF roll-pitch-yaw angles: ``Rz(yaw) Ry(pitch) Rx(roll)``."""
    rpy = np.asarray(rpy, dtype=float)
    ex = np.array([1.0, 0.0, 0.0])
    ey = np.array([0.0, 1.0, 0.0])
    ez = np.array([0.0, 0.0, 1.0])
    qx = qfrom_axis_angle(ex, rpy[..., 0])
    qy = qfrom_axis_angle(ey, rpy[..., 1])
    qz = qfrom_axis_angle(ez, rpy[..., 2])
    return qmul(qz, qmul(qy, qx))


def qto_matrix(r: ArrayLike) -> Array:
    """Rotation matrix (..., 3, 3) of a unit quaternion, so that ``R @ v == qrotate(r, v)``."""
    r = np.asarray(r, dtype=float)
    w, x, y, z = np.moveaxis(r, -1, 0)
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
            np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
            np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
        ],
        axis=-2,
    )


def qfrom_matrix(m: ArrayLike) -> Array:
    """Unit quaternion (w >= 0) of a rotation matrix of shape (3, 3) (Shepperd's method).

    The branch on the largest diagonal term keeps the square root away from zero, which
    the naive ``w = sqrt(1 + trace) / 2`` does not for rotations near pi.
    """
    m = np.asarray(m, dtype=float)
    if m.shape != (3, 3):
        raise ValueError(f"rotation matrix must have shape (3, 3), got {m.shape}")
    t = np.trace(m)
    d = np.array([t, m[0, 0], m[1, 1], m[2, 2]])
    k = int(np.argmax(d))
    if k == 0:
        s = 2.0 * np.sqrt(1.0 + t)
        q = [0.25 * s, (m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s]
    elif k == 1:
        s = 2.0 * np.sqrt(1.0 + 2 * m[0, 0] - t)
        q = [(m[2, 1] - m[1, 2]) / s, 0.25 * s, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s]
    elif k == 2:
        s = 2.0 * np.sqrt(1.0 + 2 * m[1, 1] - t)
        q = [(m[0, 2] - m[2, 0]) / s, (m[0, 1] + m[1, 0]) / s, 0.25 * s, (m[1, 2] + m[2, 1]) / s]
    else:
        s = 2.0 * np.sqrt(1.0 + 2 * m[2, 2] - t)
        q = [(m[1, 0] - m[0, 1]) / s, (m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, 0.25 * s]
    out = np.array(q)
    out /= np.linalg.norm(out)
    return out if out[0] >= 0 else -out
