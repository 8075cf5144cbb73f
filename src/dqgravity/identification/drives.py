"""The calibration fit in signal units: maximum likelihood for noise in the drive signals.

Multiplied through by the gains, the calibration model is linear (:mod:`.calibration`),
but its residuals ``g_i s_i - ...`` carry the signal's noise on the side of an unknown:
least squares then shrinks a gain that the payload determines weakly towards zero (the
errors-in-variables bias, about ``(noise / informative signal)^2``; 5 % on a UR5 wrist
with a 2 kg load in simulation). The noise is in the signal, so this fit minimises the
signal residuals themselves,

    r_ki = s_ki - kappa_i (Y_1(q_k) beta + y_ki) - c'_i sign(qd_ki) - v'_i qd_ki - o_i

with ``kappa_i = 1 / g_i``, ``c'_i = c_i / g_i`` and ``v'_i = v_i / g_i``, by Gauss-Newton
from the linear solution (``kappa_i beta`` is the only product of unknowns, so a few steps
converge). The covariance comes from the last step's Jacobian and is carried to ``(g, c,
v)`` to first order.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._typing import Array, BoolArray
from .leastsq import _fit
from .reduced import ONE, SIGN, SIGNAL, SPEED, YP, Reduced

__all__ = ["SignalFit", "fit_signals"]

_STEPS = 30
_TOLERANCE = 1e-10  # relative fall of the cost below which the fit has converged


@dataclass(frozen=True, eq=False)
class SignalFit:
    """Estimates (each (n,), prior or 0 where not fitted) and standard errors (NaN there)."""

    beta: Array
    beta_std: Array
    gain: Array
    gain_std: Array
    coulomb: Array
    coulomb_std: Array
    viscous: Array
    viscous_std: Array
    offset: Array
    offset_std: Array
    residual: Array  # (n, p) signal residuals as coefficients of the features (.reduced)
    condition_number: float
    unknowns: int
    null_gains: tuple[int, ...]  # joints whose gain lies in a direction the data leave free
    null_beta: Array  # (k, r) the base-parameter part of those directions


def fit_signals(data: Reduced, active: dict[str, BoolArray], start: dict[str, Array]) -> SignalFit:
    """Minimise the signal residuals (module docstring) from the linear solution ``start``.

    ``data`` are the poses, signals and payload efforts reduced (:mod:`.reduced`);
    ``active[kind]`` (n,) says which ``"gain"``, ``"coulomb"``, ``"viscous"``,
    ``"offset"`` are fitted; ``start`` holds ``"beta"`` (r,) and per joint ``"gain"``
    (prior where not fitted), ``"coulomb"``, ``"viscous"``, ``"offset"`` (0 where not
    fitted).
    """
    n, r = data.n, data.r
    p = r + 5
    free = {kind: np.flatnonzero(mask) for kind, mask in active.items()}
    kappa = 1.0 / start["gain"]
    beta = start["beta"].copy()
    c1 = start["coulomb"] * kappa
    v1 = start["viscous"] * kappa
    offset = start["offset"].copy()
    sizes = [r, len(free["gain"]), len(free["coulomb"]), len(free["viscous"]), len(free["offset"])]
    cuts = np.cumsum([0, *sizes])

    def split(x: Array) -> list[Array]:
        return [x[cuts[i] : cuts[i + 1]] for i in range(5)]

    def theta(b: Array, kap: Array, c: Array, v: Array, o: Array) -> Array:
        """The residual ``s - (kap (Y_1 b + y_P) + c sign + v qd + o)`` over the features."""
        t = np.zeros((n, p))
        t[:, :r] = -kap[:, None] * b[None, :]
        t[:, r + YP] = -kap
        t[:, r + SIGN] = -c
        t[:, r + SPEED] = -v
        t[:, r + ONE] = -o
        t[:, r + SIGNAL] = 1.0
        return t

    def cost(b: Array, kap: Array, c: Array, v: Array, o: Array) -> float:
        return float(np.sum(data.squares(theta(b, kap, c, v, o))))

    # the Jacobian of the prediction over the features: d (Y_1 b + ...) / d parameters
    jac_maps = np.zeros((n, p, int(cuts[-1])))
    for kind, block, feature in (("coulomb", 2, SIGN), ("viscous", 3, SPEED), ("offset", 4, ONE)):
        for a, j in enumerate(free[kind]):
            jac_maps[j, r + feature, cuts[block] + a] = 1.0
    fit = None
    current = cost(beta, kappa, c1, v1, offset)
    for _ in range(_STEPS):
        jac_maps[:, :r, :r] = kappa[:, None, None] * np.eye(r)
        for a, j in enumerate(free["gain"]):
            jac_maps[j, :r, cuts[1] + a] = beta
            jac_maps[j, r + YP, cuts[1] + a] = 1.0
        norms = np.linalg.norm(data.stack(jac_maps, weighted=False), axis=0)
        # a column of round-off (a gain of a joint no effort reaches) is no column
        live = norms > 1e-9 * float(norms.max(initial=0.0))
        scale = np.where(live, 1.0 / np.where(live, norms, 1.0), 0.0)
        here = theta(beta, kappa, c1, v1, offset)
        fit = _fit(data.stack(jac_maps), data.apply(here), None, scale, rows=data.rows)
        # Gauss-Newton with backtracking: halve the step until the cost does not rise
        step = 1.0
        for _halving in range(30):
            d_beta, d_kappa, d_c, d_v, d_o = split(step * fit.x)
            trial = (beta + d_beta, kappa.copy(), c1.copy(), v1.copy(), offset.copy())
            trial[1][free["gain"]] += d_kappa
            trial[2][free["coulomb"]] += d_c
            trial[3][free["viscous"]] += d_v
            trial[4][free["offset"]] += d_o
            new = cost(*trial)
            if new <= current * (1.0 + 1e-12):
                break
            step /= 2.0
        beta, kappa, c1, v1, offset = trial
        done = current - new <= _TOLERANCE * current
        current = new
        if done:  # the cost no longer falls: converged
            break
    assert fit is not None
    null_gains: tuple[int, ...] = ()
    null_beta = np.zeros((0, r))
    if len(fit.null):
        # the directions in scaled units: a gain takes part when its share is not round-off
        unit = np.abs(fit.null / np.where(scale > 0, scale, 1.0))
        unit /= unit.max(axis=1, keepdims=True)
        share = unit.max(axis=0)[cuts[1] : cuts[2]]
        null_gains = tuple(int(free["gain"][a]) for a in np.flatnonzero(share > 1e-3))
        if null_gains:
            null_beta = fit.null[:, :r]
    residual = theta(beta, kappa, c1, v1, offset)

    # first-order covariance of (beta, g, c, v, o) from that of (beta, kappa, c', v', o)
    p = int(cuts[-1])
    t = np.eye(p)
    gain = 1.0 / kappa
    for a, j in enumerate(free["gain"]):
        t[cuts[1] + a, cuts[1] + a] = -(gain[j] ** 2)
    for kind, block, values in (("coulomb", 2, c1), ("viscous", 3, v1)):
        for a, j in enumerate(free[kind]):
            row = cuts[block] + a
            t[row, row] = gain[j]
            b = np.flatnonzero(free["gain"] == j)
            if len(b):
                t[row, cuts[1] + int(b[0])] = -values[j] * gain[j] ** 2
    cov = t @ fit.covariance @ t.T
    std = np.sqrt(np.maximum(np.diag(cov), 0.0))
    std_parts = split(std)

    def per_joint(kind: str, block: int, values: Array) -> tuple[Array, Array]:
        out_std = np.full(n, np.nan)
        out_std[free[kind]] = std_parts[block]
        return values, out_std

    g, g_std = per_joint("gain", 1, gain)
    c, c_std = per_joint("coulomb", 2, c1 * gain)
    v, v_std = per_joint("viscous", 3, v1 * gain)
    o, o_std = per_joint("offset", 4, offset)
    return SignalFit(
        beta=beta,
        beta_std=std_parts[0],
        gain=g,
        gain_std=g_std,
        coulomb=c,
        coulomb_std=c_std,
        viscous=v,
        viscous_std=v_std,
        offset=o,
        offset_std=o_std,
        residual=residual,
        condition_number=fit.condition_number,
        unknowns=p,
        null_gains=null_gains,
        null_beta=null_beta,
    )
