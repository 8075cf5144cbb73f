"""A tool on a force-torque sensor: the sensor measures ``m g_s`` and ``dual(C) x g_s``,
linear in the tool's compact centroid, plus the sensor's force and torque bias.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from .._errors import InputError
from .._typing import Array
from ..algebra.centroid import Centroid
from ..algebra.quaternion import qrotate_inverse
from ..model.defaults import DEFAULT_GRAVITY
from ..model.validate import UNIT_TOLERANCE, as_float_array, check_gravity
from .leastsq import (
    IdentificationError,
    _check_weights,
    _com_covariance,
    _Fit,
    _fit,
    _require_dof,
    _Uncertainty,
    _vector_text,
)

if TYPE_CHECKING:
    pass


# -- force-torque sensors ----------------------------------------------------------------
def _check_orientations(sensor_orientation: ArrayLike) -> Array:
    r = as_float_array(sensor_orientation, "sensor_orientation (quaternions (w, x, y, z))")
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
        c = as_float_array(centroid, "centroid (a Centroid or (m, m cx, m cy, m cz))")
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

    def __str__(self) -> str:
        fb = ", ".join(f"{v:.4g}" for v in self.force_bias)
        tb = ", ".join(f"{v:.4g}" for v in self.torque_bias)
        return (
            f"tool: {self._mass_and_com(self.centroid)}; "
            f"sensor bias force ({fb}) N, torque ({tb}) N m"
        )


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
    wr, r, g, w6 = _checked(wrenches, sensor_orientations, gravity, weights)
    g_norm = float(np.linalg.norm(g))
    g_s = qrotate_inverse(r, g)  # (K, 3)
    k = wr.shape[0]
    fit_f = _fit_force(g_s, wr[:, :3], None if w6 is None else w6[:, :3], g_norm)
    fit_t = _fit_torque(g_s, wr[:, 3:], None if w6 is None else w6[:, 3:], g_norm)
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


def _checked(
    wrenches: ArrayLike, orientations: ArrayLike, gravity: ArrayLike, weights: ArrayLike | None
) -> tuple[Array, Array, Array, Array | None]:
    """The inputs of :func:`identify_tool` checked: wrenches (K, 6), orientations (K, 4),
    gravity (3,) and the weights (K, 6) or ``None``."""
    try:
        wr = np.asarray(wrenches, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"wrenches must be numbers, got {wrenches!r}") from None
    if wr.ndim != 2 or wr.shape[1] != 6:
        raise InputError(f"wrenches must have shape (K, 6) (force, torque), got {wr.shape}")
    if not np.all(np.isfinite(wr)):
        raise InputError("wrenches must be finite")
    r = _check_orientations(orientations)
    if r.shape != (wr.shape[0], 4):
        raise InputError(
            f"sensor_orientations has shape {r.shape}, expected ({wr.shape[0]}, 4), one per wrench"
        )
    g = check_gravity(gravity)
    if float(np.linalg.norm(g)) == 0.0:
        raise InputError("gravity is zero: a tool's weight cannot be measured")
    w = _check_weights(weights, wr.shape)
    return wr, r, g, None if w is None else w.reshape(-1, 6)


def _fit_force(g_s: Array, force: Array, w: Array | None, g_norm: float) -> _Fit:
    """``f = m g_s + b_f`` over the samples (K, 3): unknowns ``(m, b_f)``."""
    k = len(g_s)
    eye = np.broadcast_to(np.eye(3), (k, 3, 3))
    a_f = np.concatenate([g_s[:, :, None], eye], axis=-1).reshape(3 * k, 4)
    fit_f = _fit(
        a_f,
        force.reshape(-1),
        None if w is None else w.reshape(-1),
        np.array([1.0 / g_norm, 1.0, 1.0, 1.0]),
    )
    if len(fit_f.null):
        raise IdentificationError(
            "the tool mass and the sensor's force bias are not separable: gravity has the "
            "same direction in the sensor frame in every sample; tilt the sensor",
            undetermined=("mass", "force bias"),
        )
    return fit_f


def _fit_torque(g_s: Array, torque: Array, w: Array | None, g_norm: float) -> _Fit:
    """``t = -[g_s]x h + b_t`` over the samples (K, 3): unknowns ``(h, b_t)``."""
    k = len(g_s)
    eye = np.broadcast_to(np.eye(3), (k, 3, 3))
    a_t = np.concatenate([-_skew(g_s), eye], axis=-1).reshape(3 * k, 6)
    fit_t = _fit(
        a_t,
        torque.reshape(-1),
        None if w is None else w.reshape(-1),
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
    return fit_t
