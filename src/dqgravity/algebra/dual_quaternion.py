"""Dual quaternions and rigid transformations (paper section II-B, II-C).

A dual quaternion ``Q = r + eps p`` is an array of shape ``(..., 8)``: the direct part
``r = Q[..., :4]`` followed by the dual part ``p = Q[..., 4:]``, each in ``(w, x, y, z)``
order. A rigid transformation that rotates by the unit quaternion ``r`` and then
translates by ``t`` is ``B = T R = r + eps (1/2) t r`` (eq. 10). Transforms are named by
their frames: ``parent_from_child`` maps coordinates in the child frame to the parent.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from .._typing import Array
from .quaternion import qconj, qmul

__all__ = [
    "DQ_IDENTITY",
    "dqconj",
    "dqconj_neg_dual",
    "dqfrom_rt",
    "dqmul",
    "dqrotation",
    "dqtransform_point",
    "dqtranslation",
]


#: The identity transformation ``1 + eps 0``.
DQ_IDENTITY: Array = np.array([1.0, 0, 0, 0, 0, 0, 0, 0])
DQ_IDENTITY.setflags(write=False)


def dqmul(a: ArrayLike, b: ArrayLike) -> Array:
    """Product ``A B = r_a r_b + eps (r_a p_b + p_a r_b)`` (eq. 6); shapes (..., 8)."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    ra, pa = a[..., :4], a[..., 4:]
    rb, pb = b[..., :4], b[..., 4:]
    return np.concatenate([qmul(ra, rb), qmul(ra, pb) + qmul(pa, rb)], axis=-1)


def dqconj(a: ArrayLike) -> Array:
    """Conjugate ``B^* = r^* + eps p^*`` (eq. 7); the inverse of a unit ``B`` (eq. 11)."""
    a = np.asarray(a, dtype=float)
    return np.concatenate([qconj(a[..., :4]), qconj(a[..., 4:])], axis=-1)


def dqconj_neg_dual(a: ArrayLike) -> Array:
    """Conjugate with negated dual part ``B^{-*} = r^* - eps p^*`` (eq. 13).

    Points and centroids transform as ``B P B^{-*}``; with the plain conjugate the
    translation would cancel.
    """
    a = np.asarray(a, dtype=float)
    return np.concatenate([qconj(a[..., :4]), -qconj(a[..., 4:])], axis=-1)


def dqfrom_rt(r: ArrayLike, t: ArrayLike) -> Array:
    """Rigid transformation ``B = T R = r + eps (1/2) t r`` (eq. 10).

    ``r`` (..., 4) is a unit quaternion, ``t`` (..., 3) the translation applied after it.
    """
    r = np.asarray(r, dtype=float)
    t = np.asarray(t, dtype=float)
    tq = np.concatenate([np.zeros(t.shape[:-1] + (1,)), t], axis=-1)
    r, tq = np.broadcast_arrays(r, tq)
    return np.concatenate([r, 0.5 * qmul(tq, r)], axis=-1)


def dqrotation(b: ArrayLike) -> Array:
    """Rotation ``r = direct(B)`` (..., 4)."""
    out: Array = np.array(np.asarray(b, dtype=float)[..., :4])
    return out


def dqtranslation(b: ArrayLike) -> Array:
    """Translation ``t = 2 dual(B) r^*`` (..., 3) of a rigid transformation."""
    b = np.asarray(b, dtype=float)
    return 2.0 * qmul(b[..., 4:], qconj(b[..., :4]))[..., 1:]


def dqtransform_point(b: ArrayLike, p: ArrayLike) -> Array:
    """Transform points ``p`` (..., 3): ``P' = B P B^{-*}`` with ``P = 1 + eps p`` (eq. 8, 13)."""
    p = np.asarray(p, dtype=float)
    point = np.concatenate(
        [np.ones(p.shape[:-1] + (1,)), np.zeros(p.shape[:-1] + (4,)), p], axis=-1
    )
    b = np.asarray(b, dtype=float)
    return dqmul(dqmul(b, point), dqconj_neg_dual(b))[..., 5:]
