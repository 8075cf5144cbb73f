"""The gravity algorithm in NumPy: the readable reference (paper sections III-B and IV).

For a batch of configurations ``q`` (..., n) it runs

1. ``B_i = N_i J_i(q_i)`` for every joint (eq. 35-36);
2. a backward pass, leaves to root: ``A_i = C_i + sum_children B_c A_c B_c^{-*}``
   (eq. 32-33), every centroid in its joint's frame;
3. a forward pass, root to leaves: ``g_i = r_i^* g_parent r_i`` with ``r_i = direct(B_i)``
   (eq. 34), starting from gravity in the base frame ``g_0``;
4. ``tau_i = -(dual(A_i) x g_i) . u_i`` and ``f_i = -direct(A_i) g_i . u_i`` (eq. 28-29).

Loops run over joints; every step is vectorised over the batch. The functions here use
the dual-quaternion algebra of :mod:`dqgravity.algebra.dual_quaternion` literally. The C
core (``src/dqgravity/fast/csrc/passes.c``), which the public ``Model.gravity_torques``,
``centroids`` and ``local_gravity`` run through :mod:`dqgravity.fast.compiled`, expands
the same products by hand and must agree with these functions to about 1e-12.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike

from .._typing import Array
from ..algebra.centroid import centroid_transform
from ..algebra.dual_quaternion import dqfrom_rt, dqmul
from ..algebra.quaternion import qfrom_axis_angle, qrotate_inverse
from ..model.configuration import split_q
from ..model.defaults import (
    DEFAULT_BASE_ORIENTATION,
    DEFAULT_GRAVITY,
    model_gravity,
    pose_arguments,
)
from ..model.joint_types import joint_rates
from ..model.validate import check_base_orientation, check_gravity, check_q, payload_bodies

if TYPE_CHECKING:
    from ..model.model import Model

__all__ = [
    "accumulate_centroids",
    "base_gravity",
    "centroids",
    "checked_base_gravity",
    "efforts_from",
    "gravity_torques",
    "joint_transforms",
    "leaves_to_root",
    "local_gravity",
    "passes",
    "prepare",
    "propagate_gravity",
]


def joint_transforms(model: Model, q: Array) -> Array:
    """``B_i = N_i J_i(q_i)`` (eq. 35), shape (..., n, 8): ``parent_from_joint``.

    ``J_i`` rotates by ``q_i`` about ``u_i`` (revolute, eq. 36), translates by ``q_i u_i``
    (prismatic) or does both with translation ``pitch_i q_i u_i`` (helical). ``q`` is
    (..., nq): a ball joint's quaternion is the rotation of its first row's ``J_i``, and
    its other two rows turn by zero (:mod:`dqgravity.model.configuration`).
    """
    quats = None
    if len(model.ball_rows):
        q, quats = split_q(model, q)
    turn, slide = joint_rates(model.joint_type, model.joint_pitch)
    angle = turn * q
    shift = slide * q
    axis = model.joint_axis
    rotation = qfrom_axis_angle(axis, angle)
    if quats is not None:
        rotation[..., model.ball_rows, :] = quats
    j = dqfrom_rt(rotation, shift[..., None] * axis)
    return dqmul(model.joint_neutral, j)


def accumulate_centroids(model: Model, b: Array, body: Array) -> Array:
    """Backward pass (eq. 32-33): accumulated centroids ``A`` (..., n, 4) in each ``O_i``.

    ``b`` (..., n, 8) are the joint transforms, ``body`` (n, 4) the centroids ``C_i``.
    """
    a = np.array(np.broadcast_to(body, b.shape[:-1] + (4,)))
    return leaves_to_root(model, a, lambda i, a_i: centroid_transform(b[..., i, :], a_i))


def leaves_to_root(model: Model, values: Array, move: Callable[[int, Array], Array]) -> Array:
    """The backward pass of every accumulation, in place: ``values[..., p, :] +=
    move(i, values[..., i, :])`` for each joint ``i`` with a parent ``p``, ``i`` from
    ``n - 1`` down, so that each subtree is complete before it is moved into its parent;
    ``move`` takes the child's row into the parent's frame (eq. 32-33 for centroids).
    Returns ``values``."""
    parent = model.joint_parent
    for i in range(model.n - 1, -1, -1):
        p = parent[i]
        if p >= 0:
            values[..., p, :] += move(i, values[..., i, :])
    return values


def propagate_gravity(model: Model, b: Array, g0: Array) -> Array:
    """Forward pass (eq. 34): gravity ``g_i`` (..., n, 3) in each ``O_i`` from ``g0`` (3,)."""
    g = np.empty(b.shape[:-1] + (3,))
    parent = model.joint_parent
    # root to leaves: the parent's gravity is known before its children need it
    for i in range(model.n):
        p = parent[i]
        above = g0 if p < 0 else g[..., p, :]
        g[..., i, :] = qrotate_inverse(b[..., i, :4], above)
    return g


def efforts_from(model: Model, a: Array, g: Array) -> Array:
    """Efforts (..., n): torque (eq. 28) and force (eq. 29) about and along each axis, combined
    by the joint-type rule of :func:`dqgravity.model.joint_types.joint_rates`."""
    u = model.joint_axis
    torque = -np.einsum("...i,...i->...", np.cross(a[..., 1:], g), u)
    force = -a[..., 0] * np.einsum("...i,...i->...", g, u)
    turn, slide = joint_rates(model.joint_type, model.joint_pitch)
    out: Array = turn * torque + slide * force
    return out


def base_gravity(gravity: Array, base_orientation: Array) -> Array:
    """Gravity in the base frame: ``g_0 = r_base^* g_world r_base``."""
    return qrotate_inverse(base_orientation, gravity)


def checked_base_gravity(gravity: ArrayLike, base_orientation: ArrayLike) -> Array:
    """:func:`base_gravity` of world gravity and base orientation, both validated first."""
    return base_gravity(check_gravity(gravity), check_base_orientation(base_orientation))


def model_base_gravity(model: Model, gravity: Any, base_orientation: Any) -> Array:
    """``g_0`` (3,) of a call's world ``gravity`` and ``base_orientation``, both checked;
    ``gravity`` None (or the default) is the model's own ``default_gravity`` and
    ``base_orientation`` None the base upright: the pose arguments of the dynamics calls
    and :func:`dqgravity.base_wrench`."""
    g = model_gravity(model, DEFAULT_GRAVITY if gravity is None else gravity)
    r = DEFAULT_BASE_ORIENTATION if base_orientation is None else base_orientation
    return checked_base_gravity(g, r)


#: Float64 values a configuration the passes here hold at once: ``B_i`` (8 n), ``A_i``
#: (4 n), ``g_i`` (3 n) and the efforts (n); a batch beyond memory is refused with its size.
PASSES_PER_JOINT = 16


def prepare(
    model: Model,
    q: ArrayLike,
    gravity: ArrayLike,
    base_orientation: ArrayLike,
    payload: Any,
    per_config: int | None = None,
) -> tuple[Array, Array, Array]:
    """Validated ``q`` (..., n), ``g_0`` (3,) and body centroids with the payload (n, 4);
    ``per_config`` float64 values a configuration (default: the passes') must fit in
    memory."""
    per_config = PASSES_PER_JOINT * model.n if per_config is None else per_config
    qa = check_q(model, q, per_config=per_config)
    g0 = checked_base_gravity(model_gravity(model, gravity), base_orientation)
    return qa, g0, payload_bodies(model, payload)


def passes(model: Model, q: ArrayLike, **pose: Any) -> tuple[Array, Array, Array]:
    """Efforts (..., n), accumulated centroids (..., n, 4) and local gravity (..., n, 3).

    Both passes once, in NumPy: the oracle of the compiled kernel. ``pose``: the keyword
    arguments ``gravity``, ``base_orientation`` and ``payload`` of
    :func:`dqgravity.calls.gravity_torques`, with its defaults.
    """
    qa, g0, body = prepare(model, q, *pose_arguments("passes", pose))
    b = joint_transforms(model, qa)
    a = accumulate_centroids(model, b, body)
    g = propagate_gravity(model, b, g0)
    return efforts_from(model, a, g), a, g


def gravity_torques(model: Model, q: ArrayLike, **pose: Any) -> Array:
    """Gravity efforts (..., n) in NumPy; ``pose`` as for :func:`passes`."""
    return passes(model, q, **pose)[0]


def centroids(model: Model, q: ArrayLike, **pose: Any) -> Array:
    """Accumulated centroids (..., n, 4) in NumPy; ``pose`` as for :func:`passes`."""
    return passes(model, q, **pose)[1]


def local_gravity(model: Model, q: ArrayLike, **pose: Any) -> Array:
    """Local gravity (..., n, 3) in NumPy; ``pose`` as for :func:`passes`."""
    return passes(model, q, **pose)[2]
