"""Whole-robot identification: the identifiable (base) combinations of all link centroids."""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from .._typing import Array, IntArray
from ..model.configuration import refuse_ball_joints
from ..model.coupled import require_tree
from ..model.defaults import DEFAULT_BASE_ORIENTATION, DEFAULT_GRAVITY, model_gravity
from ..model.validate import check_base_orientation, check_gravity, check_q
from ..reference.gravity import base_gravity, checked_base_gravity
from ..reference.regressor import link_columns
from .leastsq import (
    _RANK_TOL,
    _ZERO,
    MAX_CONDITION,
    IdentificationError,
    _check_samples,
    _check_weights,
    _fit,
    _pivoted_qr,
    _require_dof,
    _StdErrors,
)

if TYPE_CHECKING:
    from ..model.model import Model


# Poses and seed of the structural rank test of identify_robot: generic random poses make
# every exact linear dependence of the columns appear, and a fixed seed keeps the base
# parameters (their choice and order) the same from call to call.
_STRUCTURE_SEED = 20260421


def _generic_ranges(robot: Model) -> Array:
    """Ranges (n, 2) for generic poses of the structural rank tests only: the model's
    limits where finite, else +-pi (any generic values reveal the same structure). Ranges
    for poses a user sees come from :func:`dqgravity.analysis.limits.search_limits`."""
    lo = np.where(np.isfinite(robot.joint_lower), robot.joint_lower, -math.pi)
    hi = np.where(np.isfinite(robot.joint_upper), robot.joint_upper, math.pi)
    return np.stack([lo, hi], axis=-1)


def _random_poses(rng: np.random.Generator, limits: Array, k: int) -> Array:
    return rng.uniform(limits[:, 0], limits[:, 1], size=(k, len(limits)))


@dataclass(frozen=True, eq=False)
class _Structure:
    columns: IntArray  # (r,) independent columns of the regressor, in pivot order
    base_matrix: Array  # (r, 4L): base parameters = base_matrix @ centroid_parameters
    scale: Array  # (r,) column scale of the independent columns


def _structure(robot: Model, g0: Array) -> _Structure:
    """Which combinations of link centroids the efforts depend on (base parameters).

    Pivoted QR of the regressor stacked over generic random poses, columns scaled to unit
    norm: the pivots are independent columns ``Y_1``, the rest are ``Y_2 = Y_1 K`` for all
    poses, so ``Y theta = Y_1 (theta_1 + K theta_2)`` and the base parameters are
    ``beta = theta_1 + K theta_2``.
    """
    n_links = len(robot.link_names)
    p = 4 * n_links
    k = max(24, math.ceil(3 * p / max(robot.n, 1)))
    rng = np.random.default_rng(_STRUCTURE_SEED)
    q = _random_poses(rng, _generic_ranges(robot), k)
    y = link_columns(robot, q, g0, np.arange(n_links, dtype=np.int64)).reshape(k * robot.n, p)
    return structure_of(y)


def structure_of(y: Array) -> _Structure:
    """The base parameters of a regressor sampled at generic rows ``y`` (rows, p): its
    independent columns by QR with column pivoting on unit-norm columns, and the matrix
    ``(r, p)`` that maps every parameter onto them (dependent columns as combinations of
    the independent ones; a column that is zero everywhere maps to nothing)."""
    p = y.shape[1]
    norms = np.linalg.norm(y, axis=0)
    live = norms > _ZERO * max(float(norms.max(initial=0.0)), 1e-300)
    scale = np.where(live, 1.0 / np.where(live, norms, 1.0), 0.0)
    perm, r = _pivoted_qr(y * scale, _RANK_TOL)
    rank = len(r)
    independent, dependent = perm[:rank], perm[rank:]
    k_scaled = np.linalg.solve(r[:, :rank], r[:, rank:])  # Y_s2 = Y_s1 K_s
    # back to unscaled columns: Y_2 = Y_1 diag(s_1) K_s diag(1 / s_2); dead columns stay 0
    s2 = scale[dependent]
    inv_s2 = np.where(s2 > 0, 1.0 / np.where(s2 > 0, s2, 1.0), 0.0)
    base = np.zeros((rank, p))
    base[np.arange(rank), independent] = 1.0
    base[:, dependent] = scale[independent][:, None] * k_scaled * inv_s2[None, :]
    return _Structure(independent.astype(np.int64), base, scale[independent])


def _parameter_names(robot: Model) -> tuple[str, ...]:
    return tuple(f"{name}.{part}" for name in robot.link_names for part in ("m", "mx", "my", "mz"))


@dataclass(frozen=True, eq=False)
class RobotIdentification(_StdErrors):
    """The identifiable combinations of all link centroids (:func:`identify_robot`).

    With ``theta = robot.centroid_parameters()`` (4 L,), the efforts depend on ``theta``
    only through the base parameters ``beta = base_matrix @ theta`` (r,):
    ``gravity_torques(q) = Y(q)[..., columns] @ beta`` for every pose.

    Attributes
    ----------
    model : Model
        The robot whose kinematics were used (its centroids are only the prior of
        :meth:`to_model`).
    gravity, base_orientation : array (3,), (4,)
        Those of the data; predictions hold for them.
    columns : int array (r,)
        Indices into ``centroid_parameters()`` of the independent regressor columns.
    base_matrix : array (r, 4 L)
        The mapping ``beta = base_matrix @ theta``; columns of zeros are components no
        effort depends on.
    base_parameters : array (r,)
        The estimate of ``beta``.
    covariance : array (r, r)
        Its covariance.
    residual_rms : float
        Root mean square of the efforts not explained [N m or N].
    condition_number : float
        Of the weighted regressor of the base parameters, columns scaled to unit norm over
        generic poses.
    """

    model: Model
    gravity: Array
    base_orientation: Array
    columns: IntArray
    base_matrix: Array
    base_parameters: Array
    covariance: Array
    residual_rms: float
    condition_number: float

    @property
    def parameter_names(self) -> tuple[str, ...]:
        """Names (4 L,) of ``centroid_parameters()``: ``"link.m"``, ``"link.mx"``, ..."""
        return _parameter_names(self.model)

    @property
    def column_names(self) -> tuple[str, ...]:
        """Names (r,) of the regressor columns ``columns`` indexes: ``"link3.mx"``, ..."""
        names = self.parameter_names
        return tuple(names[int(c)] for c in self.columns)

    @property
    def base_expressions(self) -> tuple[str, ...]:
        """Each base parameter as a combination, e.g. ``"link3.mx + 0.39225 link4.m + ..."``."""
        names = self.parameter_names
        out = []
        for row, col in zip(self.base_matrix, self.columns, strict=True):
            terms = [names[col]]
            for j in np.flatnonzero(np.abs(row) > 1e-9):
                if j != col:
                    sign = "+" if row[j] > 0 else "-"
                    size = abs(float(row[j]))
                    factor = "" if abs(size - 1.0) < 1e-12 else f"{size:.6g} "
                    terms.append(f"{sign} {factor}{names[j]}")
            out.append(" ".join(terms))
        return tuple(out)

    def predict(self, q: ArrayLike) -> Array:
        """Efforts (..., n) at poses ``q`` (..., n) from the base parameters."""
        qa = check_q(self.model, q)
        g0 = base_gravity(self.gravity, self.base_orientation)
        n_links = len(self.model.link_names)
        y = link_columns(self.model, qa, g0, np.arange(n_links, dtype=np.int64))
        y = y.reshape(y.shape[:-2] + (4 * n_links,))
        result: Array = y[..., self.columns] @ self.base_parameters
        return result

    def to_model(self) -> Model:
        """A :class:`Model` whose efforts equal :meth:`predict`: the prior centroids moved
        the least (in the 2-norm of ``theta``) to match the base parameters.

        Components no effort depends on keep their prior values. Nothing forces the
        corrected masses to stay non-negative when the prior is far off.
        """
        theta = self.model.centroid_parameters()
        gap = self.base_parameters - self.base_matrix @ theta
        theta = theta + np.linalg.pinv(self.base_matrix) @ gap
        return replace(self.model, link_centroid=theta.reshape(-1, 4))


def identify_robot(
    robot: Model,
    q: ArrayLike,
    tau: ArrayLike,
    *,
    gravity: ArrayLike = DEFAULT_GRAVITY,
    base_orientation: ArrayLike = DEFAULT_BASE_ORIENTATION,
    weights: ArrayLike | None = None,
) -> RobotIdentification:
    """Identify the base parameters of all link centroids from measured joint efforts.

    Only some combinations of the ``4 L`` centroid components change the efforts (masses
    of links fixed to the base do not, a moment along a vertical first axis does not, a
    link's mass and its parent's moment along the link's offset act together). The
    structure comes from the robot's kinematics: pivoted QR of the regressor
    (:meth:`Model.gravity_regressor`) over generic poses picks independent columns
    ``Y_1`` and writes the rest as ``Y_2 = Y_1 K``; then ``tau = Y_1(q) beta`` with
    ``beta = theta_1 + K theta_2`` is fitted to the data by (weighted) least squares. The
    robot's own centroids are not used by the fit.

    Parameters
    ----------
    robot : Model
        Kinematics (and prior centroids, for :meth:`RobotIdentification.to_model`).
    q, tau : array (K, n)
        Poses and measured efforts.
    gravity, base_orientation
        As in :meth:`Model.gravity_torques`; they decide which combinations are
        identifiable, so predictions hold for these only.
    weights : array broadcastable to (K, n), optional
        Relative weights (inverse variances).

    Raises
    ------
    IdentificationError
        When the poses do not determine every base parameter (condition number above
        :data:`MAX_CONDITION`, or fewer measurements than base parameters); the message
        names the worst-determined combination.
    """
    refuse_ball_joints(robot, "identify_robot")
    require_tree(robot, "identify_robot")
    qa, ta = _check_samples(robot, q, tau)
    w = _check_weights(weights, ta.shape)
    g0 = checked_base_gravity(model_gravity(robot, gravity), base_orientation)
    structure = _structure(robot, g0)
    n_links = len(robot.link_names)
    y = link_columns(robot, qa, g0, np.arange(n_links, dtype=np.int64))
    a = y.reshape(qa.shape[0] * robot.n, 4 * n_links)[:, structure.columns]
    rank = len(structure.columns)
    if rank == 0:
        raise IdentificationError(
            "no joint effort depends on any link centroid (every joint axis is along gravity "
            "or the robot has no movable joint)",
            undetermined=("all",),
        )
    if a.shape[0] <= rank:
        raise IdentificationError(
            f"{qa.shape[0]} poses give {a.shape[0]} efforts, but the robot has {rank} base "
            f"parameters: use at least {rank // robot.n + 1} poses",
            undetermined=("all",),
        )
    fit = _fit(a, ta.reshape(-1), w, structure.scale)
    result = RobotIdentification(
        model=robot,
        gravity=check_gravity(model_gravity(robot, gravity)),
        base_orientation=check_base_orientation(base_orientation),
        columns=structure.columns,
        base_matrix=structure.base_matrix,
        base_parameters=fit.x,
        covariance=fit.covariance,
        residual_rms=float(np.sqrt(np.mean(fit.residual**2))),
        condition_number=fit.condition_number,
    )
    if len(fit.null):
        expressions = result.base_expressions
        worst = [expressions[int(np.argmax(np.abs(v / structure.scale)))] for v in fit.null]
        raise IdentificationError(
            f"these poses do not determine {len(fit.null)} of the {rank} base parameters "
            f"(condition number {fit.condition_number:.3g} > {MAX_CONDITION:g}), among them "
            f"{'; '.join(repr(e) for e in worst)}: add varied poses, e.g. from "
            "dqgravity.suggest_poses",
            undetermined=tuple(worst),
        )
    _require_dof(fit, f"base parameters ({rank})")
    return result
