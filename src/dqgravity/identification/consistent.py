"""The physically consistent model nearest the prior that reproduces identified base parameters.

Identification determines only the base parameters ``beta = B theta`` (r,) of the link
centroids ``theta = (m_l, h_l = m_l c_l)`` (4 L,) (:mod:`.robot`); every ``theta`` with
``B theta = beta`` predicts the same efforts. Among them this module picks the one nearest
the prior ``theta_0`` (the robot file's values) that is physically consistent:

* every link mass ``m_l >= 0``;
* every centre of mass inside the box ``|c_l - c0_l| <= d`` per axis around its prior
  (:data:`COM_BOX`, ``d = 0.1 m`` by default) and, given the robot's ``extent`` ``E``
  (:func:`.plausibility.robot_extent`), inside ``|c_l| <= E`` per axis of its link frame
  (a prior beyond it keeps its own value as the bound): ``lo <= c_l <= hi``, which for
  ``h = m c`` is the pair of linear inequalities ``h - m lo >= 0`` and ``m hi - h >= 0``
  (together they give ``m >= 0``);
* no link outweighs the whole robot as the prior describes it, ``m_l <= M0`` (the sum of
  the prior's link masses, :func:`mass_limit`): a link no effort separates from another
  would otherwise take any mass the misfit asks for (a relaxed fit of a real Kinova Gen3
  gave its shoulder 23,700 kg);
* a link the prior gives no mass keeps none (a robot file's massless frame links stay
  massless, and a URDF without ``<inertial>`` needs no new element).

"Nearest" is in relative units: ``sum_l ((m_l - m0_l) / m0_l)^2 + |h_l - h0_l|^2 /
(m0_l d)^2``, so a 10 % change of a link's mass weighs as much as moving its centre by a
tenth of the box. Components no effort depends on keep their prior values.

The problem is a least-distance program ``min |w|`` subject to ``E w >= f`` once the
equality is solved (``theta = theta_p + D^-1 N w`` over the null space ``N`` of
``B D^-1``), solved exactly through non-negative least squares (Lawson and Hanson,
*Solving Least Squares Problems*, ch. 23) with SciPy's ``nnls``. When no consistent model
reproduces ``beta`` (noise, or a prior far off), the equality is relaxed to a least-squares
fit weighted by the base parameters' standard errors, and the result says so and names
the links that miss (:attr:`ConsistentModel.missed`).

The constraints hold on every result, not only to the solver's tolerance: a link whose
mass goes to zero would otherwise take its centre of mass from the ratio of two round-off
numbers (a UR10e's ``wrist_3_link`` written 2.4 m from its link). The relaxed fit is
solved for decreasing weights of the base parameters until its least-distance program is
solved (a weight of 1e4 per standard error makes it too ill-conditioned for ``nnls`` when
some base parameters are known far better than others; the prior itself is always
feasible), and the result is clipped into the constraints (:func:`clip_to_bounds`) before
its misfit is measured.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._typing import Array, BoolArray

__all__ = [
    "COM_BOX",
    "ConsistentModel",
    "clip_to_bounds",
    "com_bounds",
    "mass_limit",
    "nearest_consistent",
]

#: Half-width [m] of the box around each prior centre of mass that a corrected centre must
#: stay in, per axis.
COM_BOX = 0.1

# Weights of the base parameters (per standard error) against the distance to the prior
# when they cannot be met exactly, tried in turn until the least-distance program solves.
_RELAXED_WEIGHTS = (1e4, 1e2, 1.0, 1e-2)
# A mass below this fraction of its prior is no mass: its centre is set to the prior's.
_NO_MASS = 1e-9


@dataclass(frozen=True, eq=False)
class ConsistentModel:
    """Result of :func:`nearest_consistent`."""

    theta: Array  # (4 L,) corrected centroid parameters
    exact: bool  # B theta == beta (to round-off or a thousandth of a standard error)
    misfit: Array  # (r,) B theta - beta (the met combinations only, with free directions)
    worst: float  # largest |misfit| in standard errors
    missed: tuple[int, ...] = ()  # links that miss (held at a bound), when not exact


def _nnls(a: Array, b: Array) -> Array:
    from scipy.optimize import nnls  # type: ignore[import-untyped]

    x, _ = nnls(a, b, maxiter=50 * a.shape[1] + 100)
    return np.asarray(x, dtype=float)


def _ldp(e: Array, f: Array) -> Array | None:
    """``argmin |w|`` subject to ``e w >= f``, or ``None`` when infeasible (Lawson-Hanson).

    With ``u >= 0`` minimising ``|[e^T; f^T] u - (0, ..., 0, 1)|`` and residual ``r``,
    the solution is ``w = -r[:-1] / r[-1]``; ``r = 0`` means no ``w`` is feasible.
    """
    p = e.shape[1]
    if e.shape[0] == 0:
        return np.zeros(p)
    scale = np.maximum(np.linalg.norm(e, axis=1), 1e-300)
    e_s, f_s = e / scale[:, None], f / scale
    big = np.vstack([e_s.T, f_s[None, :]])
    target = np.zeros(p + 1)
    target[-1] = 1.0
    u = _nnls(big, target)
    r = big @ u - target
    if abs(r[-1]) < 1e-12:
        return None
    w: Array = -r[:-1] / r[-1]
    if np.any(e_s @ w < f_s - 1e-7 * (1.0 + np.abs(f_s))):  # pragma: no cover - round-off
        return None
    return w


def com_bounds(prior: Array, box: float, extent: float | None) -> tuple[Array, Array]:
    """``(lo, hi)`` (L, 3): where each link's centre of mass may go, per axis of its frame:
    within ``box`` of the prior's and, with ``extent``, within ``extent`` of the link's
    origin (a prior beyond it keeps its own value as the bound). Massless links: 0."""
    m = prior[:, :1]
    c0 = np.divide(prior[:, 1:], m, out=np.zeros((len(prior), 3)), where=m > 0)
    lo, hi = c0 - box, c0 + box
    if extent is not None:
        lo = np.minimum(np.maximum(lo, -extent), c0)
        hi = np.maximum(np.minimum(hi, extent), c0)
    return lo, hi


def mass_limit(prior: Array) -> float:
    """The largest mass [kg] a corrected link may have: the prior robot's whole mass."""
    return float(np.sum(np.maximum(prior[:, 0], 0.0)))


def _constraints(lo: Array, hi: Array, free: BoolArray, heaviest: float) -> tuple[Array, Array]:
    """``(g, h)`` with ``g theta_free >= h``: the centre-of-mass bounds of every free link,
    and its mass at most ``heaviest``."""
    links = np.flatnonzero(free)
    k = len(links)
    g = np.zeros((7 * k, 4 * k))
    h = np.zeros(7 * k)
    g[6 * k + np.arange(k), 4 * np.arange(k)] = -1.0  # heaviest - m >= 0
    h[6 * k :] = -heaviest
    for j, link in enumerate(links):
        for axis in range(3):
            low, high = 6 * j + 2 * axis, 6 * j + 2 * axis + 1
            g[low, 4 * j + 1 + axis] = 1.0  # h - m lo >= 0
            g[low, 4 * j] = -lo[link, axis]
            g[high, 4 * j + 1 + axis] = -1.0  # m hi - h >= 0
            g[high, 4 * j] = hi[link, axis]
    return g, h


def clip_to_bounds(theta: Array, prior: Array, lo: Array, hi: Array) -> Array:
    """``theta`` (L, 4) with every mass in ``[0, mass_limit(prior)]`` and every centre
    inside ``[lo, hi]`` (L, 3), exactly: the solvers meet the constraints to their
    tolerance only, which for a mass near zero leaves the centre anywhere. A mass below
    :data:`_NO_MASS` of its prior's takes the prior's centre."""
    out = theta.copy()
    m = np.clip(out[:, 0], 0.0, mass_limit(prior))
    m = np.where(m <= _NO_MASS * np.abs(prior[:, 0]), 0.0, m)
    c = np.divide(out[:, 1:], out[:, :1], out=np.zeros((len(out), 3)), where=out[:, :1] > 0)
    c = np.where((m > 0)[:, None], np.clip(c, lo, hi), np.clip(0.0, lo, hi))
    out[:, 0] = m
    out[:, 1:] = m[:, None] * c
    result: Array = out
    return result


def at_bounds(theta: Array, lo: Array, hi: Array, tol: float = 1e-6) -> BoolArray:
    """Per link (L,), whether its mass is zero or its centre on a face of ``[lo, hi]``."""
    m = theta[:, 0]
    c = np.divide(theta[:, 1:], theta[:, :1], out=np.zeros((len(m), 3)), where=theta[:, :1] > 0)
    span = np.maximum(hi - lo, 1e-12)
    face = np.any((c - lo <= tol * span) | (hi - c <= tol * span), axis=1)
    out: BoolArray = (m <= 0.0) | face
    return out


def missing_links(
    base_matrix: Array, misfit: Array, std: Array, bound: BoolArray, per_link: int
) -> tuple[int, ...]:
    """The links (indices) a model that misses its base parameters misses them through:
    those held at a bound (``bound`` (L,)) that enter a base parameter missed by more
    than its standard error; else every link entering the worst missed one."""
    ratio = np.abs(misfit) / np.maximum(std, 1e-300)
    if not ratio.size:
        return ()
    reach = np.abs(base_matrix) > 1e-12  # (r, per_link L + ...)
    n_links = len(bound)
    per: BoolArray = np.any(
        reach[:, : per_link * n_links].reshape(len(misfit), n_links, -1), axis=2
    )
    missed: BoolArray = (
        np.any(per[ratio > 1.0], axis=0) if np.any(ratio > 1.0) else np.zeros(n_links, bool)
    )
    links = np.flatnonzero(np.logical_and(missed, bound))
    if not len(links):
        links = np.flatnonzero(per[int(np.argmax(ratio))])
    return tuple(int(x) for x in links)


def _relaxed(
    b_free: Array, gap: Array, beta: Array, beta_std: Array, g_z: Array, h_z: Array
) -> Array:
    """``z`` minimising ``|W (B D^-1 z - gap)|^2 + |z|^2`` subject to ``g_z z >= h_z`` as an
    LDP, for the first weight of :data:`_RELAXED_WEIGHTS` it solves; else ``0`` (the
    prior, which meets the constraints)."""
    p = b_free.shape[1]
    for factor in _RELAXED_WEIGHTS:
        weight = factor / np.maximum(beta_std, 1e-12 * (1.0 + np.abs(beta)))
        c = np.vstack([b_free * weight[:, None], np.eye(p)])
        e = np.concatenate([gap * weight, np.zeros(p)])
        q, r = np.linalg.qr(c)
        r_inv = np.linalg.inv(r)
        qte = q.T @ e
        y = _ldp(g_z @ r_inv, h_z - g_z @ (r_inv @ qte))
        if y is not None:
            z: Array = r_inv @ (qte + y)
            return z
    return np.zeros(p)


def met_combinations(free_directions: Array | None, r: int) -> Array | None:
    """An orthonormal basis (r, r - k') of the combinations of the r base parameters
    orthogonal to ``free_directions`` (k, r), the ones the data determine; None when no
    direction is free."""
    if free_directions is None or not free_directions.size:
        return None
    u, s, _ = np.linalg.svd(free_directions.T, full_matrices=False)
    basis = u[:, s > s[0] * 1e-8]  # (r, k') orthonormal
    keep: Array = np.linalg.svd(np.eye(r) - basis @ basis.T)[0][:, : r - basis.shape[1]]
    return keep


def nearest_consistent(
    prior: Array,
    base_matrix: Array,
    beta: Array,
    beta_std: Array,
    *,
    box: float = COM_BOX,
    free_directions: Array | None = None,
    extent: float | None = None,
) -> ConsistentModel:
    """The consistent centroids nearest ``prior`` (L, 4) with ``base_matrix @ theta = beta``.

    ``beta_std`` (r,) weighs the base parameters when they cannot be met exactly.
    ``free_directions`` (k, r) spans combinations of the base parameters that the data
    leave undetermined (they trade off with a drive gain no measurement fixes): only the
    directions orthogonal to them are met, and along them the model stays nearest the
    prior. ``extent`` [m]: the robot's (:func:`.plausibility.robot_extent`), which every
    centre of mass stays within per axis of its link frame. See the module documentation
    for the constraints and the metric.
    """
    keep = met_combinations(free_directions, len(beta))
    if keep is not None:
        base_matrix = keep.T @ base_matrix
        beta = keep.T @ beta
        beta_std = np.sqrt(np.maximum(np.einsum("rk,r->k", keep**2, beta_std**2), 0.0))
    n_links = prior.shape[0]
    theta0 = prior.reshape(-1).astype(float)
    free = prior[:, 0] > 0.0
    cols = (np.flatnonzero(free)[:, None] * 4 + np.arange(4)[None, :]).reshape(-1)
    m0 = prior[free, 0]
    scale = np.repeat(m0, 4) * np.tile(np.array([1.0, box, box, box]), len(m0))  # D^-1
    b_free = base_matrix[:, cols] * scale[None, :]  # B D^-1
    gap = beta - base_matrix @ theta0
    lo, hi = com_bounds(prior, box, extent)
    g, h = _constraints(lo, hi, free, mass_limit(prior))
    g_z = g * scale[None, :]  # constraints on z = D (theta_free - theta0_free)
    h_z = h - g @ theta0[cols]

    u, s, vt = np.linalg.svd(b_free, full_matrices=True)
    rank = int(np.count_nonzero(s > s[0] * 1e-10)) if s.size else 0
    z_p = vt[:rank].T @ ((u[:, :rank].T @ gap) / s[:rank])
    null = vt[rank:].T  # (p, p - rank)
    w = _ldp(g_z @ null, h_z - g_z @ z_p)
    z = z_p + null @ w if w is not None else _relaxed(b_free, gap, beta, beta_std, g_z, h_z)
    theta = theta0.copy()
    theta[cols] += scale * z
    theta = theta.reshape(n_links, 4)
    theta[~free] = prior[~free]
    # links no effort depends on keep their prior exactly (not up to round-off)
    unreached = np.all(np.abs(base_matrix) <= 1e-12, axis=0).reshape(n_links, 4).all(axis=1)
    theta[unreached] = prior[unreached]
    theta = clip_to_bounds(theta, prior, lo, hi)
    flat = theta.reshape(-1)
    misfit = base_matrix @ flat - beta
    # met when within round-off of beta, or far inside its uncertainty
    tolerance = np.maximum(1e-8 * (1.0 + np.abs(beta)), 1e-3 * beta_std)
    exact = bool(np.all(np.abs(misfit) <= tolerance))
    worst = float(np.max(np.abs(misfit) / np.maximum(beta_std, 1e-300), initial=0.0))
    held = at_bounds(theta, lo, hi) & free
    missed = () if exact else missing_links(base_matrix, misfit, beta_std, held, 4)
    return ConsistentModel(flat, exact, misfit, worst, missed)
