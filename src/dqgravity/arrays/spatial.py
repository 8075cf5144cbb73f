"""Twists, wrenches and rigid-body inertias on component tuples, for the array-API dynamics.

The same conventions as :mod:`dqgravity.arrays.passes`: every quantity is a tuple of
component arrays (any shapes that broadcast), rotations 3 x 3 row by row, and only the
array API standard's arithmetic is used, so that these run on every namespace, traced or
not.

- A *twist* ``(w, v)`` (6 components) is a frame's angular velocity ``w`` and the velocity
  ``v`` of its origin, both in the frame's axes: the dual vector ``w + eps v`` of the
  dual-quaternion formulation (Silva, Quiroz-Omana and Adorno, arXiv 2007.08444). A
  spatial acceleration is its time derivative and changes frame like it.
- A *wrench* ``(n, f)`` (6 components) is a moment ``n`` about the frame's origin and a
  force ``f``: the dual vector ``f + eps n``.
- A rigid body's *inertia* ``(m, h, I)`` (10 components) is its mass, first moment
  ``h = m c`` (the compact centroid ``(m, h)`` of eq. 15, what the gravity passes carry)
  and rotational inertia ``I`` about the frame's origin as six numbers
  ``(ixx, ixy, ixz, iyy, iyz, izz)`` (:mod:`dqgravity.algebra.inertia`). In one frame,
  inertias add as centroids do (eq. 19): the ten numbers are linear in the mass.

``B = (R, t)`` maps a child frame into its parent (``p_parent = R p_child + t``, the
rotation and translation of the unit dual quaternion ``B_i`` of eq. 35). Its action on a
dual vector, ``B xi B^*`` written out, is :func:`wrench_to_parent` (``f' = R f``,
``n' = R n + t x f'``); the inverse action on a twist is :func:`twist_to_child`.
"""

from __future__ import annotations

from .passes import Parts, cross, matvec, matvec_t

__all__ = [
    "apply_inertia",
    "body_wrench",
    "inertia_to_parent",
    "sym_apply",
    "twist_to_child",
    "wrench_to_parent",
]


def sym_apply(six: Parts, x: Parts) -> Parts:
    """``I x`` for the symmetric ``I`` of ``(ixx, ixy, ixz, iyy, iyz, izz)``."""
    xx, xy, xz, yy, yz, zz = six
    return (
        xx * x[0] + xy * x[1] + xz * x[2],
        xy * x[0] + yy * x[1] + yz * x[2],
        xz * x[0] + yz * x[1] + zz * x[2],
    )


def twist_to_child(r: Parts, t: Parts, twist: Parts) -> Parts:
    """A twist (or spatial acceleration) of the parent's frame in the child's by ``B = (R,
    t)``: ``w' = R^T w``, ``v' = R^T (v + w x t)``."""
    w, v = twist[:3], twist[3:]
    wt = cross(w, t)
    return matvec_t(r, w) + matvec_t(r, (v[0] + wt[0], v[1] + wt[1], v[2] + wt[2]))


def wrench_to_parent(r: Parts, t: Parts, wrench: Parts) -> Parts:
    """A wrench in the child's frame in the parent's: ``f' = R f``, ``n' = R n + t x f'``."""
    f = matvec(r, wrench[3:])
    n = matvec(r, wrench[:3])
    tf = cross(t, f)
    return (n[0] + tf[0], n[1] + tf[1], n[2] + tf[2]) + f


def _turned(r: Parts, six: Parts) -> Parts:
    """The six numbers of ``R I R^T``."""
    rows = [sym_apply(six, (r[3 * i], r[3 * i + 1], r[3 * i + 2])) for i in range(3)]
    # rows[i] = I R_i (R_i the i-th row of R); (R I R^T)_ij = R_j . rows[i]
    out = []
    for i, j in ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2)):
        a = rows[i]
        out.append(r[3 * j] * a[0] + r[3 * j + 1] * a[1] + r[3 * j + 2] * a[2])
    return tuple(out)


def inertia_to_parent(r: Parts, t: Parts, inertia: Parts) -> Parts:
    """A body's inertia ``(m, h, I)`` in the child's frame, in the parent's:
    ``h' = R h + m t`` (eq. 24 on the compact centroid) and
    ``I' = R I R^T + m (|t|^2 E - t t^T) + 2 (t . R h) E - (R h) t^T - t (R h)^T``
    (the parallel-axis theorem with the body's first moment about the child's origin)."""
    m = inertia[0]
    hr = matvec(r, inertia[1:4])
    turned = _turned(r, inertia[4:])
    tt = t[0] * t[0] + t[1] * t[1] + t[2] * t[2]
    th = t[0] * hr[0] + t[1] * hr[1] + t[2] * hr[2]
    diag = m * tt + (th + th)
    shifted = []
    for k, (i, j) in enumerate(((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2))):
        off = m * t[i] * t[j] + hr[i] * t[j] + t[i] * hr[j]
        shifted.append(turned[k] + diag - off if i == j else turned[k] - off)
    h = (hr[0] + m * t[0], hr[1] + m * t[1], hr[2] + m * t[2])
    return (m, *h, *shifted)


def apply_inertia(inertia: Parts, twist: Parts) -> Parts:
    """The momentum ``(I w + h x v, m v - h x w)`` (a wrench) of a body of ``inertia``
    moving with ``twist``."""
    m, h, six = inertia[0], inertia[1:4], inertia[4:]
    w, v = twist[:3], twist[3:]
    iw = sym_apply(six, w)
    hv = cross(h, v)
    hw = cross(h, w)
    return (
        iw[0] + hv[0],
        iw[1] + hv[1],
        iw[2] + hv[2],
        m * v[0] - hw[0],
        m * v[1] - hw[1],
        m * v[2] - hw[2],
    )


def body_wrench(inertia: Parts, twist: Parts, accel: Parts) -> Parts:
    """The wrench ``I a + v x* (I v)`` that moves a body of ``inertia`` with ``twist`` and
    spatial acceleration ``accel`` (Newton-Euler; ``x*`` the cross product of a twist and
    a wrench, ``(w, v) x* (n, f) = (w x n + v x f, w x f)``). Linear in the ten numbers of
    ``inertia``: :func:`dqgravity.arrays.dynamics.dynamics_regressor` evaluates it on
    each unit parameter."""
    ia = apply_inertia(inertia, accel)
    momentum = apply_inertia(inertia, twist)
    n, f = momentum[:3], momentum[3:]
    w, v = twist[:3], twist[3:]
    wn, vf, wf = cross(w, n), cross(v, f), cross(w, f)
    return (
        ia[0] + wn[0] + vf[0],
        ia[1] + wn[1] + vf[1],
        ia[2] + wn[2] + vf[2],
        ia[3] + wf[0],
        ia[4] + wf[1],
        ia[5] + wf[2],
    )
