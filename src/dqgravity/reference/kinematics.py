"""Forward kinematics on dual quaternions: where each joint frame is in the base frame."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from ..algebra.dual_quaternion import dqmul

if TYPE_CHECKING:
    from ..model.model import Model


__all__ = ["base_from_joint", "base_from_link"]

Array = NDArray[np.float64]


def base_from_joint(model: Model, b: Array) -> Array:
    """Poses ``base_from_joint`` (..., n, 8) from joint transforms ``b = B_i`` (..., n, 8).

    ``X_i = X_parent B_i`` (eq. 12), with ``X = 1`` for the base.
    """
    x = np.empty_like(b)
    parent = model.joint_parent
    # root to leaves: a parent's pose is known before its children's
    for i in range(model.n):
        p = parent[i]
        x[..., i, :] = b[..., i, :] if p < 0 else dqmul(x[..., p, :], b[..., i, :])
    return x


def base_from_link(model: Model, b: Array) -> Array:
    """Poses ``base_from_link`` (..., L, 8) of every link, fixed links included."""
    x = base_from_joint(model, b)
    identity = np.broadcast_to(np.array([1.0, 0, 0, 0, 0, 0, 0, 0]), b.shape[:-2] + (1, 8))
    body = np.concatenate([identity, x], axis=-2)  # index 0 is the base
    return dqmul(body[..., model.link_joint + 1, :], model.link_placement)
