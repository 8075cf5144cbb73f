"""Torque sweeps: every joint's effort while one joint moves through its range."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike

from .._errors import InputError
from .._typing import Array
from ..model.configuration import refuse_ball_joints
from ..model.defaults import DEFAULT_BASE_ORIENTATION, DEFAULT_GRAVITY
from ..model.validate import check_q
from .limits import search_limits

if TYPE_CHECKING:
    from ..model.model import Model

from .envelope import _units

__all__ = ["MAX_POINTS", "TorqueSweep", "torque_sweep"]

#: Most positions one sweep evaluates (a plot shows a few hundred).
MAX_POINTS = 1_000_000


@dataclass(frozen=True, eq=False)
class TorqueSweep:
    """Every joint's effort while one joint sweeps its range (see :func:`torque_sweep`)."""

    joint: str
    """The swept joint's name."""
    index: int
    """The swept joint's position in ``joint_names``."""
    joint_names: tuple[str, ...]
    """Every joint, shape (n,): the order of the columns of ``q`` and ``torques``."""
    units: tuple[str, ...]
    """Per joint: ``"N m"`` (revolute, helical) or ``"N"`` (prismatic)."""
    values: Array
    """The swept joint's positions (points,) [rad or m], evenly spaced over its search range
    (:func:`~dqgravity.analysis.limits.search_limits`)."""
    q: Array
    """The poses (points, n): the other joints held at ``torque_sweep``'s ``q``, the swept
    one at ``values``."""
    torques: Array
    """The efforts (points, n) [N m or N] at those poses."""


def torque_sweep(
    model: Model,
    joint: str | int,
    *,
    points: int = 181,
    q: ArrayLike | None = None,
    joint_limits: Any = None,
    gravity: ArrayLike = DEFAULT_GRAVITY,
    base_orientation: ArrayLike = DEFAULT_BASE_ORIENTATION,
    payload: Any = None,
) -> TorqueSweep:
    """Efforts of every joint while ``joint`` (name or index) sweeps its search range.

    The other joints stay at ``q`` (n,) (default: zeros); ``points`` evenly spaced
    positions cover the range of :func:`search_limits`.
    """
    refuse_ball_joints(model, "torque_sweep")
    if isinstance(joint, (int, np.integer)) and not isinstance(joint, bool):
        if not 0 <= joint < model.n:
            raise InputError(f"joint index {joint} is out of range for {model.n} joints")
        index = int(joint)
    else:
        index = model.joint_index(str(joint))
    if isinstance(points, bool) or not isinstance(points, (int, np.integer)) or points < 2:
        raise InputError(f"points must be an integer >= 2, got {points!r}")
    if points > MAX_POINTS:
        raise InputError(f"points is {points:,}, more than the {MAX_POINTS:,} a sweep evaluates")
    held = np.zeros(model.n) if q is None else check_q(model, q)
    if held.ndim != 1:
        raise InputError(f"q must be one pose of shape ({model.n},), got shape {held.shape}")
    lower, upper = search_limits(model, joint_limits)
    values = np.linspace(lower[index], upper[index], int(points))
    poses = np.repeat(held[None, :], len(values), axis=0)
    poses[:, index] = values
    tau = model.gravity_torques(
        poses, gravity=gravity, base_orientation=base_orientation, payload=payload
    )
    return TorqueSweep(
        joint=model.joint_names[index],
        index=index,
        joint_names=model.joint_names,
        units=_units(model),
        values=values,
        q=poses,
        torques=tau,
    )
