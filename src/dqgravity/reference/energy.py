"""The whole robot's centroid ``A_0``: centre of mass and gravitational potential energy.

``A_0`` is the accumulated centroid of eq. (32)-(33) one step further down, in the base
frame ``O_0``: the centroid of the links fixed to the base plus every root joint's
subtree moved into ``O_0``,

    A_0 = C_0 + sum_{roots i} B_i A_i B_i^{-*}.

Its location ``dual(A_0) / direct(A_0)`` (eq. 17) is the centre of mass, and since
``dual(A_0) = sum m c`` the potential energy is ``V = -g_0 . dual(A_0)``, with ``g_0``
gravity in the base frame: zero when the centre of mass is at the base origin. Joint
efforts are ``dV/dq`` (paper eq. 1).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike

from .._typing import Array
from ..algebra.centroid import centroid_location, centroid_transform
from ..model.defaults import (
    model_gravity,
    pose_arguments,
)
from ..model.validate import check_base_orientation, check_gravity, check_q, payload_centroids
from .gravity import accumulate_centroids, checked_base_gravity, joint_transforms

if TYPE_CHECKING:
    from ..model.model import Model

__all__ = ["center_of_mass", "potential_energy", "robot_centroid"]


def robot_centroid(model: Model, q: ArrayLike, payload: Any = None) -> Array:
    """``A_0`` (..., 4): the whole robot's centroid ``(m, m cx, m cy, m cz)`` in ``O_0``."""
    qa = check_q(model, q, per_config=16 * model.n)  # B_i, A_i and their products
    extra, extra_base = payload_centroids(model, payload)
    b = joint_transforms(model, qa)
    a = accumulate_centroids(model, b, model.body_centroid + extra)
    roots = np.flatnonzero(model.joint_parent < 0)
    moved = centroid_transform(b[..., roots, :], a[..., roots, :]).sum(axis=-2)
    out: Array = moved + model.base_centroid + extra_base
    return out


def center_of_mass(model: Model, q: ArrayLike, **pose: Any) -> Array:
    """Centre of mass of the whole robot in the base frame ``O_0`` [m], shape (..., 3).

    The location ``dual(A_0) / direct(A_0)`` (eq. 17) of the robot's centroid
    ``A_0 = C_0 + sum_roots B_i A_i B_i^{-*}`` (eq. 33 at the base), payload included;
    the base origin for a massless robot. ``gravity`` and ``base_orientation`` do not
    change it. Equals Pinocchio's ``centerOfMass``. Arrays of JAX, PyTorch or another
    array API library run :func:`dqgravity.arrays.api.center_of_mass` (same library out;
    the router is :mod:`dqgravity.calls`).
    """
    gravity, base_orientation, payload = pose_arguments("center_of_mass", pose)
    check_gravity(gravity)
    check_base_orientation(base_orientation)
    return centroid_location(robot_centroid(model, q, payload))


def potential_energy(model: Model, q: ArrayLike, **pose: Any) -> Array:
    """Gravitational potential energy ``V = -sum m g . c`` [J], shape (...).

    ``c`` is each mass's position in the world frame, which is the base frame turned by
    ``base_orientation`` with the same origin: ``V = 0`` when the centre of mass is at
    the base origin. ``gravity_torques == dV/dq`` (paper eq. 1). Equals Pinocchio's
    ``computePotentialEnergy`` (which omits bodies fixed to the base). Arrays of JAX,
    PyTorch or another array API library run :func:`dqgravity.arrays.api.potential_energy`
    (the router is :mod:`dqgravity.calls`).
    """
    gravity, base_orientation, payload = pose_arguments("potential_energy", pose)
    g0 = checked_base_gravity(model_gravity(model, gravity), base_orientation)
    a0 = robot_centroid(model, q, payload)
    energy: Array = -np.einsum("...i,i->...", a0[..., 1:], g0)
    return energy
