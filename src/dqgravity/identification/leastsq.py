"""Weighted least squares for identification: fits, conditioning, uncertainty, errors.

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
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from .._errors import DQGravityError, InputError
from .._typing import Array, IntArray
from ..algebra.centroid import Centroid
from ..model.validate import as_float_array, check_q

if TYPE_CHECKING:
    from ..model.model import Model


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


def _fit(
    a: Array,
    y: Array,
    w: Array | None,
    scale: Array,
    *,
    rows: int | None = None,
    variance: float | None = None,
) -> _Fit:
    """Weighted least squares ``min sum w (y - a x)^2`` with columns scaled by ``scale``.

    The scaled problem ``(a diag(scale)) z = y``, ``x = scale z`` is solved by SVD; singular
    values below ``s_max / MAX_CONDITION`` are reported in ``null`` instead of inverted.
    ``rows``: the number of measurements (of non-zero weight) when ``a`` and ``y`` are a
    reduced form of them (:mod:`.reduced`: same solution, fewer rows); by default the rows
    of ``a`` of non-zero weight. ``variance``: the noise variance of a row of weight 1 when
    the weights are absolute (inverse variances), instead of its estimate from the residual.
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
    measured = int(np.count_nonzero(sw > 0)) if rows is None else rows
    dof = measured - int(np.count_nonzero(keep))
    weighted = residual * sw
    s2 = float(weighted @ weighted) / dof if dof > 0 else math.nan
    if variance is not None:
        s2 = variance
    cov_z = (vt.T * inv**2) @ vt * s2
    cov = cov_z * scale[:, None] * scale[None, :]
    null = vt[~keep] * scale
    length = np.linalg.norm(null, axis=1, keepdims=True)
    null = null / np.where(length > 0, length, 1.0)  # a direction of dead columns only: 0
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
def _check_samples(
    robot: Model, q: ArrayLike, tau: ArrayLike, name: str = "tau"
) -> tuple[Array, Array]:
    qa = check_q(robot, q)
    if qa.ndim != 2:
        raise InputError(f"q must have shape (K, {robot.n}) (one pose a row), got {qa.shape}")
    ta = _check_like(robot, tau, name, qa.shape)
    if qa.shape[0] == 0:
        raise InputError(f"no poses: q and {name} have no rows; identification needs measurements")
    return qa, ta


def _check_like(robot: Model, values: ArrayLike, name: str, shape: tuple[int, ...]) -> Array:
    """``values`` as a finite float array of ``shape`` (K, n), or InputError naming it."""
    ta = as_float_array(values, name)
    if ta.shape != shape:
        raise InputError(f"{name} has shape {ta.shape}, expected {shape} like q")
    if not np.all(np.isfinite(ta)):
        k, i = np.argwhere(~np.isfinite(ta))[0]
        raise InputError(
            f"{name}[{k}, {i}] (joint {robot.joint_names[i]!r}) is {float(ta[k, i])!r}; "
            "all values must be finite"
        )
    return ta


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


class _StdErrors:
    """``std_errors`` of an estimate with a ``covariance``."""

    covariance: Array

    @property
    def std_errors(self) -> Array:
        """Standard errors of the estimate, in the order of ``covariance``."""
        return np.sqrt(np.diag(self.covariance))


# -- payloads ----------------------------------------------------------------------------
class _Uncertainty(_StdErrors):
    """Standard errors from ``covariance`` ``(m, m cx, m cy, m cz, ...)`` and ``com_covariance``."""

    com_covariance: Array

    @property
    def mass_std(self) -> float:
        """Standard error of the mass [kg]."""
        return float(np.sqrt(self.covariance[0, 0]))

    @property
    def com_std(self) -> Array:
        """Standard errors (3,) of the centre of mass [m]."""
        return np.sqrt(np.diag(self.com_covariance))

    def _mass_and_com(self, centroid: Centroid) -> str:
        """``mass m ± s kg, com (x ± s, y ± s, z ± s) m``, for the one-line ``str``."""
        c, s = centroid.com, self.com_std
        com = ", ".join(f"{c[k]:.4f} ± {s[k]:.4f}" for k in range(3))
        return f"mass {centroid.mass:.4f} ± {self.mass_std:.4f} kg, com ({com}) m"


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
