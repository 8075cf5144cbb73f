"""Forward kinematics on dual quaternions: where each joint frame is in the base frame."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from .._typing import Array
from ..algebra.dual_quaternion import DQ_IDENTITY, dqmul

if TYPE_CHECKING:
    from ..model.model import Model


__all__ = ["base_from_joint", "base_from_link"]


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


def base_from_link(
    model: Model,
    b: Array,
    x: Array | None = None,
    links: NDArray[np.int64] | None = None,
) -> Array:
    """Poses ``base_from_link`` (..., L, 8) of every link (or of ``links``), fixed links too.

    ``X_link = X_{link_joint} joint_from_link``; ``x`` (..., n, 8) is
    :func:`base_from_joint` of ``b`` when the caller has it already.
    """
    if x is None:
        x = base_from_joint(model, b)
    chosen = slice(None) if links is None else links
    identity = np.broadcast_to(DQ_IDENTITY, b.shape[:-2] + (1, 8))
    body = np.concatenate([identity, x], axis=-2)  # index 0 is the base
    return dqmul(body[..., model.link_joint[chosen] + 1, :], model.link_placement[chosen])
