"""The dynamics' base parameters: what of the link inertias and armatures the efforts see.

``calibrate(dynamics="fit")`` (:mod:`.calibration`) fits the efforts of a moving robot

    tau(q, qd, qdd) = Y(q, qd, qdd) pi + diag(qdd) a = Y_e(q, qd, qdd) theta_e

with ``Y`` the dynamics regressor (:func:`dqgravity.dynamics_regressor`, (n, 10 L)), ``pi``
every link's ten inertial parameters (:meth:`dqgravity.Model.inertial_parameters`) and
``a`` (n,) the joint armatures: ``theta_e = (pi, a)`` (10 L + n,) over the extended
regressor ``Y_e = [Y, diag(qdd)]``. As for the link centroids at rest (:mod:`.robot`), only
some combinations ``beta = B theta_e`` (r,) change the efforts; pivoted QR of ``Y_e`` over
generic random states picks independent columns and writes the others as combinations of
them (:func:`dynamic_structure`). The features of :mod:`.reduced` are then the columns
``Y_e[..., columns]`` (:func:`dynamic_features`), and the known payload's efforts are
``Y_e`` of its own ten parameters on the link it is mounted on, so gravity and motion alike.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np

from .._typing import Array, IntArray
from ..algebra.inertia import as_rigid_body, inertia_about_origin
from ..model.validate import payload_value
from .reduced import Features
from .robot import _STRUCTURE_SEED, _generic_ranges, _random_poses, _Structure, structure_of

if TYPE_CHECKING:
    from ..model.model import Model

__all__ = [
    "States",
    "dynamic_features",
    "dynamic_structure",
    "extended_regressor",
    "payload_parameters",
]

#: The order of a link's ten parameters (:meth:`Model.inertial_parameters`) from the six
#: numbers ``(ixx, ixy, ixz, iyy, iyz, izz)``.
SIX_TO_TEN = (0, 1, 3, 2, 4, 5)

# Generic speeds [rad/s or m/s] and accelerations of the structural rank test: any generic
# values reveal the same structure; these keep the columns of like size.
_SPEED, _ACCELERATION = 1.5, 3.0


class States(NamedTuple):
    """The rows of a moving robot: positions, velocities and accelerations, each (K, n)."""

    q: Array
    qd: Array
    qdd: Array


def extended_regressor(
    robot: Model, q: Array, qd: Array, qdd: Array, gravity: Any, base_orientation: Any
) -> Array:
    """``Y_e = [Y, diag(qdd)]`` (K, n, 10 L + n): the dynamics regressor and the armatures'
    columns (module docstring)."""
    y = robot.dynamics_regressor(q, qd, qdd, gravity=gravity, base_orientation=base_orientation)
    k, n = q.shape
    out = np.zeros((k, n, y.shape[-1] + n))
    out[:, :, : y.shape[-1]] = y
    out[:, np.arange(n), y.shape[-1] + np.arange(n)] = qdd
    return out


def dynamic_structure(robot: Model, gravity: Any, base_orientation: Any) -> _Structure:
    """The base parameters of ``theta_e = (pi, a)`` (module docstring), as
    :func:`.robot._structure` finds those of the link centroids: pivoted QR of ``Y_e``
    stacked over generic random states (a fixed seed, so the choice and order of the
    columns do not change from call to call), columns scaled to unit norm; ``base_matrix``
    is (r, 10 L + n)."""
    n = robot.n
    p = 10 * len(robot.link_names) + n
    k = max(24, math.ceil(3 * p / max(n, 1)))
    rng = np.random.default_rng(_STRUCTURE_SEED)
    q = _random_poses(rng, _generic_ranges(robot), k)
    qd = rng.uniform(-_SPEED, _SPEED, (k, n))
    qdd = rng.uniform(-_ACCELERATION, _ACCELERATION, (k, n))
    y = extended_regressor(robot, q, qd, qdd, gravity, base_orientation).reshape(k * n, p)
    return structure_of(y)


def payload_parameters(robot: Model, payload: Any) -> Array:
    """The known payload as an addition (10 L + n,) to ``theta_e``: each entry's ten
    inertial parameters on its link (a :class:`~dqgravity.Centroid` is a point mass)."""
    value = payload_value(robot, payload, "known_payload")
    out = np.zeros(10 * len(robot.link_names) + robot.n)
    for _, index, entry in () if value is None else value.entries:
        body = as_rigid_body(entry)
        centroid = np.asarray(body.as_compact(), dtype=float)
        identity = np.array([1.0, 0, 0, 0, 0, 0, 0, 0])
        about = inertia_about_origin(identity, centroid, body.as_inertia())
        out[10 * index : 10 * index + 4] += centroid
        out[10 * index + 4 : 10 * index + 10] += about[list(SIX_TO_TEN)]
    return out


def dynamic_features(
    robot: Model,
    states: States,
    pose: Mapping[str, Any],
    columns: IntArray,
    payload: Array,
    mounted: Array,
) -> Features:
    """The features of a chunk of rows for :func:`.reduced.reduce_samples`: ``rows ->
    (Y_e[rows][..., columns] (c, n, r), the known payload's efforts where mounted (c, n))``
    at ``pose`` (``gravity``, ``base_orientation``); ``payload`` is
    :func:`payload_parameters`."""
    loaded = bool(np.any(payload))
    q, qd, qdd = states

    def features(rows: slice) -> tuple[Array, Array]:
        y = extended_regressor(robot, q[rows], qd[rows], qdd[rows], **pose)
        y_payload = (y @ payload) * mounted[rows, None] if loaded else np.zeros(y.shape[:2])
        return y[..., columns], y_payload

    return features


def parameters_per_row(robot: Model) -> int:
    """Columns of ``Y_e`` per joint (for the chunk size of :func:`.reduced.check_size`)."""
    return 10 * len(robot.link_names) + robot.n
