"""The dynamics in NumPy: the readable reference (recursive Newton-Euler and composite
rigid bodies written with dual-quaternion twists and wrenches; ``docs/dynamics.md``).

For a batch of configurations ``q``, velocities ``qd`` and accelerations ``qdd`` (..., n):

1. ``B_i = N_i J_i(q_i)`` for every joint (eq. 35-36), as for gravity;
2. a forward pass, root to leaves: the twist ``xi_i = B_i^* xi_parent B_i + s_i qd_i`` and
   its derivative ``a_i = B_i^* a_parent B_i + s_i qdd_i + xi_i X s_i qd_i`` of every body
   in ``O_i``, with the joint's screw ``s_i = turn_i u_i + eps slide_i u_i`` and the base
   moving with ``a_0 = -eps g_0`` (gravity as an upward acceleration of the base);
3. each body's wrench ``f_i = M_i(a_i) + xi_i X M_i(xi_i)`` (:func:`inertia_apply`);
4. a backward pass, leaves to root: ``W_i = f_i + sum_children B_c W_c B_c^*``, as the
   centroids are accumulated in eq. 32-33;
5. the effort ``tau_i = <s_i, W_i> + armature_i qdd_i``, the power of ``W_i`` on ``s_i``.

With ``qd = qdd = 0`` every twist is zero, ``a_i = -eps g_i`` with ``g_i`` of eq. 34, the
wrenches are ``-(m g_i) - eps (dual(A_i) x g_i)`` and step 5 is eq. 28-29: the gravity
efforts of :mod:`dqgravity.reference.gravity`. Loops run over joints; every step is
vectorised over the batch. The algebra of twists and wrenches is
:mod:`dqgravity.algebra.screw`.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike

from .._typing import Array
from ..algebra.screw import (
    dual_cross,
    dual_pairing,
    dual_vector,
    inertia_apply,
    inertia_to_parent,
    screw_to_child,
    screw_to_parent,
)
from ..model.defaults import MODEL_POSE, pose_arguments
from ..model.joint_types import joint_rates
from ..model.payload import payload_inertias
from ..model.validate import check_motion, check_q
from .gravity import accumulate_centroids, joint_transforms, leaves_to_root, model_base_gravity

if TYPE_CHECKING:
    from ..model.model import Model

__all__ = [
    "DYNAMICS_PER_JOINT",
    "accumulate_wrenches",
    "body_wrenches",
    "composite_inertias",
    "dynamics_regressor",
    "forward_pass",
    "inverse_dynamics",
    "joint_screws",
    "mass_matrix",
    "nonlinear_effects",
]

#: Float64 values a configuration the passes here hold at once, per joint: ``B_i``, the
#: twists, their derivatives, the body wrenches and the accumulated wrenches (8 each), with
#: ``q``, ``qd``, ``qdd`` and the efforts; a batch beyond memory is refused with its size.
DYNAMICS_PER_JOINT = 48

#: Regressor columns of one link's ten parameters ``(m, h, Ixx, Ixy, Iyy, Ixz, Iyz, Izz)``
#: -> the library's six numbers ``(ixx, ixy, ixz, iyy, iyz, izz)``.
_SIX_OF_PARAMETERS = (0, 1, 3, 2, 4, 5)


def joint_screws(model: Model) -> Array:
    """The joints' screws ``s_i = turn_i u_i + eps slide_i u_i`` (n, 8) in ``O_i``.

    ``J_i`` turns by ``turn q`` about ``u_i`` through the origin of ``O_i`` and slides by
    ``slide q`` along it, so a unit rate of ``q_i`` is this twist of ``O_i``, and the effort
    of a wrench ``W`` on the joint is its power ``<s_i, W>`` (eq. 28-29: torque about ``u_i``
    times ``turn``, force along ``u_i`` times ``slide``).
    """
    turn, slide = joint_rates(model.joint_type, model.joint_pitch)
    u = model.joint_axis
    return dual_vector(turn[:, None] * u, slide[:, None] * u)


def _rigid_bodies(model: Model, payload: Any) -> tuple[Array, Array]:
    """Every body's centroid ``C_i`` (n, 4) and inertia ``I_i`` (n, 6) about the origin of
    ``O_i``, a payload's rigid bodies (or point masses) added."""
    centroid, inertia = payload_inertias(model, payload)
    return model.body_centroid + centroid[1:], model.body_inertia + inertia[1:]


def forward_pass(model: Model, b: Array, qd: Array, qdd: Array, g0: Array) -> tuple[Array, Array]:
    """Twists ``xi_i`` and their derivatives ``a_i`` (..., n, 8) of every body, in ``O_i``.

    Root to leaves, with the base at rest and accelerated by ``-g_0`` (so that gravity
    enters every ``a_i`` as ``-eps g_i``, eq. 34). The rows of a ball joint turn about
    concurrent axes at one instant: its acceleration's velocity term is the twist entering
    the ball crossed with the ball's whole rate, ``xi_in x (s qd)``, so each of its second
    and third rows takes off the cross products of the rows before it in the ball
    (:mod:`dqgravity.model.configuration`).
    """
    s = joint_screws(model)
    within = np.zeros(model.n, dtype=np.int64)  # rows before row i in its ball joint
    within[model.ball_rows + 1] = 1
    within[model.ball_rows + 2] = 2
    shape = b.shape[:-2] + (8,)
    rest = np.zeros(shape)
    lifted = np.broadcast_to(dual_vector(np.zeros(3), -g0), shape)
    xi = np.empty(b.shape)
    a = np.empty(b.shape)
    parent = model.joint_parent
    # root to leaves: a parent's motion is known before its children's
    for i in range(model.n):
        p = parent[i]
        b_i = b[..., i, :]
        rate = s[i] * qd[..., i, None]  # the joint's own twist s_i qd_i
        xi[..., i, :] = screw_to_child(b_i, rest if p < 0 else xi[..., p, :]) + rate
        carried = screw_to_child(b_i, lifted if p < 0 else a[..., p, :])
        a[..., i, :] = carried + s[i] * qdd[..., i, None] + dual_cross(xi[..., i, :], rate)
        if within[i]:
            before = sum(s[i - k] * qd[..., i - k, None] for k in range(1, within[i] + 1))
            a[..., i, :] -= dual_cross(before, rate)
    return xi, a


def body_wrenches(centroid: Array, inertia: Array, xi: Array, a: Array) -> Array:
    """Each body's wrench ``f = M(a) + xi X M(xi)`` (..., 8): Newton and Euler at once.

    ``M`` is :func:`dqgravity.algebra.screw.inertia_apply` of the body's ``(m, h)`` and
    ``I_o``; ``M(xi)`` is its momentum, whose rate in the moving frame is ``xi X M(xi)``.
    """
    momentum = inertia_apply(centroid, inertia, xi)
    return inertia_apply(centroid, inertia, a) + dual_cross(xi, momentum)


def accumulate_wrenches(model: Model, b: Array, f: Array) -> Array:
    """Backward pass: the wrench ``W_i`` (..., n, 8) joint ``i`` transmits, in ``O_i``.

    ``W_i = f_i + sum_children B_c W_c B_c^*``, as eq. 32-33 accumulate centroids.
    """
    return leaves_to_root(model, np.array(f), lambda i, w_i: screw_to_parent(b[..., i, :], w_i))


def inverse_dynamics(
    model: Model, q: ArrayLike, qd: ArrayLike, qdd: ArrayLike, **pose: Any
) -> Array:
    """Joint efforts (..., n) that give the robot accelerations ``qdd`` at ``(q, qd)``.

    Recursive Newton-Euler with dual-quaternion twists and wrenches (this module's
    docstring, ``docs/dynamics.md``): ``tau = M(q) qdd + C(q, qd) qd + g(q)`` plus
    ``joint_armature * qdd``. ``q``, ``qd`` and ``qdd`` have shape (..., n) or broadcast to
    one; ``gravity`` (world frame, default the model's own ``default_gravity``),
    ``base_orientation`` (``world_from_base``) and ``payload`` (:class:`~dqgravity.Centroid`
    point masses or :class:`~dqgravity.RigidBody` bodies per link) as in
    :func:`dqgravity.calls.gravity_torques`. With ``qd = qdd = 0`` it equals
    ``gravity_torques``. Equals Pinocchio's ``rnea`` and MuJoCo's ``mj_rne``.
    """
    gravity, base_orientation, payload = pose_arguments("inverse_dynamics", pose, MODEL_POSE)
    qa, qda, qdda = check_motion(model, q, qd, qdd, per_config=DYNAMICS_PER_JOINT * model.n)
    g0 = model_base_gravity(model, gravity, base_orientation)
    centroid, inertia = _rigid_bodies(model, payload)
    b = joint_transforms(model, qa)
    xi, a = forward_pass(model, b, qda, qdda, g0)
    w = accumulate_wrenches(model, b, body_wrenches(centroid, inertia, xi, a))
    out: Array = dual_pairing(joint_screws(model), w) + model.joint_armature * qdda
    return out


def nonlinear_effects(model: Model, q: ArrayLike, qd: ArrayLike, **pose: Any) -> Array:
    """Coriolis, centrifugal and gravity efforts ``C(q, qd) qd + g(q)`` (..., n).

    :func:`inverse_dynamics` with ``qdd = 0``; arguments as there. Equals Pinocchio's
    ``nonLinearEffects`` and MuJoCo's ``qfrc_bias``.
    """
    pose_arguments("nonlinear_effects", pose, MODEL_POSE)
    qa, qda, qdda = check_motion(model, q, qd, None, per_config=DYNAMICS_PER_JOINT * model.n)
    return inverse_dynamics(model, qa, qda, qdda, **pose)


def composite_inertias(
    model: Model, b: Array, centroid: Array, inertia: Array
) -> tuple[Array, Array]:
    """Composite rigid bodies, leaves to root: the accumulated centroid ``A_i`` (..., n, 4)
    of eq. 32-33 and the subtree's inertia ``I^c_i`` (..., n, 6) about the origin of ``O_i``.

    ``I^c_parent += `` the child's ``I^c`` moved by ``B_c``
    (:func:`dqgravity.algebra.screw.inertia_to_parent`, with the child's ``A_c``).
    """
    acc = accumulate_centroids(model, b, centroid)
    ic = np.array(np.broadcast_to(inertia, b.shape[:-1] + (6,)))
    leaves_to_root(model, ic, lambda i, ic_i: inertia_to_parent(b[..., i, :], acc[..., i, :], ic_i))
    return acc, ic


def mass_matrix(model: Model, q: ArrayLike, *, payload: Any = None) -> Array:
    """The joint-space inertia matrix ``M(q)`` (..., n, n), symmetric, armature included.

    Composite rigid bodies: joint ``j``'s column below the diagonal is the power on the
    screws of ``j``'s ancestors of the wrench ``M^c_j(s_j)`` that the subtree of ``j``
    needs to move at a unit rate of ``q_j``, moved down the chain by ``B W B^*``. ``payload``
    as in :func:`inverse_dynamics`. Equals Pinocchio's ``crba`` (symmetrised) and MuJoCo's
    ``mj_fullM``.
    """
    qa = check_q(model, q, per_config=DYNAMICS_PER_JOINT * model.n + model.n * model.n)
    centroid, inertia = _rigid_bodies(model, payload)
    b = joint_transforms(model, qa)
    acc, ic = composite_inertias(model, b, centroid, inertia)
    s = joint_screws(model)
    out = np.zeros(qa.shape[:-1] + (model.n, model.n))
    parent = model.joint_parent
    for j in range(model.n):
        wrench = inertia_apply(acc[..., j, :], ic[..., j, :], s[j])
        out[..., j, j] = dual_pairing(s[j], wrench) + model.joint_armature[j]
        k = j
        # down the chain to the base: the same wrench seen by every ancestor's joint
        while parent[k] >= 0:
            wrench = screw_to_parent(b[..., k, :], wrench)
            k = int(parent[k])
            out[..., k, j] = out[..., j, k] = dual_pairing(s[k], wrench)
    return out


def dynamics_regressor(
    model: Model, q: ArrayLike, qd: ArrayLike, qdd: ArrayLike, **pose: Any
) -> Array:
    """The efforts as a linear map of every link's ten inertial parameters, (..., n, 10 L).

    ``inverse_dynamics(q, qd, qdd) == dynamics_regressor(q, qd, qdd) @
    model.inertial_parameters()`` (no armature, no payload). Columns ``10 l .. 10 l + 9``
    belong to link ``link_names[l]``: ``(m, m cx, m cy, m cz, Ixx, Ixy, Iyy, Ixz, Iyz,
    Izz)`` in its link frame, the inertia about the link frame's origin (Pinocchio's
    ``dynamicParameters`` order). The body wrench of step 3 is linear in them: each column
    is the wrench of a unit parameter at the link's twist and acceleration, moved to
    ``O_i`` and paired with the screws of the joints that carry the link. Links fixed to
    the base give zero columns. With ``qd = qdd = 0`` the first four of each link are
    :func:`dqgravity.calls.gravity_regressor`.
    """
    n_links = len(model.link_names)
    per_config = DYNAMICS_PER_JOINT * model.n + 10 * n_links * (model.n + 8)
    gravity, base_orientation, _ = pose_arguments(
        "dynamics_regressor", pose, MODEL_POSE, payload=False
    )
    qa, qda, qdda = check_motion(model, q, qd, qdd, per_config=per_config)
    g0 = model_base_gravity(model, gravity, base_orientation)
    b = joint_transforms(model, qa)
    xi, a = forward_pass(model, b, qda, qdda, g0)
    s = joint_screws(model)
    unit = np.eye(10)  # one row per parameter
    unit_centroid, unit_inertia = unit[:, :4], unit[:, 4:][:, _SIX_OF_PARAMETERS]
    out = np.zeros(qda.shape + (10 * n_links,))
    parent = model.joint_parent
    for link in range(n_links):
        k = int(model.link_joint[link])
        if k < 0:
            continue
        joint_from_link = model.link_placement[link]
        xi_l = screw_to_child(joint_from_link, xi[..., k, :])[..., None, :]
        a_l = screw_to_child(joint_from_link, a[..., k, :])[..., None, :]
        wrench = screw_to_parent(
            joint_from_link, body_wrenches(unit_centroid, unit_inertia, xi_l, a_l)
        )  # (..., 10, 8) in O_k
        columns = slice(10 * link, 10 * link + 10)
        # down the chain to the base: every joint that carries the link
        while True:
            out[..., k, columns] = dual_pairing(s[k], wrench)
            if parent[k] < 0:
                break
            wrench = screw_to_parent(b[..., k, None, :], wrench)
            k = int(parent[k])
    return out
