"""Identification: centroids from measured joint efforts and from force-torque sensors.

The paper leaves "calculation of centroid from joint forces and torques" to future work.
With the centroid ``C = m + eps m c`` (eq. 15) it is linear least squares: the efforts of
eq. 28-29 are linear in each link's compact centroid ``(m, m cx, m cy, m cz)``
(:meth:`Model.gravity_regressor`), and a force-torque sensor measures ``m g_s`` and
``dual(C) x g_s``, linear in the same four numbers.

* :func:`identify_payload`: the centroid of a payload on one link from efforts at
  several poses (4 unknowns).
* :func:`identify_robot`: every identifiable (base) combination of all link centroids.
* :func:`suggest_poses`: poses that make either problem well conditioned.
* :func:`tool_wrench` and :func:`identify_tool`: a tool on a force-torque sensor, with the
  sensor's force and torque bias.

Conditioning. Columns are compared in consistent units: a mass column of the joint
regressor is a torque per kilogram [N m/kg], a moment column a torque per kilogram metre
[N/kg], so a payload's mass column is divided by a length of the robot, the whole robot's
columns are scaled to unit norm over generic poses, and a sensor's columns are divided by
|g|, before the singular values are taken. When the largest singular value exceeds the
smallest by more than :data:`MAX_CONDITION`, or the smallest is zero, the data do not
determine some combination of the unknowns: instead of returning noise, the functions
raise :class:`IdentificationError` saying which quantity is undetermined and why.

Uncertainty. Weights are relative (inverse variances up to a common factor): the noise
level is estimated from the weighted residual, and covariances are
``s^2 (A^T W A)^{-1}`` with ``s^2 = r^T W r / (rows - unknowns)``. The covariance of the
centre of mass ``c = h / m`` is propagated to first order.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._errors import DQGravityError, InputError
from ..algebra.centroid import Centroid
from ..algebra.dual_quaternion import dqtranslation
from ..algebra.quaternion import qrotate_inverse, qto_matrix
from ..analysis.limits import search_limits
from ..model.defaults import DEFAULT_BASE_ORIENTATION, DEFAULT_GRAVITY
from ..model.validate import UNIT_TOLERANCE, check_base_orientation, check_gravity, check_q
from ..reference.gravity import base_gravity, checked_base_gravity, joint_transforms
from ..reference.kinematics import base_from_joint, base_from_link
from ..reference.regressor import carried_links, link_columns

if TYPE_CHECKING:
    from ..model.model import Model

__all__ = [
    "MAX_CONDITION",
    "IdentificationError",
    "PayloadEstimate",
    "RobotIdentification",
    "ToolEstimate",
    "identify_payload",
    "identify_robot",
    "identify_tool",
    "suggest_poses",
    "tool_wrench",
]

Array = NDArray[np.float64]
IntArray = NDArray[np.int64]

#: Largest accepted condition number (ratio of the extreme singular values) of the
#: unit-consistent, weighted regressor. Above it the worst-determined combination is known a
#: million times less well than the best one, so efforts measured to 4 or 5 digits do not
#: determine it. Random UR5 poses give about 1.5 (payload) to 4 (whole robot); poses that
#: miss a direction entirely give 1e15 or more.
MAX_CONDITION = 1.0e6

# Relative size below which a regressor column or row counts as exactly zero (round-off).
_ZERO = 1e-10
# Relative pivot size below which a column of the structural regressor is dependent.
_RANK_TOL = 1e-8
# Poses and seed of the structural rank test of identify_robot: generic random poses make
# every exact linear dependence of the columns appear, and a fixed seed keeps the base
# parameters (their choice and order) the same from call to call.
_STRUCTURE_SEED = 20260421


class IdentificationError(DQGravityError):
    """The data do not determine a quantity; the message says which one and why.

    ``undetermined`` names the quantities (``"mass"``, ``"com"``, ``"force bias"``, a base
    parameter expression, ...).
    """

    def __init__(self, message: str, *, undetermined: tuple[str, ...] = ()) -> None:
        super().__init__(message)
        self.undetermined = undetermined


# -- least squares ---------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class _Fit:
    x: Array  # (p,) estimate
    covariance: Array  # (p, p)
    residual: Array  # (rows,) unweighted y - a x
    condition_number: float
    null: Array  # (k, p) directions in x-space that the data do not determine
    dof: int  # measurements (of non-zero weight) minus determined unknowns


def _fit(a: Array, y: Array, w: Array | None, scale: Array) -> _Fit:
    """Weighted least squares ``min sum w (y - a x)^2`` with columns scaled by ``scale``.

    The scaled problem ``(a diag(scale)) z = y``, ``x = scale z`` is solved by SVD; singular
    values below ``s_max / MAX_CONDITION`` are reported in ``null`` instead of inverted.
    """
    sw = np.ones(len(y)) if w is None else np.sqrt(w)
    a_s = a * scale * sw[:, None]
    y_s = y * sw
    if a_s.shape[0] < a_s.shape[1]:  # fewer rows than unknowns: pad, so s has p values
        pad = a_s.shape[1] - a_s.shape[0]
        a_s = np.vstack([a_s, np.zeros((pad, a_s.shape[1]))])
        y_s = np.concatenate([y_s, np.zeros(pad)])
    u, s, vt = np.linalg.svd(a_s, full_matrices=False)
    s_max = float(s[0]) if s.size else 0.0
    keep = s > s_max / MAX_CONDITION if s_max > 0 else np.zeros(s.shape, dtype=bool)
    cond = s_max / float(s[-1]) if s.size and s[-1] > 0 else math.inf
    inv = np.where(keep, 1.0 / np.where(keep, s, 1.0), 0.0)
    z = vt.T @ (inv * (u.T @ y_s))
    x = scale * z
    residual = y - a @ x
    dof = int(np.count_nonzero(sw > 0)) - int(np.count_nonzero(keep))
    weighted = residual * sw
    s2 = float(weighted @ weighted) / dof if dof > 0 else math.nan
    cov_z = (vt.T * inv**2) @ vt * s2
    cov = cov_z * scale[:, None] * scale[None, :]
    null = vt[~keep] * scale
    null = null / np.linalg.norm(null, axis=1, keepdims=True)
    return _Fit(x, cov, residual, cond, null, dof)


def _require_dof(fit: _Fit, unknowns: str) -> None:
    """Refuse a fit with no measurement left over to estimate the noise (and covariance)."""
    if fit.dof <= 0:
        raise IdentificationError(
            f"as many {unknowns} as independent measurements: the data fit exactly and leave "
            "nothing to estimate the noise and the uncertainty; add measurements",
            undetermined=("uncertainty",),
        )


def _com_covariance(mass: float, moment: Array, cov: Array) -> Array:
    """First-order covariance (3, 3) of ``c = h / m`` from that of ``(m, h)`` (4, 4)."""
    jac = np.hstack([-(moment / mass**2)[:, None], np.eye(3) / mass])
    out: Array = jac @ cov @ jac.T
    return out


# -- input checks ------------------------------------------------------------------------
def _check_samples(robot: Model, q: ArrayLike, tau: ArrayLike) -> tuple[Array, Array]:
    qa = check_q(robot, q)
    if qa.ndim != 2:
        raise InputError(f"q must have shape (K, {robot.n}) (one pose a row), got {qa.shape}")
    try:
        ta = np.asarray(tau, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"tau must be an array of numbers, got {tau!r}") from None
    if ta.shape != qa.shape:
        raise InputError(f"tau has shape {ta.shape}, expected {qa.shape} like q")
    if not np.all(np.isfinite(ta)):
        k, i = np.argwhere(~np.isfinite(ta))[0]
        raise InputError(
            f"tau[{k}, {i}] (joint {robot.joint_names[i]!r}) is {float(ta[k, i])!r}; "
            "all values must be finite"
        )
    return qa, ta


def _check_weights(weights: ArrayLike | None, shape: tuple[int, ...]) -> Array | None:
    if weights is None:
        return None
    try:
        w = np.broadcast_to(np.asarray(weights, dtype=float), shape)
    except (TypeError, ValueError):
        raise InputError(
            f"weights must be numbers broadcastable to {shape}, got shape {np.shape(weights)}"
        ) from None
    if not np.all(np.isfinite(w)) or np.any(w < 0):
        raise InputError("weights must be finite and >= 0")
    return np.array(w.reshape(-1))


def _names(names: list[str]) -> str:
    return ", ".join(repr(s) for s in names)


def _vector_text(v: Array) -> str:
    return "(" + ", ".join(f"{x:+.3f}" for x in v) + ")"


# -- payloads ----------------------------------------------------------------------------
class _Uncertainty:
    """Standard errors from ``covariance`` (mass first) and ``com_covariance``."""

    covariance: Array
    com_covariance: Array

    @property
    def std_errors(self) -> Array:
        """Standard errors, in the order of ``covariance``: ``(m, m cx, m cy, m cz, ...)``."""
        return np.sqrt(np.diag(self.covariance))

    @property
    def mass_std(self) -> float:
        """Standard error of the mass [kg]."""
        return float(np.sqrt(self.covariance[0, 0]))

    @property
    def com_std(self) -> Array:
        """Standard errors (3,) of the centre of mass [m]."""
        return np.sqrt(np.diag(self.com_covariance))


@dataclass(frozen=True, eq=False)
class PayloadEstimate(_Uncertainty):
    """A payload's centroid identified from joint efforts (:func:`identify_payload`).

    Attributes
    ----------
    link : str
        The link carrying the payload; ``com`` is in its frame.
    centroid : Centroid
        The estimate: ``centroid.mass`` [kg], ``centroid.com`` [m].
    covariance : array (4, 4)
        Covariance of the compact centroid ``(m, m cx, m cy, m cz)``.
    com_covariance : array (3, 3)
        Covariance of the centre of mass [m^2], propagated to first order.
    residual_rms : float
        Root mean square of the efforts not explained by the fit [N m or N].
    condition_number : float
        Of the weighted regressor, its mass column divided by a length of the robot (the
        root mean square distance from the link to the joints carrying it, at q = 0).
    n_samples : int
        Number of poses.
    """

    link: str
    centroid: Centroid
    covariance: Array
    com_covariance: Array
    residual_rms: float
    condition_number: float
    n_samples: int

    def __str__(self) -> str:
        c, s = self.centroid.com, self.com_std
        com = ", ".join(f"{c[k]:.4f} ± {s[k]:.4f}" for k in range(3))
        return (
            f"payload on {self.link!r}: mass {self.centroid.mass:.4f} ± {self.mass_std:.4f} kg, "
            f"com ({com}) m"
        )


def _payload_length(robot: Model, index: int, carriers: IntArray) -> float:
    """A length [m] that puts the mass column in the units of the moment columns.

    The root mean square distance, at ``q = 0``, from the link's origin to the origins of
    the joints that carry it; 1 m when that is zero.
    """
    b = joint_transforms(robot, np.zeros(robot.n))
    x_joint = base_from_joint(robot, b)
    x_link = base_from_link(robot, b)[index]
    d = dqtranslation(x_link)[None, :] - dqtranslation(x_joint[carriers])
    length = float(np.sqrt(np.mean(np.sum(d**2, axis=-1)))) if len(carriers) else 0.0
    return length if length > 1e-9 else 1.0


def _payload_scale(robot: Model, index: int) -> Array:
    carriers = np.flatnonzero(carried_links(robot, np.array([index], dtype=np.int64))[:, 0])
    return np.array([1.0 / _payload_length(robot, index, carriers), 1.0, 1.0, 1.0])


def _payload_failure(
    robot: Model, index: int, q: Array, g0: Array, cols: Array, fit: _Fit
) -> IdentificationError:
    """Explain which part of the payload centroid the poses leave undetermined, and why."""
    link = robot.link_names[index]
    carriers = np.flatnonzero(carried_links(robot, np.array([index], dtype=np.int64))[:, 0])
    if len(carriers) == 0:
        return IdentificationError(
            f"link {link!r} is fixed to the base: no joint carries it, so no joint effort "
            "depends on its payload (mass and centre of mass are not determined)",
            undetermined=("mass", "com"),
        )
    length = _payload_length(robot, index, carriers)
    row_size = np.abs(cols).max(axis=(0, 2))  # per joint, over poses and components
    tiny = _ZERO * float(np.linalg.norm(g0)) * max(1.0, length)
    idle = [robot.joint_names[i] for i in carriers if row_size[i] <= tiny]
    why_idle = ""
    if idle:
        why_idle = (
            f"; gravity exerts no effort on {_names(idle)} in any of these poses (a revolute "
            "axis along gravity, or a prismatic axis across it)"
        )
    if len(idle) == len(carriers):
        return IdentificationError(
            f"no joint effort depends on a payload on link {link!r} in these poses: mass and "
            f"centre of mass are not determined{why_idle}",
            undetermined=("mass", "com"),
        )
    if float(np.abs(cols[..., 0]).max()) <= tiny:
        return IdentificationError(
            f"the payload mass on link {link!r} is not determined: a point mass at the "
            "link's origin exerts no effort in these poses (the origin lies on the axis of "
            f"every joint that gravity acts on){why_idle}; only the moment m c is seen",
            undetermined=("mass", "com"),
        )
    generic = _random_poses(np.random.default_rng(_STRUCTURE_SEED), _generic_ranges(robot), 24)
    generic_cols = link_columns(robot, generic, g0, np.array([index], dtype=np.int64))
    generic_fit = _fit(
        generic_cols[:, :, 0, :].reshape(-1, 4),
        np.zeros(generic.shape[0] * robot.n),
        None,
        _payload_scale(robot, index),
    )
    if len(generic_fit.null) >= len(fit.null):
        hint = (
            "; no choice of poses can determine it: the joints that carry the link cannot "
            "move it so that it changes their efforts (e.g. a mass on the axis of the only "
            "joint that carries it)"
        )
    else:
        hint = "; add poses that vary more, e.g. from dqgravity.suggest_poses"
    cond = f" (condition number {fit.condition_number:.3g} > {MAX_CONDITION:g})"
    # the null directions in consistent units (m times the length, m c)
    consistent = fit.null * np.array([length, 1.0, 1.0, 1.0])
    consistent /= np.linalg.norm(consistent, axis=1, keepdims=True)
    if np.any(np.abs(consistent[:, 0]) > 1e-3):
        return IdentificationError(
            f"the payload mass on link {link!r} is not determined by these poses{cond}: "
            f"mass and centre of mass trade off without changing the efforts{why_idle}{hint}",
            undetermined=("mass", "com"),
        )
    directions = fit.null[:, 1:] / np.linalg.norm(fit.null[:, 1:], axis=1, keepdims=True)
    r_link = qto_matrix(base_from_link(robot, joint_transforms(robot, q))[:, index, :4])
    along = r_link @ directions.T  # (K, 3, k): each direction in O_0 at every pose
    vertical = np.linalg.norm(np.cross(along, g0[None, :, None], axis=1), axis=1)
    if np.all(vertical <= 1e-6 * float(np.linalg.norm(g0))):
        why = (
            "; in every pose that direction points along gravity: the poses do not tilt the "
            "link relative to gravity (moving a mass along gravity changes no effort)"
        )
    else:
        why = why_idle
    dirs = " and ".join(_vector_text(d) for d in directions)
    return IdentificationError(
        f"the payload's centre of mass on link {link!r} is not determined along {dirs} "
        f"(in the link frame) by these poses{cond}{why}{hint}",
        undetermined=("com",),
    )


def identify_payload(
    robot: Model,
    q: ArrayLike,
    tau: ArrayLike,
    *,
    link: str,
    gravity: ArrayLike = DEFAULT_GRAVITY,
    base_orientation: ArrayLike = DEFAULT_BASE_ORIENTATION,
    weights: ArrayLike | None = None,
) -> PayloadEstimate:
    """Identify the centroid of a payload on ``link`` from measured joint efforts.

    The efforts of robot plus payload are ``tau = robot.gravity_torques(q) + Y_link(q) P``
    where ``Y_link`` are the four regressor columns of ``link``
    (:meth:`Model.gravity_regressor`) and ``P = (m, m cx, m cy, m cz)`` is the payload in
    that link's frame; ``P`` is the (weighted) least-squares solution over all poses.

    Parameters
    ----------
    robot : Model
        The robot without the payload; its own efforts are subtracted.
    q, tau : array (K, n)
        Poses [rad or m] and the efforts measured there [N m or N], joints in the order of
        ``robot.joint_names``.
    link : str
        The link carrying the payload; the centre of mass is returned in its frame.
    gravity, base_orientation
        As in :meth:`Model.gravity_torques`.
    weights : array broadcastable to (K, n), optional
        Relative weights (inverse variances), e.g. ``1 / sigma_i^2`` per joint; zero drops
        a measurement.

    Returns
    -------
    PayloadEstimate
        ``.centroid``, ``.covariance``, ``.com_covariance``, ``.mass_std``, ``.com_std``,
        ``.residual_rms``, ``.condition_number``.

    Raises
    ------
    IdentificationError
        When the poses do not determine the mass or the centre of mass (condition number
        above :data:`MAX_CONDITION`); the message names the quantity and the reason (a
        link fixed to the base, joints that only rotate about gravity, poses that never
        tilt the link, ...), or when the estimated mass is not positive.
    InputError
        For bad shapes, non-finite values or an unknown link.
    """
    qa, ta = _check_samples(robot, q, tau)
    w = _check_weights(weights, ta.shape)
    g0 = checked_base_gravity(gravity, base_orientation)
    index = robot.link_index(link)
    cols = link_columns(robot, qa, g0, np.array([index], dtype=np.int64))[:, :, 0, :]
    excess = ta - robot.gravity_torques(qa, gravity=gravity, base_orientation=base_orientation)
    fit = _fit(cols.reshape(-1, 4), excess.reshape(-1), w, _payload_scale(robot, index))
    if len(fit.null):
        raise _payload_failure(robot, index, qa, g0, cols, fit)
    _require_dof(fit, "unknowns (4)")
    mass = float(fit.x[0])
    if not mass > 0.0:
        raise IdentificationError(
            f"the payload mass on link {link!r} is estimated as {mass:.4g} kg "
            f"(± {math.sqrt(fit.covariance[0, 0]):.2g} kg), not positive: the efforts are not "
            "those of the robot plus a payload (wrong model, link, gravity or sign?)",
            undetermined=("mass", "com"),
        )
    moment = fit.x[1:]
    n_rows = fit.residual.size
    return PayloadEstimate(
        link=link,
        centroid=Centroid(mass, moment / mass),
        covariance=fit.covariance,
        com_covariance=_com_covariance(mass, moment, fit.covariance),
        residual_rms=float(np.sqrt(fit.residual @ fit.residual / n_rows)),
        condition_number=fit.condition_number,
        n_samples=qa.shape[0],
    )


# -- the whole robot ---------------------------------------------------------------------
def _pivoted_qr(a: Array, tol: float) -> tuple[IntArray, Array]:
    """Column-pivoted Householder QR (Businger-Golub): ``(perm, r)``, ``a[:, perm] = Q r``.

    Pivoting stops at the first remaining column norm below ``tol`` times the first pivot;
    ``len(r)`` is then the numerical rank. NumPy's QR has no pivoting, and the matrices here
    are small (one column per centroid component).
    """
    a = np.array(a, dtype=float)
    m, p = a.shape
    perm = np.arange(p)
    first = 0.0
    rank = 0
    for k in range(min(m, p)):
        norms = np.sum(a[k:, k:] ** 2, axis=0)
        j = k + int(np.argmax(norms))
        size = math.sqrt(float(norms[j - k]))
        if k == 0:
            first = size
        if size <= tol * first or size == 0.0:
            break
        a[:, [k, j]] = a[:, [j, k]]
        perm[[k, j]] = perm[[j, k]]
        v = a[k:, k].copy()
        v[0] += math.copysign(size, v[0]) if v[0] != 0 else size
        v /= np.linalg.norm(v)
        a[k:, k:] -= 2.0 * np.outer(v, v @ a[k:, k:])
        rank = k + 1
    return perm, np.triu(a[:rank, :])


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
    norms = np.linalg.norm(y, axis=0)
    live = norms > _ZERO * max(float(norms.max()), 1e-300)
    scale = np.where(live, 1.0 / np.where(live, norms, 1.0), 0.0)
    perm, r = _pivoted_qr(y * scale, _RANK_TOL)
    rank = len(r)
    independent, dependent = perm[:rank], perm[rank:]
    k_scaled = np.linalg.solve(r[:, :rank], r[:, rank:])  # Y_s2 = Y_s1 K_s
    # back to unscaled columns: Y_2 = Y_1 diag(s_1) K_s diag(1 / s_2); dead columns stay 0
    s2 = scale[dependent]
    inv_s2 = np.where(s2 > 0, 1.0 / np.where(s2 > 0, s2, 1.0), 0.0)
    kmat = scale[independent][:, None] * k_scaled * inv_s2[None, :]
    base = np.zeros((rank, p))
    base[np.arange(rank), independent] = 1.0
    base[:, dependent] = kmat
    return _Structure(independent.astype(np.int64), base, scale[independent])


def _parameter_names(robot: Model) -> tuple[str, ...]:
    return tuple(f"{name}.{part}" for name in robot.link_names for part in ("m", "mx", "my", "mz"))


@dataclass(frozen=True, eq=False)
class RobotIdentification:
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
    def std_errors(self) -> Array:
        """Standard errors (r,) of the base parameters."""
        return np.sqrt(np.diag(self.covariance))

    @property
    def parameter_names(self) -> tuple[str, ...]:
        """Names (4 L,) of ``centroid_parameters()``: ``"link.m"``, ``"link.mx"``, ..."""
        return _parameter_names(self.model)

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
    qa, ta = _check_samples(robot, q, tau)
    w = _check_weights(weights, ta.shape)
    g0 = checked_base_gravity(gravity, base_orientation)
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
        gravity=check_gravity(gravity),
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


# -- experiment design -------------------------------------------------------------------
def _condition(stacks: Array) -> Array:
    """Condition numbers (...) of stacked regressors (..., rows, p); inf when singular."""
    s = np.linalg.svd(stacks, compute_uv=False)
    with np.errstate(divide="ignore"):
        return np.where(s[..., -1] > s[..., 0] * 1e-15, s[..., 0] / s[..., -1], np.inf)


def suggest_poses(
    robot: Model,
    k: int,
    *,
    link: str | None = None,
    joint_limits: ArrayLike | None = None,
    seed: int | None = None,
    gravity: ArrayLike = DEFAULT_GRAVITY,
    base_orientation: ArrayLike = DEFAULT_BASE_ORIENTATION,
    candidates: int | None = None,
) -> Array:
    """``k`` poses (k, n) within joint limits that make identification well conditioned.

    With ``link``, for :func:`identify_payload` on that link (4 unknowns); without, for
    :func:`identify_robot` (the base parameters). The poses are picked greedily from
    random candidates for D-optimality (each new pose maximises ``log det`` of the
    information matrix ``sum Y^T Y`` of the scaled regressor), then improved by local
    random moves that lower the condition number that :func:`identify_payload` or
    :func:`identify_robot` reports.

    Parameters
    ----------
    robot : Model
    k : int
        Number of poses (>= 1; a payload needs at least 2, as one pose never tilts it).
    link : str, optional
        The payload link; ``None`` for the whole robot.
    joint_limits : array (n, 2) or mapping, optional
        ``(lower, upper)`` per joint, or ``{joint: (lower, upper)}`` for some; default the
        model's limits, with the policy of
        :func:`dqgravity.analysis.limits.search_limits` (one turn for an unlimited
        revolute joint; an unlimited prismatic joint needs a range here).
    seed : int, optional
        For a reproducible choice.
    gravity, base_orientation
        As in :meth:`Model.gravity_torques`.
    candidates : int, optional
        Random candidate poses (default ``max(200, 20 k)``).
    """
    if not isinstance(k, (int, np.integer)) or isinstance(k, bool) or k < 1:
        raise InputError(f"k must be a positive integer number of poses, got {k!r}")
    k = int(k)
    limits = np.stack(search_limits(robot, joint_limits), axis=-1)
    g0 = checked_base_gravity(gravity, base_orientation)
    rng = np.random.default_rng(seed)
    if link is not None:
        index = np.array([robot.link_index(link)], dtype=np.int64)
        scale = _payload_scale(robot, int(index[0]))

        def blocks(qs: Array) -> Array:
            out: Array = link_columns(robot, qs, g0, index)[..., 0, :] * scale
            return out

    else:
        structure = _structure(robot, g0)
        every = np.arange(len(robot.link_names), dtype=np.int64)
        if len(structure.columns) == 0:
            raise IdentificationError("no joint effort depends on any link centroid")

        def blocks(qs: Array) -> Array:
            y = link_columns(robot, qs, g0, every)
            y = y.reshape(y.shape[:-2] + (-1,))
            out: Array = y[..., structure.columns] * structure.scale
            return out

    n_cand = max(200, 20 * k) if candidates is None else int(candidates)
    if n_cand < 1:
        raise InputError(f"candidates must be a positive number of poses, got {candidates!r}")
    pool = _random_poses(rng, limits, n_cand)
    pool_blocks = blocks(pool)  # (M, n, p)
    p = pool_blocks.shape[-1]
    # scaled blocks are accelerations [m/s^2]; round-off leaves ~1e-16 g where none acts
    if float(np.abs(pool_blocks).max(initial=0.0)) <= _ZERO * float(np.linalg.norm(g0)):
        raise IdentificationError(
            f"no joint effort depends on a payload on link {link!r} in any pose (the link is "
            "fixed to the base, or carried only by joints that turn about gravity): no poses "
            "can identify it",
            undetermined=("mass", "com"),
        )
    info = np.eye(p) * 1e-9 * float(np.mean(np.sum(pool_blocks**2, axis=(1, 2))))
    chosen: list[int] = []
    available = np.ones(n_cand, dtype=bool)
    for _ in range(min(k, n_cand)):
        # log det(F + B^T B) - log det F = log det(I + B F^-1 B^T), an n x n determinant
        f_inv = np.linalg.inv(info)
        gain = np.linalg.slogdet(
            np.eye(robot.n) + pool_blocks @ f_inv @ np.swapaxes(pool_blocks, -1, -2)
        )[1]
        gain[~available] = -np.inf
        best = int(np.argmax(gain))
        chosen.append(best)
        available[best] = False
        info = info + pool_blocks[best].T @ pool_blocks[best]
    poses = pool[chosen]
    while len(poses) < k:  # more poses asked for than candidates
        poses = np.vstack([poses, _random_poses(rng, limits, 1)])

    # Local improvement: move one pose at a time, keep a move that lowers the condition.
    current = blocks(poses)
    best_cond = float(_condition(current.reshape(1, -1, p))[0])
    span = limits[:, 1] - limits[:, 0]
    trials = 8
    for step in (0.2, 0.1, 0.05):
        for j in range(k):
            moved = poses[j] + rng.normal(0.0, step, (trials, robot.n)) * span
            moved = np.clip(moved, limits[:, 0], limits[:, 1])
            trial = np.repeat(current[None], trials, axis=0)
            trial[:, j] = blocks(moved)
            conds = _condition(trial.reshape(trials, -1, p))
            t = int(np.argmin(conds))
            if conds[t] < best_cond:
                best_cond = float(conds[t])
                poses[j] = moved[t]
                current = trial[t]
    return poses


# -- force-torque sensors ----------------------------------------------------------------
def _check_orientations(sensor_orientation: ArrayLike) -> Array:
    try:
        r = np.asarray(sensor_orientation, dtype=float)
    except (TypeError, ValueError):
        raise InputError(
            f"sensor_orientation must be quaternions (w, x, y, z), got {sensor_orientation!r}"
        ) from None
    if r.ndim == 0 or r.shape[-1] != 4:
        raise InputError(f"sensor_orientation must have shape (..., 4), got {r.shape}")
    if not np.all(np.isfinite(r)):
        raise InputError("sensor_orientation must be finite")
    norm = np.linalg.norm(r, axis=-1)
    bad = np.abs(norm - 1.0) > UNIT_TOLERANCE
    if np.any(bad):
        at = tuple(int(i) for i in np.argwhere(bad)[0])
        raise InputError(
            f"sensor_orientation{list(at) if at else ''} = {r[at].tolist()} is not a unit "
            f"quaternion: its norm is {float(norm[at])!r}, and it must be within "
            f"{UNIT_TOLERANCE:g} of 1"
        )
    out: Array = r / norm[..., None]
    return out


def tool_wrench(
    centroid: Centroid | ArrayLike,
    sensor_orientation: ArrayLike,
    gravity: ArrayLike = DEFAULT_GRAVITY,
) -> Array:
    """The gravity wrench of a tool in the frame of the sensor it hangs on, shape (..., 6).

    ``(force, torque) = (m g_s, dual(C) x g_s)`` with ``g_s = r^* g r`` gravity in the
    sensor frame (eq. 34's rotation), ``r`` the sensor's orientation: the force and the
    torque about the sensor origin that the tool's weight exerts on the sensor.

    Parameters
    ----------
    centroid : Centroid or array (..., 4)
        The tool: a :class:`Centroid` or compact ``(m, m cx, m cy, m cz)``, com in the
        sensor frame.
    sensor_orientation : array (..., 4)
        Unit quaternion ``(w, x, y, z)`` of the sensor frame in the world frame.
    gravity : array (3,)
        In the world frame [m/s^2].

    Returns
    -------
    array (..., 6)
        Force [N] then torque [N m], in the sensor frame; batch shapes broadcast.
    """
    if isinstance(centroid, Centroid):
        c = centroid.as_compact()
    else:
        try:
            c = np.asarray(centroid, dtype=float)
        except (TypeError, ValueError):
            raise InputError(
                f"centroid must be a Centroid or (m, m cx, m cy, m cz), got {centroid!r}"
            ) from None
        if c.ndim == 0 or c.shape[-1] != 4 or not np.all(np.isfinite(c)):
            raise InputError(
                f"centroid must be a Centroid or finite (..., 4) (m, m cx, m cy, m cz), "
                f"got shape {c.shape}"
            )
    g_s = qrotate_inverse(_check_orientations(sensor_orientation), check_gravity(gravity))
    force = c[..., :1] * g_s
    torque = np.cross(c[..., 1:], g_s)
    force, torque = np.broadcast_arrays(force, torque)
    return np.concatenate([force, torque], axis=-1)


@dataclass(frozen=True, eq=False)
class ToolEstimate(_Uncertainty):
    """A tool's centroid and a force-torque sensor's bias (:func:`identify_tool`).

    The measured wrench is ``tool_wrench(centroid, r, gravity) + (force_bias, torque_bias)``.

    Attributes
    ----------
    centroid : Centroid
        Mass [kg] and centre of mass [m] in the sensor frame.
    force_bias, torque_bias : array (3,)
        The sensor's offsets [N], [N m].
    covariance : array (10, 10)
        Of ``(m, m cx, m cy, m cz, force_bias, torque_bias)``; force and torque are fitted
        separately (each with its own noise level), so the blocks between them are zero.
    com_covariance : array (3, 3)
        Of the centre of mass [m^2].
    force_residual_rms, torque_residual_rms : float
        Unexplained force [N] and torque [N m].
    condition_number : float
        The larger of the two fits' (columns of the unknowns divided by |g|).
    n_samples : int
    """

    centroid: Centroid
    force_bias: Array
    torque_bias: Array
    covariance: Array
    com_covariance: Array
    force_residual_rms: float
    torque_residual_rms: float
    condition_number: float
    n_samples: int


def _skew(v: Array) -> Array:
    """``[v]x`` (..., 3, 3) with ``[v]x h = v x h``."""
    z = np.zeros(v.shape[:-1])
    x, y, w = v[..., 0], v[..., 1], v[..., 2]
    return np.stack(
        [np.stack([z, -w, y], -1), np.stack([w, z, -x], -1), np.stack([-y, x, z], -1)], -2
    )


def identify_tool(
    wrenches: ArrayLike,
    sensor_orientations: ArrayLike,
    *,
    gravity: ArrayLike = DEFAULT_GRAVITY,
    weights: ArrayLike | None = None,
) -> ToolEstimate:
    """Identify a tool's centroid and the sensor's bias from wrenches at several orientations.

    Linear least squares on ``f = m g_s + b_f`` (4 unknowns) and
    ``t = h x g_s + b_t = -[g_s]x h + b_t`` (6 unknowns, ``h = m c``), with ``g_s`` gravity
    in the sensor frame (see :func:`tool_wrench`); ``c = h / m``. Force and torque are
    fitted separately, each with its own noise level. Separating the mass from the force
    bias needs two different directions of gravity in the sensor frame; separating the
    centre of mass from the torque bias needs three (only differences ``g_k - g_1`` see
    ``h``, and ``[d]x h`` misses the component of ``h`` along ``d``). Rotating the sensor
    about the vertical does not change ``g_s``: tilt it.

    Parameters
    ----------
    wrenches : array (K, 6)
        Measured ``(force [N], torque [N m])`` in the sensor frame.
    sensor_orientations : array (K, 4)
        Unit quaternions ``(w, x, y, z)`` of the sensor frame in the world frame.
    gravity : array (3,)
        In the world frame.
    weights : array broadcastable to (K, 6), optional
        Relative weights per component (inverse variances).

    Raises
    ------
    IdentificationError
        When the orientations do not separate the mass from the force bias, or the centre
        of mass (along some direction) from the torque bias; the message says which.
    """
    try:
        wr = np.asarray(wrenches, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"wrenches must be numbers, got {wrenches!r}") from None
    if wr.ndim != 2 or wr.shape[1] != 6:
        raise InputError(f"wrenches must have shape (K, 6) (force, torque), got {wr.shape}")
    if not np.all(np.isfinite(wr)):
        raise InputError("wrenches must be finite")
    r = _check_orientations(sensor_orientations)
    if r.shape != (wr.shape[0], 4):
        raise InputError(
            f"sensor_orientations has shape {r.shape}, expected ({wr.shape[0]}, 4), one per wrench"
        )
    g = check_gravity(gravity)
    g_norm = float(np.linalg.norm(g))
    if g_norm == 0.0:
        raise InputError("gravity is zero: a tool's weight cannot be measured")
    w = _check_weights(weights, wr.shape)
    w6 = None if w is None else w.reshape(-1, 6)
    g_s = qrotate_inverse(r, g)  # (K, 3)
    k = wr.shape[0]
    eye = np.broadcast_to(np.eye(3), (k, 3, 3))

    # force: f = m g_s + b_f
    a_f = np.concatenate([g_s[:, :, None], eye], axis=-1).reshape(3 * k, 4)
    fit_f = _fit(
        a_f,
        wr[:, :3].reshape(-1),
        None if w6 is None else w6[:, :3].reshape(-1),
        np.array([1.0 / g_norm, 1.0, 1.0, 1.0]),
    )
    if len(fit_f.null):
        raise IdentificationError(
            "the tool mass and the sensor's force bias are not separable: gravity has the "
            "same direction in the sensor frame in every sample; tilt the sensor",
            undetermined=("mass", "force bias"),
        )
    # torque: t = -[g_s]x h + b_t
    a_t = np.concatenate([-_skew(g_s), eye], axis=-1).reshape(3 * k, 6)
    fit_t = _fit(
        a_t,
        wr[:, 3:].reshape(-1),
        None if w6 is None else w6[:, 3:].reshape(-1),
        np.array([1.0 / g_norm] * 3 + [1.0] * 3),
    )
    if len(fit_t.null):
        dirs = fit_t.null[:, :3]
        dirs = dirs / np.maximum(np.linalg.norm(dirs, axis=1, keepdims=True), 1e-300)
        text = " and ".join(_vector_text(d) for d in dirs)
        raise IdentificationError(
            f"the tool's centre of mass along {text} (sensor frame) and the sensor's torque "
            "bias are not separable: gravity has fewer than three different directions in "
            "the sensor frame over the samples; tilt the sensor to a third direction",
            undetermined=("com", "torque bias"),
        )
    _require_dof(fit_f, "force unknowns (mass and force bias, 4)")
    _require_dof(fit_t, "torque unknowns (moment and torque bias, 6)")
    mass = float(fit_f.x[0])
    if not mass > 0.0:
        raise IdentificationError(
            f"the tool mass is estimated as {mass:.4g} kg, not positive (wrong sign of the "
            "force, or of gravity?)",
            undetermined=("mass",),
        )
    moment = fit_t.x[:3]
    cov = np.zeros((10, 10))
    order_f = [0, 4, 5, 6]  # (m, b_f) in (m, h, b_f, b_t)
    order_t = [1, 2, 3, 7, 8, 9]  # (h, b_t)
    cov[np.ix_(order_f, order_f)] = fit_f.covariance
    cov[np.ix_(order_t, order_t)] = fit_t.covariance
    return ToolEstimate(
        centroid=Centroid(mass, moment / mass),
        force_bias=fit_f.x[1:],
        torque_bias=fit_t.x[3:],
        covariance=cov,
        com_covariance=_com_covariance(mass, moment, cov[:4, :4]),
        force_residual_rms=float(np.sqrt(np.mean(fit_f.residual**2))),
        torque_residual_rms=float(np.sqrt(np.mean(fit_t.residual**2))),
        condition_number=max(fit_f.condition_number, fit_t.condition_number),
        n_samples=k,
    )
