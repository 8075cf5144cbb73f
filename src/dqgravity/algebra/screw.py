"""Twists, wrenches and rigid-body inertia as dual vectors (the dynamics' algebra).

A *dual vector* is a pure dual quaternion ``x = a + eps b`` with pure quaternions ``a`` and
``b``: an array of shape (..., 8) whose components 0 and 4 are zero, in the layout of
:mod:`dqgravity.algebra.dual_quaternion`. Two kinds are used, after Silva, Quiroz-Omana and
Adorno (*Dynamics of mobile manipulators using dual quaternion algebra*):

* a **twist** ``xi = w + eps v`` of a frame: its angular velocity ``w`` and the linear
  velocity ``v`` of its origin, both in its own axes (accelerations likewise);
* a **wrench** ``f + eps tau``: a force ``f`` and its moment ``tau`` about the frame's
  origin (momenta likewise: linear momentum, then angular momentum about the origin).

With a unit dual quaternion ``B = r + eps (1/2) t r`` (``parent_from_child``), both kinds
move to the parent frame as ``B x B^*`` (plain conjugate, eq. 7 and 11): the direct part
turns, ``r a r^*``, and the dual part gains the lever ``t x (r a r^*)``, which is the
velocity of the parent's origin for a twist and the moment about it for a wrench. (A
centroid, a point, moves as ``B C B^{-*}`` instead, eq. 24.) The cross product of dual
vectors, ``x X y = (x y - y x) / 2 = a x c + eps (a x d + b x c)`` for ``y = c + eps d``,
is both the motion cross product (twist on twist) and the force cross product (twist on
momentum): that is why the twist puts the angular part first and the wrench the force.
The power of a wrench on a twist is :func:`dual_pairing`, ``w . tau + v . f``.

A rigid body is given by its centroid ``(m, h = m c)`` (compact, eq. 15) and its
rotational inertia ``I_o`` about the frame's origin (six numbers, as
:mod:`dqgravity.algebra.inertia`). Its momentum at twist ``w + eps v`` is
:func:`inertia_apply`: ``(m v - h x w) + eps (I_o w + h x v)``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from .._typing import Array
from .dual_quaternion import dqconj, dqmul, dqtranslation
from .inertia import inertia_matrix, inertia_six
from .quaternion import qto_matrix

__all__ = [
    "dual_cross",
    "dual_pairing",
    "dual_vector",
    "inertia_apply",
    "inertia_to_parent",
    "screw_to_child",
    "screw_to_parent",
]


def dual_vector(direct: ArrayLike, dual: ArrayLike) -> Array:
    """The dual vector ``a + eps b`` (..., 8) of 3-vectors ``a`` and ``b`` (..., 3)."""
    a = np.asarray(direct, dtype=float)
    b = np.asarray(dual, dtype=float)
    a, b = np.broadcast_arrays(a, b)
    zero = np.zeros(a.shape[:-1] + (1,))
    return np.concatenate([zero, a, zero, b], axis=-1)


def screw_to_parent(b: ArrayLike, x: ArrayLike) -> Array:
    """A twist or wrench ``x`` (..., 8) of the child frame in the parent frame: ``B x B^*``."""
    return dqmul(dqmul(b, x), dqconj(b))


def screw_to_child(b: ArrayLike, x: ArrayLike) -> Array:
    """A twist or wrench ``x`` (..., 8) of the parent frame in the child frame: ``B^* x B``."""
    return dqmul(dqmul(dqconj(b), x), b)


def dual_cross(x: ArrayLike, y: ArrayLike) -> Array:
    """The cross product of dual vectors ``(x y - y x) / 2`` (..., 8)."""
    return 0.5 * (dqmul(x, y) - dqmul(y, x))


def dual_pairing(twist: ArrayLike, wrench: ArrayLike) -> Array:
    """The power ``w . tau + v . f`` (...) of ``wrench = f + eps tau`` on ``twist = w + eps v``."""
    t = np.asarray(twist, dtype=float)
    w = np.asarray(wrench, dtype=float)
    out: Array = np.einsum("...i,...i->...", t[..., 1:4], w[..., 5:8]) + np.einsum(
        "...i,...i->...", t[..., 5:8], w[..., 1:4]
    )
    return out


def inertia_apply(centroid: ArrayLike, inertia: ArrayLike, twist: ArrayLike) -> Array:
    """The momentum (..., 8) of a rigid body at ``twist`` (..., 8): linear in all three.

    ``centroid`` (..., 4) is ``(m, h)`` and ``inertia`` (..., 6) ``I_o`` about the origin;
    the result is ``(m v - h x w) + eps (I_o w + h x v)`` for ``twist = w + eps v``.
    """
    c = np.asarray(centroid, dtype=float)
    t = np.asarray(twist, dtype=float)
    m, h = c[..., :1], c[..., 1:]
    w, v = t[..., 1:4], t[..., 5:8]
    linear = m * v - np.cross(h, w)
    angular = np.einsum("...ij,...j->...i", inertia_matrix(inertia), w) + np.cross(h, v)
    return dual_vector(linear, angular)


def inertia_to_parent(b: ArrayLike, centroid: ArrayLike, inertia: ArrayLike) -> Array:
    """A body's rotational inertia ``I_o`` (..., 6) about the child origin, moved to the
    parent: about the parent's origin, in its axes.

    With ``B = parent_from_child`` (rotation ``R``, translation ``t``) and the body's first
    moment ``h`` in the child frame, ``h' = R h`` and
    ``I' = R I_o R^T - [t]x [h']x - [h']x [t]x - m [t]x^2``: the sum of ``-m_k [p_k]x^2``
    over the body's points ``p_k' = R p_k + t``. The centroid itself moves by eq. 24
    (:func:`dqgravity.algebra.centroid.centroid_transform`).
    """
    bb = np.asarray(b, dtype=float)
    c = np.asarray(centroid, dtype=float)
    rot = qto_matrix(bb[..., :4])
    t = dqtranslation(bb)
    h = np.einsum("...ij,...j->...i", rot, c[..., 1:])
    tx, hx = _skew(t), _skew(h)
    turned = rot @ inertia_matrix(inertia) @ np.swapaxes(rot, -1, -2)
    moved = turned - tx @ hx - hx @ tx - c[..., 0, None, None] * (tx @ tx)
    return inertia_six(moved)


def _skew(v: Array) -> Array:
    """``[v]x`` (..., 3, 3): the matrix of ``y -> v x y``."""
    out = np.zeros(v.shape[:-1] + (3, 3))
    out[..., 0, 1], out[..., 0, 2] = -v[..., 2], v[..., 1]
    out[..., 1, 0], out[..., 1, 2] = v[..., 2], -v[..., 0]
    out[..., 2, 0], out[..., 2, 1] = -v[..., 1], v[..., 0]
    return out
