"""Motor sizing: the peak holding effort of each joint over its range, and sweeps.

The envelope of joint ``i`` is ``max |tau_i(q)|`` over the box of joint ranges. The search
has three phases:

1. *samples*: uniform random poses in the ranges of :func:`.limits.search_limits`, in one
   batch; for each joint the ``STARTS_PER_JOINT`` best are kept;
2. *ascent* (``_ascend``): bounded gradient ascent on ``|tau_i|`` from each start with the
   analytic Jacobian (:mod:`dqgravity.reference.derivatives`), a non-monotone line search
   remembering ``MEMORY`` values;
3. *jumps* (``_jump``, up to ``JUMPS`` rounds): along each single joint an effort is a
   sinusoid (revolute) or linear (prismatic), so the best pose along every joint is found
   in closed form; where that beats the current peak, the search hops there and ascends
   again.

A pose replaces the best one only when it raises ``|tau_i|``, so the result is never below
the best sample. Sweeps are in :mod:`.sweep`, plots in :mod:`.plots`.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._errors import InputError
from .._typing import Array
from ..model.actuators import ActuationWarning, moment_matrix
from ..model.configuration import refuse_ball_joints
from ..model.coupled import CoupledModel
from ..model.defaults import DEFAULT_BASE_ORIENTATION, DEFAULT_GRAVITY, model_gravity
from ..model.joint_types import JOINT_HELICAL, JOINT_PRISMATIC, effort_units
from ..model.validate import payload_bodies
from ..reference.derivatives import torques_and_jacobian
from ..reference.gravity import (
    accumulate_centroids,
    checked_base_gravity,
    efforts_from,
    joint_transforms,
    propagate_gravity,
)
from .actuation import actuator_efforts, actuator_units
from .limits import search_limits

if TYPE_CHECKING:
    from ..model.model import Model

__all__ = ["TorqueEnvelope", "torque_envelope"]


#: Starting poses per joint for the local search: the best samples for that joint.
STARTS_PER_JOINT = 6
#: Ascent iterations; each is one batched evaluation of efforts and Jacobian.
ITERATIONS = 100
#: Rounds of one-joint hops to another peak (see ``_jump``), each followed by an ascent.
JUMPS = 4
#: Objectives remembered by the non-monotone acceptance rule of the ascent.
MEMORY = 8
#: Step [rad or m] of the central differences through a coupled mechanism's closure.
FD_STEP = 1e-6


@dataclass(frozen=True, eq=False)
class TorqueEnvelope:
    """Peak holding efforts over the joint ranges (see :func:`torque_envelope`)."""

    joint_names: tuple[str, ...]
    """The rows' names: the joints, or the actuators (``per``) under the field every reader
    of an envelope takes them from."""
    units: tuple[str, ...]
    """Per row: ``"N m"`` (revolute, helical) or ``"N"`` (prismatic); an actuator's force
    or torque."""
    max_abs: Array
    """The largest ``|tau_i|`` found over the ranges, float64 (n,)."""
    argmax_q: Array
    """float64 (n, n): row ``i`` is the pose where joint ``i``'s peak occurs."""
    peak: Array
    """The signed effort ``tau_i(argmax_q[i])``, float64 (n,)."""
    lower: Array
    """The lower ends of the ranges searched, float64 (n,) (unlimited revolute joints: one
    turn)."""
    upper: Array
    """The upper ends of the ranges searched, float64 (n,)."""
    n_samples: int
    """Random poses drawn before the local search."""
    per: str = "joint"
    """``"joint"``: a row per joint; ``"actuator"``: a row per actuator."""
    coordinates: tuple[str, ...] = ()
    """The joints of ``q``, the columns of ``argmax_q`` (``joint_names`` for a joint
    envelope of an open tree; a coupled model's independent joints)."""

    @property
    def names(self) -> tuple[str, ...]:
        """The rows' names: joints, or actuators (``per``)."""
        return self.joint_names


def _units(model: Model) -> tuple[str, ...]:
    return effort_units(model.joint_type)


#: Most random poses one envelope draws; they are evaluated ``SAMPLE_CHUNK`` poses at a
#: time, so that memory stays bounded whatever the count.
MAX_SAMPLES = 100_000_000
SAMPLE_CHUNK = 65_536


@dataclass(frozen=True)
class _Box:
    """What every phase of the search shares: the model, the ranges (n,) each, gravity in
    the base frame (3,) and the body centroids with the payload (n, 4); for actuators of
    an open tree ``weights`` (m, n), the actuator forces ``f = W tau`` (``W = (R^T)^+``,
    :func:`.actuation.actuator_efforts`); for a coupled mechanism ``measure``, its efforts
    or actuator forces (k, m) at poses (k, n), NaN where the loops cannot close."""

    model: Any
    lower: Array
    upper: Array
    g0: Array
    body: Array
    weights: Array | None = None
    measure: Callable[[Array], Array] | None = None
    count: int = 0  # the rows of ``measure``

    @property
    def rows(self) -> int:
        """The rows searched: the joints, or the actuators (``weights`` or ``measure``)."""
        if self.measure is not None:
            return self.count
        return len(self.lower) if self.weights is None else len(self.weights)

    def values(self, q: Array) -> Array:
        """The rows' efforts (..., m) at poses ``q`` (..., n)."""
        if self.measure is not None:
            return self.measure(q.reshape(-1, q.shape[-1])).reshape(*q.shape[:-1], -1)
        tau = _efforts(self.model, q, self.g0, self.body)
        return tau if self.weights is None else tau @ self.weights.T

    def values_and_jacobian(self, q: Array) -> tuple[Array, Array]:
        """The rows' efforts (k, m) and their derivatives (k, m, n) at poses ``q`` (k, n):
        analytic on an open tree, central differences (step ``FD_STEP``) through a coupled
        mechanism's closure (0 where a neighbour does not close)."""
        if self.measure is None:
            tau, jac = torques_and_jacobian(self.model, q, self.g0, self.body)
            if self.weights is None:
                return tau, jac
            out: Array = np.einsum("mn,knj->kmj", self.weights, jac)
            return tau @ self.weights.T, out
        k, n = q.shape
        step = FD_STEP * np.eye(n)
        around = np.concatenate([q[:, None] + step, q[:, None] - step], axis=1)  # (k, 2n, n)
        f = self.measure(np.concatenate([q, around.reshape(-1, n)]))
        value, ahead, behind = (
            f[:k],
            f[k:].reshape(k, 2, n, -1)[:, 0],
            f[k:].reshape(k, 2, n, -1)[:, 1],
        )
        jac = np.nan_to_num(np.swapaxes(ahead - behind, 1, 2) / (2 * FD_STEP))
        return value, jac


def _best_samples(
    box: _Box,
    rng: np.random.Generator,
    count: int,
    report: Callable[[float], None] = lambda fraction: None,
) -> tuple[Array, NDArray[np.int64]]:
    """``count`` uniform random poses, drawn and evaluated in chunks, and for each joint
    the indices of the ``STARTS_PER_JOINT`` with the largest ``|tau_i|``: the kept poses
    (m, n) and the indices (starts, n) into them, best first. The draws are the same as
    one ``rng.random((count, n))``."""
    lower, upper = box.lower, box.upper
    n = len(lower)
    kept = np.empty((0, n))
    kept_abs = np.empty((0, box.rows))
    for start in range(0, count, SAMPLE_CHUNK):
        report(0.5 * start / count)
        rows = min(SAMPLE_CHUNK, count - start)
        chunk = lower + rng.random((rows, n)) * (upper - lower)
        magnitude = _magnitude(box.values(chunk))
        pool = np.concatenate([kept, chunk])
        pool_abs = np.concatenate([kept_abs, magnitude])
        top = np.argsort(-pool_abs, axis=0, kind="stable")[: min(STARTS_PER_JOINT, len(pool))]
        chosen = np.unique(top)  # the poses any joint keeps
        kept, kept_abs = pool[chosen], pool_abs[chosen]
    best = np.argsort(-kept_abs, axis=0, kind="stable")[: min(STARTS_PER_JOINT, len(kept))]
    return kept, best


def _ascend(box: _Box, q: Array, rows: NDArray[np.int64]) -> tuple[Array, Array, Array]:
    """Bounded ascent on ``|tau_rows|`` from the poses ``q`` (k, n), all starts at once.

    The spectral projected gradient method (Birgin, Martinez and Raydan) in coordinates
    scaled to the range box: the direction is the step along the gradient, of the
    Barzilai-Borwein length (the secant estimate of the inverse curvature), clipped to
    the box. A trial is accepted when it is no lower than the lowest of the last
    ``MEMORY`` objectives of its start, else its step is halved; that non-monotone rule
    is what lets the secant lengths work. The best pose each start visits is kept apart,
    so the result never drops below the starting samples. Starts whose step has vanished
    leave the batch.

    Rejected: a fixed, self-adapting step (ten times more iterations on a 44-joint
    humanoid for the same peaks), and a diagonal Newton step with the analytic curvature
    along each joint (no faster: the slow directions couple several joints).

    Returns the best poses, their objectives and signed efforts.
    """
    lower, upper = box.lower, box.upper
    span = upper - lower
    k = np.arange(len(rows))

    def evaluate(x: Array, r: NDArray[np.int64]) -> tuple[Array, Array]:
        """``|tau_r|`` and its gradient at ``x``, in box coordinates."""
        tau, jac = box.values_and_jacobian(lower + x * span)
        i = np.arange(len(r))
        sign = np.where(tau[i, r] < 0, -1.0, 1.0)
        return _magnitude(tau[i, r]), sign[:, None] * jac[i, r, :] * span

    x = np.where(span > 0, (q - lower) / np.where(span > 0, span, 1.0), 0.0)
    value, grad = evaluate(x, rows)
    best_x, best_value = x.copy(), value.copy()
    recent = np.repeat(value[:, None], MEMORY, axis=1)
    # the first step moves the furthest coordinate by a twentieth of its range
    alpha = 0.05 / np.maximum(np.abs(grad).max(axis=1, initial=0.0), 1e-300)
    direction = np.clip(x + alpha[:, None] * grad, 0.0, 1.0) - x
    lam = np.ones(len(rows))
    live = np.abs(direction).max(axis=1, initial=0.0) > 1e-13
    for it in range(ITERATIONS):
        idx = k[live]
        if len(idx) == 0:
            break
        trial = x[idx] + lam[idx, None] * direction[idx]
        t_value, t_grad = evaluate(trial, rows[idx])
        slope = np.einsum("ij,ij->i", grad[idx], direction[idx])  # >= 0: an ascent direction
        accept = t_value >= recent[idx].min(axis=1) + 1e-4 * lam[idx] * slope
        lam[idx[~accept]] *= 0.5  # a refused trial halves the step, same direction
        up = idx[accept]
        s = trial[accept] - x[up]
        y = t_grad[accept] - grad[up]
        curvature = -np.einsum("ij,ij->i", s, y)  # > 0 where |tau| bends down
        secant = np.einsum("ij,ij->i", s, s) / np.where(curvature > 0, curvature, 1e-300)
        alpha[up] = np.clip(secant, 1e-12, 1e12)
        x[up], value[up], grad[up] = trial[accept], t_value[accept], t_grad[accept]
        recent[up, it % MEMORY] = value[up]
        gain = up[value[up] > best_value[up]]
        best_x[gain], best_value[gain] = x[gain], value[gain]
        direction[up] = np.clip(x[up] + alpha[up, None] * grad[up], 0.0, 1.0) - x[up]
        lam[up] = 1.0
        step = lam[idx, None] * direction[idx]
        live[idx[np.abs(step).max(axis=1, initial=0.0) <= 1e-13]] = False
    q_best = lower + best_x * span
    tau = box.values(q_best)
    return q_best, best_value, tau[k, rows]


def _magnitude(values: Array) -> Array:
    """``|values|``, with -inf where a value is NaN (a pose where the loops cannot close:
    never a peak)."""
    out: Array = np.where(np.isnan(values), -np.inf, np.abs(values))
    return out


def _efforts(model: Model, q: Array, g0: Array, body: Array) -> Array:
    """Efforts (..., n) of checked inputs: the reference passes, without the Jacobian."""
    b = joint_transforms(model, q)
    return efforts_from(
        model, accumulate_centroids(model, b, body), propagate_gravity(model, b, g0)
    )


def _jump(box: _Box, q: Array, rows: NDArray[np.int64]) -> tuple[Array, Array]:
    """The best move of one joint for each start: poses (k, n) and their ``|tau_rows|``.

    Along one revolute joint ``j`` an effort is exactly a sinusoid,
    ``tau(q_j) = a + A cos(q_j - phi)``: the value and derivative at ``q_j`` and the value
    at ``q_j + pi`` fix it, and its largest magnitude over ``[lower_j, upper_j]`` is at a
    crest, a trough or a limit. Along a prismatic joint it is linear: a limit. This finds
    the other peaks a local ascent cannot see (a limit beyond a trough, say), one
    evaluation per joint. Helical joints (sinusoid plus slope) are left to the ascent.
    """
    model, lower, upper = box.model, box.lower, box.upper
    k, n = q.shape
    i = np.arange(k)
    tau, jac = box.values_and_jacobian(q)
    f0 = tau[i, rows]
    if box.measure is not None:  # through a closure an effort is no sinusoid: no hops
        return q.copy(), _magnitude(f0)
    slope = jac[i, rows, :]  # (k, n)
    half_turn = np.repeat(q[:, None, :], n, axis=1) + np.pi * np.eye(n)
    f_pi = box.values(half_turn)[i, :, rows]  # (k, n): tau_rows at q + pi e_j
    mean = 0.5 * (f0[:, None] + f_pi)
    cos_part = 0.5 * (f0[:, None] - f_pi)  # A cos(q_j - phi)
    amp = np.hypot(cos_part, slope)
    phi = q - np.arctan2(-slope, cos_part)
    candidates = [np.broadcast_to(lower, q.shape), np.broadcast_to(upper, q.shape)]
    for offset in (0.0, np.pi):  # crests and troughs
        first = phi + offset + 2 * np.pi * np.ceil((lower - phi - offset) / (2 * np.pi))
        candidates.append(np.where(first <= upper, first, lower))
    best_q = q.copy()
    best_value = np.abs(f0)
    turns = model.joint_type != JOINT_PRISMATIC
    usable = model.joint_type != JOINT_HELICAL
    for c in candidates:
        along = np.where(turns, mean + amp * np.cos(c - phi), f0[:, None] + slope * (c - q))
        value = np.where(usable, np.abs(along), -np.inf)
        j = np.argmax(value, axis=1)
        better = value[i, j] > best_value
        best_value = np.where(better, value[i, j], best_value)
        best_q[better] = q[better]
        best_q[i[better], j[better]] = c[i[better], j[better]]
    return best_q, best_value


def _box(
    model: Any, per: str, payload: Any, joint_limits: Any, gravity: Any, base_orientation: Any
) -> tuple[_Box, tuple[str, ...], tuple[str, ...]]:
    """The search's box for rows ``per`` joint or actuator, their names and units."""
    tree = model.tree if isinstance(model, CoupledModel) else model
    if per not in ("joint", "actuator"):
        raise InputError(f'per must be "joint" or "actuator", got {per!r}')
    if per == "actuator" and not tree.actuators:
        raise InputError(
            f"model {tree.name!r} has no actuators (an MJCF <actuator> with a joint or fixed "
            'tendon transmission): its envelope is per="joint"'
        )
    g0 = checked_base_gravity(model_gravity(tree, gravity), base_orientation)
    body = payload_bodies(tree, payload)
    lower, upper = search_limits(model, joint_limits)
    names, units = model.joint_names, effort_units(model.joint_type)
    if per == "actuator":
        names = tuple(a.name for a in tree.actuators)
        units = actuator_units(tree)
    if isinstance(model, CoupledModel):
        pose = {"payload": payload, "gravity": gravity, "base_orientation": base_orientation}
        return (
            _Box(
                model,
                lower,
                upper,
                g0,
                body,
                None,
                _measure(model, per, pose, len(names)),
                len(names),
            ),
            names,
            units,
        )
    weights = None
    if per == "actuator":
        weights = np.linalg.pinv(moment_matrix(tree.joint_names, tree.actuators).T)
    return _Box(model, lower, upper, g0, body, weights), names, units


def _measure(
    model: CoupledModel, per: str, pose: dict[str, Any], count: int
) -> Callable[[Array], Array]:
    """A coupled mechanism's efforts or actuator forces (k, m) at poses (k, n): NaN rows
    where the loops cannot close (:meth:`~dqgravity.CoupledModel.closes`)."""

    def f(q: Array) -> Array:
        with warnings.catch_warnings():  # an under-actuated pose: said once, at the peaks
            warnings.simplefilter("ignore", ActuationWarning)
            if per == "actuator":
                return actuator_efforts(model, q, **pose)
            return model.gravity_torques(q, **pose)

    def measure(q: Array) -> Array:
        try:
            return f(q)
        except InputError:
            out = np.full((len(q), count), np.nan)
            ok = model.closes(q)
            if ok.any():
                out[ok] = f(q[ok])
            return out

    return measure


def torque_envelope(
    model: Model | CoupledModel,
    *,
    payload: Any = None,
    joint_limits: Any = None,
    n_samples: int = 2000,
    seed: int | None = None,
    gravity: ArrayLike = DEFAULT_GRAVITY,
    base_orientation: ArrayLike = DEFAULT_BASE_ORIENTATION,
    progress: Callable[[float], None] | None = None,
    per: str = "joint",
) -> TorqueEnvelope:
    """Peak holding effort of every joint (or actuator) over the joint ranges, for motor
    sizing.

    Returns a :class:`TorqueEnvelope` with ``max_abs`` (m,), the largest ``|tau_i|``
    found, and ``argmax_q`` (m, n), row ``i`` the pose where row ``i``'s peak occurs.
    ``n_samples`` uniform random poses (``seed`` for a repeatable draw) are evaluated in
    one batch; from the ``STARTS_PER_JOINT`` best of them for each row, bounded
    gradient ascent with the analytic Jacobian climbs to a local peak, and up to
    ``JUMPS`` rounds of closed-form one-joint hops (``_jump``) move to a higher peak
    where one exists, each followed by another ascent (see the module docstring). Never
    below the best sample. ``joint_limits`` ((n, 2) or ``{joint: (lower, upper)}``)
    overrides the model's limits; ranges follow :func:`.limits.search_limits` (one turn
    for an unlimited revolute joint; an unlimited prismatic joint needs ``joint_limits``).
    Arguments ``payload``, ``gravity``, ``base_orientation`` as for
    :func:`dqgravity.Model.gravity_torques`; ``progress``, if given, is called with the
    fraction done (0 to 1) as the search goes (the command line draws a bar with it).

    ``per="actuator"`` (a model with actuators: MJCF ``<actuator>``) makes each row an
    actuator: the force or torque it must apply, :func:`dqgravity.actuator_efforts`
    (``f = (R^T)^+ tau``, a fixed combination of the joints' efforts on an open tree,
    whose analytic Jacobian the ascent climbs). A :class:`~dqgravity.CoupledModel`
    (``load(path, couplings=True)``) is searched over its independent joints, per joint
    or per actuator, with central differences through its couplings and loops (no hops;
    poses where the loops cannot close are skipped). When the actuators cannot hold a
    peak's pose an :class:`~dqgravity.ActuationWarning` says so once.
    """
    refuse_ball_joints(model, "torque_envelope")
    if isinstance(n_samples, bool) or not isinstance(n_samples, (int, np.integer)):
        raise InputError(f"n_samples must be an integer, got {n_samples!r}")
    if n_samples < 1:
        raise InputError(f"n_samples must be >= 1, got {n_samples}")
    if n_samples > MAX_SAMPLES:
        raise InputError(
            f"n_samples is {n_samples:,}, more than the {MAX_SAMPLES:,} the envelope draws "
            "(a few thousand find the peaks; the ascent does the rest)"
        )
    if model.n == 0:
        raise InputError(f"model {model.name!r} has no movable joint: it has no envelope")
    box, names, units = _box(model, per, payload, joint_limits, gravity, base_orientation)
    lower, upper = box.lower, box.upper
    m = len(names)
    rng = np.random.default_rng(seed)
    report = progress if progress is not None else (lambda fraction: None)
    samples, best = _best_samples(box, rng, int(n_samples), report)
    starts = best.shape[0]
    rows = np.repeat(np.arange(m), starts)
    q, value, signed = _ascend(box, samples[best.T.reshape(-1)], rows)
    # hop to a better peak along one joint where there is one, and climb again from there
    report(0.6)
    for round_ in range(JUMPS if box.measure is None else 0):
        report(0.6 + 0.4 * round_ / JUMPS)
        hop_q, predicted = _jump(box, q, rows)
        hop = np.flatnonzero(predicted > value * (1 + 1e-6) + 1e-12)
        if len(hop) == 0:
            break
        new_q, new_value, new_signed = _ascend(box, hop_q[hop], rows[hop])
        gain = new_value > value[hop]
        keep = hop[gain]
        q[keep], value[keep], signed[keep] = new_q[gain], new_value[gain], new_signed[gain]
        if not np.any(gain):
            break

    report(1.0)
    value = value.reshape(m, starts)
    pick = np.argmax(value, axis=1)
    chosen = np.arange(m) * starts + pick
    if per == "actuator":  # warns once when the actuators cannot hold a peak's pose
        actuator_efforts(
            model, q[chosen], payload=payload, gravity=gravity, base_orientation=base_orientation
        )
    return TorqueEnvelope(
        joint_names=names,
        units=units,
        max_abs=value[np.arange(m), pick],
        argmax_q=q[chosen],
        peak=signed[chosen],
        lower=lower,
        upper=upper,
        n_samples=int(n_samples),
        per=per,
        coordinates=model.joint_names,
    )
