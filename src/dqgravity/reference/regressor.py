"""The gravity regressor: joint efforts as a linear function of every link's centroid.

The backward pass (eq. 32-33) only adds centroids and moves them by rigid transformations,
both linear in ``(m, m cx, m cy, m cz)``, so the efforts of eq. 28-29 are linear in the
compact centroid of every link. Writing the link's centroid ``(m, h = m c)`` in its own
frame, its contribution to the accumulated centroid of joint ``i`` is
``(m, m p_{i<-l} + R_{i<-l} h)`` (eq. 24: the mass is unchanged, the moment moves with the
link), and

* revolute: ``tau_i = -(dual(A_i) x g_i) . u_i = -dual(A_i) . (g_i x u_i)`` (eq. 28);
* prismatic: ``f_i = -direct(A_i) (g_i . u_i)`` (eq. 29);
* helical: ``tau_i + pitch_i f_i``.

Dot products do not depend on the frame they are evaluated in, so the regressor is built
in the base frame ``O_0`` from one forward pass of poses: with ``U_i`` the axis of joint
``i``, ``t_i`` its origin, ``t_l`` and ``R_l`` the origin and orientation of link ``l``, and
``W_i = g_0 x U_i`` (all in ``O_0``), the columns of link ``l`` in row ``i`` are

* revolute: ``-(t_l - t_i) . W_i`` for ``m`` and ``-R_l^T W_i`` for ``h``;
* prismatic: ``-(g_0 . U_i)`` for ``m`` and zero for ``h``;

and zero when joint ``i`` does not carry link ``l``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._typing import Array, BoolArray
from ..algebra.dual_quaternion import dqtranslation
from ..algebra.quaternion import qrotate, qto_matrix
from ..model.defaults import (
    model_gravity,
    pose_arguments,
)
from ..model.joint_types import joint_rates
from ..model.validate import check_q
from .gravity import checked_base_gravity, joint_transforms
from .kinematics import base_from_joint, base_from_link

if TYPE_CHECKING:
    from ..model.model import Model

__all__ = ["carried_links", "gravity_regressor", "link_columns"]


def carried_links(model: Model, links: NDArray[np.int64] | None = None) -> BoolArray:
    """``carries[i, k]``, shape (n, M): joint ``i`` moves link ``links[k]`` (default: all).

    A link belongs to the body of ``link_joint[l]``; joint ``i`` carries it when ``i`` is
    that joint or one of its ancestors. Links fixed to the base are carried by no joint.
    Each link's chain is walked up to the base, so the cost is the chain length per link.
    """
    chosen = np.arange(len(model.link_names)) if links is None else links
    carries = np.zeros((model.n, len(chosen)), dtype=bool)
    for k, link in enumerate(chosen):
        j = int(model.link_joint[link])
        while j >= 0:
            carries[j, k] = True
            j = int(model.joint_parent[j])
    return carries


def link_columns(model: Model, q: Array, g0: Array, links: NDArray[np.int64]) -> Array:
    """Regressor columns of the chosen links, shape (..., n, len(links), 4).

    ``q`` (..., n) is checked already and ``g0`` (3,) is gravity in the base frame. Entry
    ``[..., i, k, :]`` multiplies link ``links[k]``'s compact centroid ``(m, m c)`` (in the
    link frame) in the effort of joint ``i``.
    """
    b = joint_transforms(model, q)
    x_joint = base_from_joint(model, b)  # base_from_joint, (..., n, 8)
    x_link = base_from_link(model, b, x_joint, links)

    axis = qrotate(x_joint[..., :4], model.joint_axis)  # U_i in O_0, (..., n, 3)
    w = np.cross(g0, axis)  # W_i = g_0 x U_i: gravity's torque arm direction
    t_joint = dqtranslation(x_joint)
    t_link = dqtranslation(x_link)
    r_link = qto_matrix(x_link[..., :4])  # (..., M, 3, 3), link frame -> O_0

    shape = b.shape[:-2] + (model.n, len(links), 4)
    torque = np.empty(shape)
    torque[..., 0] = -(
        np.einsum("...mk,...ik->...im", t_link, w)
        - np.einsum("...ik,...ik->...i", t_joint, w)[..., None]
    )
    torque[..., 1:] = -np.einsum("...mkj,...ik->...imj", r_link, w)
    force = np.zeros(shape)
    force[..., 0] = -np.einsum("...ik,k->...i", axis, g0)[..., None]

    turn, slide = joint_rates(model.joint_type, model.joint_pitch)
    y = turn[:, None, None] * torque + slide[:, None, None] * force
    carries = carried_links(model, links)
    return np.where(carries[:, :, None], y, 0.0)


def gravity_regressor(model: Model, q: ArrayLike, **pose: Any) -> Array:
    """Gravity regressor ``Y`` (..., n, 4 L): the efforts as a linear map of the centroids.

    ``gravity_torques(q) == gravity_regressor(q) @ centroid_parameters()``.

    The efforts of eq. 28-29 are linear in every link's compact centroid
    ``(m, m cx, m cy, m cz)`` (in that link's frame): column ``4 l + k`` is the effort
    per unit of component ``k`` of link ``link_names[l]``. Links fixed to the base give
    zero columns. Derived from the backward pass (eq. 32-33) in
    :mod:`dqgravity.reference.regressor`; ``gravity`` and ``base_orientation`` as in
    :meth:`gravity_torques`. Arrays of JAX, PyTorch or another array API library run
    :func:`dqgravity.arrays.api.gravity_regressor` (same library out; the router is
    :mod:`dqgravity.calls`).
    """
    gravity, base_orientation, _ = pose_arguments("gravity_regressor", pose, payload=False)
    qa = check_q(model, q)
    g0 = checked_base_gravity(model_gravity(model, gravity), base_orientation)
    links = np.arange(len(model.link_names), dtype=np.int64)
    y = link_columns(model, qa, g0, links)
    return y.reshape(y.shape[:-2] + (4 * len(links),))
