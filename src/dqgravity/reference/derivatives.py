"""The gravity Jacobian ``d tau / d q``, analytically from the centroid recursion.

Everything is written in the base frame ``O_0``. With ``X_i = X_{parent(i)} B_i`` (eq. 12
along the path from the base to joint ``i`` in the tree, ``X = 1`` at the base) the pose of
``O_i`` and ``R_i`` its rotation, let

- ``w_i = R_i u_i``: joint ``i``'s axis,
- ``S_i = R_i dual(A_i)``: the first moment of the subtree moved by joint ``i`` about the
  origin of ``O_i`` (the accumulated centroid of eq. 32-33, rotated into ``O_0``),
- ``M_i = direct(A_i)``: the subtree's mass, and ``g_0`` gravity in ``O_0``.

Rotations do not change dot or triple products, so eq. (28)-(29) read
``tau_i = -(S_i x g_0) . w_i = -P_i . g_0`` with ``P_i = w_i x S_i``, and
``f_i = -M_i g_0 . w_i``. Moving joint ``j`` moves its subtree only:

- a strict ancestor ``j`` of ``i`` (on the path from the base to ``i``; revolute or
  helical) turns ``S_i`` and ``w_i`` together about ``w_j`` (its translation moves
  neither), which is the same as turning gravity the other way:
  ``d g_i / d q_j = -(u_j in O_i) x g_i``. With ``G_j = w_j x g_0``:
  ``d tau_i / d q_j = P_i . G_j`` and
  ``d f_i / d q_j = -M_i G_i . w_j``;
- ``j = i`` (revolute or helical) turns ``S_i`` about ``w_i`` and leaves ``w_i``:
  ``d tau_i / d q_i = P_i . G_i``; a prismatic or helical joint slides ``O_i`` with its
  subtree, so ``S_i`` does not change through the translation;
- a strict descendant ``j`` of ``i`` (in the subtree of ``i``) moves the subtree's
  centroid, and ``O_i`` stays:
  ``d S_i / d q_j = D_j`` with ``D_j = w_j x S_j`` (revolute), ``M_j w_j`` (prismatic),
  ``w_j x S_j + pitch_j M_j w_j`` (helical), so ``d tau_i / d q_j = G_i . D_j`` and
  ``d f_i / d q_j = 0`` (the subtree's mass does not change);
- any other joint is on another branch of the tree: zero.

The row of a helical joint is the torque row plus ``pitch_i`` times the force row, like
its effort. This is Pinocchio's ``computeGeneralizedGravityDerivatives``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike

from .._typing import Array, BoolArray
from ..algebra.quaternion import qrotate
from ..model.defaults import pose_arguments
from ..model.joint_types import joint_rates
from .gravity import accumulate_centroids, joint_transforms, prepare
from .kinematics import base_from_joint

if TYPE_CHECKING:
    from ..model.model import Model

__all__ = [
    "ancestor_matrix",
    "gravity_jacobian",
    "torques_and_jacobian",
]


def ancestor_matrix(model: Model) -> BoolArray:
    """``anc[i, j]`` is true when joint ``j`` is a strict ancestor of joint ``i``, shape (n, n)."""
    n = model.n
    anc = np.zeros((n, n), dtype=bool)
    # root to leaves: a joint's ancestors are its parent's ancestors and its parent
    for i in range(n):
        p = model.joint_parent[i]
        if p >= 0:
            anc[i] = anc[p]
            anc[i, p] = True
    return anc


def _dot(a: Array, b: Array) -> Array:
    """``a_i . b_j`` for every pair: (..., n, 3) x (..., n, 3) -> (..., n, n)."""
    out: Array = np.einsum("...ik,...jk->...ij", a, b)
    return out


def torques_and_jacobian(model: Model, q: Array, g0: Array, body: Array) -> tuple[Array, Array]:
    """Efforts (..., n) and ``d tau / d q`` (..., n, n) of checked inputs, in one pass.

    ``q`` (..., n) joint positions, ``g0`` (3,) gravity in ``O_0``, ``body`` (n, 4) the body
    centroids ``C_i`` with any payload added. The efforts are eq. (28)-(29) in ``O_0``.
    """
    b = joint_transforms(model, q)
    a = accumulate_centroids(model, b, body)
    r = base_from_joint(model, b)[..., :4]
    w = qrotate(r, model.joint_axis)  # (..., n, 3)
    s = qrotate(r, a[..., 1:])
    m = a[..., 0]
    p = np.cross(w, s)
    g = np.cross(w, np.broadcast_to(g0, w.shape))

    turn, slide = joint_rates(model.joint_type, model.joint_pitch)
    turns = turn != 0.0  # revolute and helical joints rotate their subtree
    d = np.where(turns[:, None], p, 0.0) + (slide * m)[..., None] * w

    anc = ancestor_matrix(model)
    above = anc & turns[None, :]  # strict ancestors that rotate
    own = np.diag(turns)
    torque_rows = np.where(above | own, _dot(p, g), 0.0) + np.where(anc.T, _dot(g, d), 0.0)
    force_rows = np.where(above, -m[..., :, None] * _dot(g, w), 0.0)
    torque = -np.einsum("...ik,k->...i", p, g0)
    force = -m * np.einsum("...ik,k->...i", w, g0)
    # the joint-type rule, for the efforts and row by row for their derivatives
    tau = turn * torque + slide * force
    jac = turn[:, None] * torque_rows + slide[:, None] * force_rows
    # a ball's rows measure its torque in the frame before the later rows' turns; its
    # efforts are the child frame's: d tau_k / d theta_j (k before j) loses (e_k x e_j) . tau
    for f in model.ball_rows:
        jac[..., f, f + 1] -= tau[..., f + 2]
        jac[..., f, f + 2] += tau[..., f + 1]
        jac[..., f + 1, f + 2] -= tau[..., f]
    return tau, jac


def gravity_jacobian(model: Model, q: ArrayLike, **pose: Any) -> Array:
    """``d tau_i / d q_j``, shape (..., n, n), analytically from the recursion.

    For a ball joint, the columns of its three rows are the derivatives along turns of the
    child about its own x, y and z axes (``Q -> Q exp(theta e_k / 2)``), the coordinates of
    its velocity (:mod:`dqgravity.model.configuration`).

    Row ``i`` is the gradient of :meth:`gravity_torques` ``[i]``. Derived from the
    accumulated centroids (eq. 32-33) and gravity (eq. 34) of the same pass, not by
    finite differences (see :mod:`dqgravity.reference.derivatives`); equals Pinocchio's
    ``computeGeneralizedGravityDerivatives``. Arguments as for :meth:`gravity_torques`.
    """
    n = model.n
    # the (..., n, n) products of torques_and_jacobian, a few at a time, and the passes
    per_config = n * (4 * n + 16)
    found = prepare(model, q, *pose_arguments("gravity_jacobian", pose), per_config=per_config)
    return torques_and_jacobian(model, *found)[1]
