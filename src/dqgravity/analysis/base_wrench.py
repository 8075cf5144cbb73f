"""The gravity wrench a robot's base must carry: a floating base's six rows.

A floating-base robot (a humanoid, a quadruped, an arm on a mobile base) hangs its weight
on its base, which the feet, a mount or a force-torque sensor must hold. The whole robot's
accumulated centroid ``A_0 = M + eps M c`` in the base frame ``O_0`` (eq. 32-33 one step
past the root joints, as :func:`dqgravity.reference.energy.robot_centroid`) holds all of
it: with ``g_0 = r_base^* g r_base`` (eq. 34 at the root), the wrench that holds the robot
still against gravity is eq. (28)-(29) taken at the root, without a projection on an axis,

    f_0 = -direct(A_0) g_0 = -M g_0,        n_0 = -(dual(A_0) x g_0) = -M c x g_0,

the force and its moment about the base origin. These are Pinocchio's six free-flyer rows
of ``rnea(q, 0, 0)`` (``computeGeneralizedGravity``) on a model whose root joint is a
``JointModelFreeFlyer``: linear then angular, in the base's own axes.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike

from .._typing import Array
from ..model.defaults import MODEL_POSE, pose_arguments
from ..reference.energy import robot_centroid
from ..reference.gravity import model_base_gravity

if TYPE_CHECKING:
    from ..model.model import Model

__all__ = ["base_wrench"]


def base_wrench(model: Model, q: ArrayLike, **pose: Any) -> Array:
    """The gravity wrench the base must carry to hold the robot still, shape (..., 6).

    ``(fx, fy, fz, nx, ny, nz)``: the force [N] and its moment [N m] about the base
    origin, both in the base frame ``O_0`` (the root link's frame; with a ``floating``
    URDF joint, its child link's), that the base's support (the feet, a mount, a
    force-torque sensor under it) gives the robot: ``f_0 = -M g_0`` and
    ``n_0 = -M c x g_0``, with ``A_0 = M + eps M c`` the whole robot's accumulated
    centroid (eq. 32-33 at the base, payload included) and ``g_0 = r_base^* g r_base``
    gravity in the base frame (eq. 34). It is the sign of the joint efforts (what holds
    against gravity): under the default gravity and an upright base, ``fz = M * 9.81``.

    Equals the six free-flyer rows of Pinocchio's ``rnea(q, 0, 0)`` on the same robot
    built with a ``JointModelFreeFlyer`` root (its ``q`` holds ``base_orientation`` as the
    free flyer's quaternion; the base position does not matter), linear then angular, in
    the base's local frame.

    Parameters
    ----------
    model : Model
    q : array_like, shape (..., n)
        Joint positions [rad, m]; any batch shape.
    gravity : array_like, shape (3,), optional
        Gravity in the world frame [m/s^2]; the model's ``default_gravity`` if omitted.
    base_orientation : array_like, shape (4,), optional
        Unit quaternion ``(w, x, y, z)`` of the base frame in the world; identity if
        omitted.
    payload : optional
        Payloads as in :func:`dqgravity.calls.gravity_torques`; their weight is carried too.

    Returns
    -------
    ndarray, shape (..., 6)
        Force then moment, in ``O_0``, about its origin.
    """
    gravity, base_orientation, payload = pose_arguments("base_wrench", pose, MODEL_POSE)
    g0 = model_base_gravity(model, gravity, base_orientation)
    a0 = robot_centroid(model, q, payload)
    force = -a0[..., :1] * g0
    moment = -np.cross(a0[..., 1:], g0)
    out: Array = np.concatenate([force, moment], axis=-1)
    return out
