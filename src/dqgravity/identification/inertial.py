"""The physically consistent link inertias and armatures nearest the prior that reproduce the
dynamics' base parameters (``calibrate(dynamics="fit")``, :mod:`.dynamic`).

Identification determines ``beta = B theta_e`` (r,) of ``theta_e = (pi, a)``: every link's
ten inertial parameters and the joint armatures. A link is physical when its pseudo-inertia

    J = [[Sigma, h], [h^T, m]],   Sigma = (1/2) tr(I) E - I  (second moment about the origin)

is positive definite (Wensing, Kim, Slotine, RA-L 2018): then its mass is positive and the
principal moments about its centre of mass are positive and obey the triangle inequalities.

**Parametrisation (log-Cholesky).** Each free link is ten unconstrained numbers ``x = (alpha,
t, d, s)`` with ``J = U U^T`` (Rucker and Wensing, "Smooth parameterization of rigid-body
inertia", RA-L 2022)::

    U = e^alpha [[e^d1, s12, s13, t1],
                 [0,    e^d2, s23, t2],
                 [0,    0,    e^d3, t3],
                 [0,    0,    0,    1 ]]

so ``m = e^(2 alpha)``, the centre of mass is ``c = t`` itself and the second moment about
it is ``Sigma_c = m L L^T`` (``L`` the upper-left 3 x 3 block over ``e^alpha``). Every ``x``
is a physical body and every physical body one ``x``: a smooth bijection onto the open cone
of positive definite ``J``, so the fit needs no inequality but simple bounds; and as the
map is a diffeomorphism onto that convex cone, the misfit (a quadratic in ``pi``) has no
spurious local minimum in ``x`` (the prior's small term, in the coordinates below, is not
quadratic in ``pi``). The centre of mass box of :mod:`.consistent` is then a
bound on ``t``; the armatures, which are ``>= 0`` and 0 in most robot files (a logarithm
cannot reach the prior), are bounded below by 0. SciPy's ``least_squares`` (trust region
reflective, which keeps the bounds; its steps by LSMR) solves it; the Jacobian is exact
by the complex step (every operation is analytic), not by differences, as the weights span
many decades.
Rejected: a semidefinite program (exact, convex, but a solver SciPy does not have); the
centroid step's non-negative least squares (:mod:`.consistent`, only linear constraints).

**Objective.** ``|W (B theta_e(x) - beta)|^2 + lambda^2 |p(x) - p_0|^2``: the base
parameters' misfit whitened by their covariance (one unit is one standard error), plus a
small weight ``lambda`` (:data:`PRIOR_WEIGHT`) times the distance to the prior in relative
units, which decides what the data leave free: per link ``(m - m0) / m0``, ``(c - c0) / d``
(``d`` the box) and ``(Sigma_c - Sigma_c0) / (m0 rho^2)`` (``rho`` the prior's radius of
gyration, at least a tenth of the box), per joint ``(a - a0) / M_ii`` (the prior's mean
diagonal mass matrix). Links the prior gives no mass stay massless; links and armatures no
effort depends on keep their prior exactly.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from .._typing import Array
from ..algebra.inertia import inertia_matrix, inertia_six
from .consistent import COM_BOX, at_bounds, com_bounds, mass_limit, met_combinations, missing_links

if TYPE_CHECKING:
    from ..model.model import Model

__all__ = ["PRIOR_WEIGHT", "ConsistentInertias", "nearest_inertias", "ten_parameters"]

#: Weight of the distance to the prior (relative units) against one standard error of the
#: base parameters: small, so that it decides only what the data leave free. It matters
#: when no physical model meets the estimate (a model error the noise does not explain):
#: on the Panda log (bench_real_logs.py, 21 standard errors off) the held-out errors are
#: the same to 0.002 N m for weights 1e-3 to 1, while the links the estimate pulls hardest
#: stay nearer the prior the larger it is (panda_link1: 0.37 kg at 1e-3, 1.2 kg at 0.1,
#: 4.97 kg in the file).
PRIOR_WEIGHT = 0.1
#: Smallest radius of gyration [m] of a prior that is a point mass (the start of the fit).
_POINT = 1e-3
#: The misfit [standard errors] up to which the base parameters count as reproduced: the
#: data cannot tell such a model from their estimate (a noisy estimate of a weakly excited
#: inertia may lie a little outside the physical set; its nearest physical point is as good).
MET = 1.0
_STEP = 1e-30  # complex step: exact derivatives, no cancellation
# Evaluations of least_squares. Its trust-region steps are solved by LSMR (matrix-vector
# products), not by an SVD of the Jacobian each step: measured on the UR5 of
# example-robot-data with its real parameters' base parameters (standard errors 1e-6
# relative), LSMR meets them to 3e-6 standard errors in 11 evaluations (0.04 s) nearer the
# prior than the SVD's 300 (0.5 s); on the Panda log (bench_real_logs.py) both reach the
# same predictions within 100, after which they crawl towards a second moment of zero
# along directions only the prior weighs. An SVD also runs on BLAS threads, which a loaded
# machine turns from milliseconds into a tenth of a second each.
_STEPS = 100


def _moments(x: Array) -> tuple[Array, Array, Array]:
    """``(m, c, Sigma_c / m)`` of coordinates ``x`` (..., 10): the mass (...), the centre
    (..., 3) and ``L L^T`` as its six upper entries (..., 6) row by row."""
    u00, u11, u22 = np.exp(x[..., 4]), np.exp(x[..., 5]), np.exp(x[..., 6])
    u01, u02, u12 = x[..., 7], x[..., 8], x[..., 9]
    s = [
        u00 * u00 + u01 * u01 + u02 * u02,
        u01 * u11 + u02 * u12,
        u02 * u22,
        u11 * u11 + u12 * u12,
        u12 * u22,
        u22 * u22,
    ]
    return np.exp(2.0 * x[..., 0]), x[..., 1:4], np.stack(s, axis=-1)


def ten_parameters(x: Array) -> Array:
    """The ten inertial parameters (..., 10) of log-Cholesky coordinates ``x`` (..., 10).

    ``x = (alpha, t1, t2, t3, d1, d2, d3, s12, s13, s23)`` (module docstring); the result
    is ``(m, m cx, m cy, m cz, Ixx, Ixy, Iyy, Ixz, Iyz, Izz)`` about the link frame's origin
    (:meth:`dqgravity.Model.inertial_parameters`): ``Sigma_o = m (L L^T + c c^T)`` and
    ``I = tr(Sigma_o) E - Sigma_o``. Real or complex ``x`` (for the complex step).
    """
    m, t, s = _moments(x)
    s00 = s[..., 0] + t[..., 0] * t[..., 0]
    s01 = s[..., 1] + t[..., 0] * t[..., 1]
    s02 = s[..., 2] + t[..., 0] * t[..., 2]
    s11 = s[..., 3] + t[..., 1] * t[..., 1]
    s12 = s[..., 4] + t[..., 1] * t[..., 2]
    s22 = s[..., 5] + t[..., 2] * t[..., 2]
    out = [m, m * t[..., 0], m * t[..., 1], m * t[..., 2]]
    out += [m * (s11 + s22), -m * s01, m * (s00 + s22), -m * s02, -m * s12, m * (s00 + s11)]
    return np.stack(out, axis=-1)


def _second_moment(centroid: Array, inertia: Array) -> tuple[float, Array, Array]:
    """``(m, c, Sigma_c)`` of a link's centroid (4,) and inertia about its centre (6,)."""
    m = float(centroid[0])
    i_c = inertia_matrix(inertia)
    return m, centroid[1:] / m, 0.5 * np.trace(i_c) * np.eye(3) - i_c


def log_cholesky(centroid: Array, inertia: Array) -> Array:
    """The coordinates (10,) of a link with mass: ``centroid`` (4,), ``inertia`` (6,) about
    its centre; a second moment not positive definite (a point mass, a file's round-off) is
    raised to a radius of gyration of :data:`_POINT` along its weak axes."""
    m, c, sigma = _second_moment(centroid, inertia)
    values, vectors = np.linalg.eigh(sigma / m)
    s = (vectors * np.maximum(values, _POINT**2)) @ vectors.T
    flip = s[::-1, ::-1]
    u = np.linalg.cholesky(flip)[::-1, ::-1]  # upper triangular, u u^T = s
    d = np.log(np.diag(u))
    return np.array([0.5 * np.log(m), *c, *d, u[0, 1], u[0, 2], u[1, 2]])


@dataclass(frozen=True, eq=False)
class ConsistentInertias:
    """Result of :func:`nearest_inertias`."""

    centroid: Array  # (L, 4) (m, m c) in each link's frame
    inertia: Array  # (L, 6) about each centre of mass, link axes
    armature: Array  # (n,)
    exact: bool  # B theta_e meets beta within MET standard errors
    misfit: Array  # (r',) B theta_e - beta, of the met combinations
    worst: float  # largest |misfit| in standard errors
    missed: tuple[int, ...] = ()  # links that miss (held at a bound), when not exact


def _met_part(
    base_matrix: Array, beta: Array, cov: Array, free_directions: Array | None
) -> tuple[Array, Array, Array]:
    """``(B, beta, cov)`` of the combinations orthogonal to ``free_directions`` (k, r)."""
    keep = met_combinations(free_directions, len(beta))
    if keep is None:
        return base_matrix, beta, cov
    return keep.T @ base_matrix, keep.T @ beta, keep.T @ cov @ keep


class _Objective:
    """The residuals (module docstring) over the free coordinates, and their Jacobian."""

    def __init__(
        self,
        prior: Model,
        base: Array,
        beta: Array,
        cov: Array,
        box: float,
        scale_a: Array,
        extent: float | None = None,
    ) -> None:
        n_links, n = len(prior.link_names), prior.n
        theta0 = np.concatenate([prior.inertial_parameters(), prior.joint_armature])
        reached = np.any(np.abs(base) > 1e-12, axis=0)
        masses = np.asarray(prior.link_centroid)[:, 0]
        self.links = np.flatnonzero((masses > 0) & reached[: 10 * n_links].reshape(-1, 10).any(1))
        self.joints = np.flatnonzero(reached[10 * n_links :])
        self.theta0, self.base, self.beta, self.box = theta0, base, beta, box
        self.lo, self.hi = com_bounds(np.asarray(prior.link_centroid), box, extent)
        self.heaviest = max(mass_limit(np.asarray(prior.link_centroid)), 1e-300)
        floor = 1e-9 * (1.0 + np.abs(beta))
        self.whiten = np.linalg.inv(np.linalg.cholesky(cov + np.diag(floor**2)))
        self.std = np.sqrt(np.diag(cov) + floor**2)
        centroid, inertia = np.asarray(prior.link_centroid), np.asarray(prior.link_inertia)
        starts, targets, scales = [], [], []
        for link in self.links:
            m, c, sigma = _second_moment(centroid[link], inertia[link])
            starts.append(log_cholesky(centroid[link], inertia[link]))
            rho2 = max(float(np.trace(sigma)) / m, (0.1 * box) ** 2)
            targets.append(np.concatenate([[m], c, sigma[np.triu_indices(3)]]))
            scales.append(np.concatenate([[m], np.full(3, box), np.full(6, m * rho2)]))
        shape = (len(self.links), 10)
        self.start_x = np.reshape(starts, shape)
        self.target = np.reshape(targets, shape)
        self.scale = np.reshape(scales, shape)
        self.a0, self.scale_a = theta0[10 * n_links + self.joints], scale_a[self.joints]
        self.n_links, self.n = n_links, n

    def x0(self) -> Array:
        return np.concatenate([self.start_x.reshape(-1), self.a0])

    def bounds(self) -> tuple[Array, Array]:
        lo = np.full(self.start_x.shape, -np.inf)
        hi = np.full(self.start_x.shape, np.inf)
        lo[:, 1:4], hi[:, 1:4] = self.lo[self.links], self.hi[self.links]
        hi[:, 0] = 0.5 * np.log(self.heaviest)  # m = e^(2 alpha) <= the prior's whole mass
        a_lo, a_hi = np.zeros(len(self.joints)), np.full(len(self.joints), np.inf)
        return np.concatenate([lo.reshape(-1), a_lo]), np.concatenate([hi.reshape(-1), a_hi])

    def theta(self, x: Array) -> Array:
        """``theta_e`` (..., 10 L + n) of coordinates ``x`` (..., size)."""
        k = 10 * len(self.links)
        out = np.broadcast_to(self.theta0, x.shape[:-1] + self.theta0.shape).astype(x.dtype)
        ten = ten_parameters(x[..., :k].reshape(x.shape[:-1] + (-1, 10)))
        cols = (10 * self.links[:, None] + np.arange(10)).reshape(-1)
        out[..., cols] = ten.reshape(x.shape[:-1] + (-1,))
        out[..., 10 * self.n_links + self.joints] = x[..., k:]
        return out

    def residual(self, x: Array) -> Array:
        k = 10 * len(self.links)
        misfit = (self.theta(x) @ self.base.T - self.beta) @ self.whiten.T
        m, t, s = _moments(x[..., :k].reshape(x.shape[:-1] + (-1, 10)))
        natural = np.concatenate([m[..., None], t, m[..., None] * s], axis=-1)
        prior = ((natural - self.target) / self.scale).reshape(x.shape[:-1] + (-1,))
        armature = (x[..., k:] - self.a0) / self.scale_a
        parts = [misfit, PRIOR_WEIGHT * prior, PRIOR_WEIGHT * armature]
        out: Array = np.concatenate(parts, axis=-1)
        return out

    def jacobian(self, x: Array) -> Array:
        """By the complex step: ``Im f(x + i h e_k) / h`` for every ``k`` at once."""
        size = len(x)
        probe = x[None, :] + 1j * _STEP * np.eye(size)
        out: Array = (self.residual(probe).imag / _STEP).T
        return out


def armature_scale(prior: Model) -> Array:
    """The prior's mean mass-matrix diagonal (n,) over generic poses: the scale of a
    joint's armature in the distance to the prior."""
    rng = np.random.default_rng(0)
    lo = np.where(np.isfinite(prior.joint_lower), prior.joint_lower, -np.pi)
    hi = np.where(np.isfinite(prior.joint_upper), prior.joint_upper, np.pi)
    q = rng.uniform(lo, hi, (8, prior.n))
    diag = np.diagonal(prior.mass_matrix(q), axis1=-2, axis2=-1).mean(axis=0)
    out: Array = np.maximum(diag + prior.joint_armature, 1e-6)
    return out


def nearest_inertias(
    prior: Model,
    base_matrix: Array,
    beta: Array,
    beta_cov: Array,
    *,
    box: float = COM_BOX,
    free_directions: Array | None = None,
    extent: float | None = None,
) -> ConsistentInertias:
    """The physical links and armatures nearest ``prior`` with ``base_matrix @ theta_e``
    near ``beta`` (module docstring); ``beta_cov`` (r, r) their covariance;
    ``free_directions`` (k, r) the combinations the data leave free (a free gain's), along
    which only the prior decides; ``extent`` [m] bounds every centre of mass per axis of
    its link frame (:func:`.consistent.com_bounds`)."""
    from scipy.optimize import least_squares  # type: ignore[import-untyped]

    base, met_beta, cov = _met_part(base_matrix, beta, beta_cov, free_directions)
    problem = _Objective(prior, base, met_beta, cov, box, armature_scale(prior), extent)
    lo, hi = problem.bounds()
    x0 = np.clip(problem.x0(), lo, hi)
    if len(x0):
        solved = least_squares(
            problem.residual,
            x0,
            jac=problem.jacobian,
            bounds=(lo, hi),
            method="trf",
            tr_solver="lsmr",
            x_scale="jac",
            ftol=1e-10,
            xtol=1e-10,
            gtol=1e-10,
            max_nfev=_STEPS,
        )
        x = np.asarray(solved.x, dtype=float)
    else:
        x = x0
    theta = problem.theta(x)
    n_links = problem.n_links
    ten = theta[: 10 * n_links].reshape(n_links, 10)
    centroid = ten[:, :4].copy()
    inertia = np.array(prior.link_inertia, dtype=float)
    k = 10 * len(problem.links)
    m, _, s = _moments(x[:k].reshape(-1, 10))
    sigma_c = inertia_matrix(m[:, None] * s)  # the same six-number layout as an inertia
    trace = np.trace(sigma_c, axis1=-2, axis2=-1)
    inertia[problem.links] = inertia_six(trace[:, None, None] * np.eye(3) - sigma_c)
    misfit = base @ theta - met_beta
    worst = float(np.max(np.abs(misfit) / problem.std, initial=0.0))
    missed: tuple[int, ...] = ()
    if worst > MET:
        held = np.zeros(n_links, dtype=bool)
        held[problem.links] = at_bounds(
            centroid[problem.links], problem.lo[problem.links], problem.hi[problem.links], 1e-4
        )
        missed = missing_links(base, misfit, problem.std, held, 10)
    return ConsistentInertias(
        centroid, inertia, theta[10 * n_links :].copy(), worst <= MET, misfit, worst, missed
    )
