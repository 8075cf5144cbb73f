"""Calibration of a real robot: link centroids, drive gains, offsets and friction together.

The signal a drive reports for joint ``i`` (a motor current, a raw register, a torque
sensor's reading) at pose ``q`` and velocity ``qd`` is modelled as

    s_i = (tau_i(q; theta, P) + c_i sign(qd_i) + v_i qd_i) / g_i + o_i

with ``tau(q; theta, P)`` the gravity efforts of the link centroids ``theta`` (through the
base parameters ``beta``, :func:`identify_robot`) and of a known payload ``P`` where it is
mounted, ``g_i`` the drive gain [N m or N per unit of signal], ``o_i`` the offset [signal
units], ``c_i`` the Coulomb friction [N m or N] and ``v_i`` the viscous friction [N m s/rad
or N s/m]. Multiplied through by ``g_i`` and with ``b_i = g_i o_i``, every unknown enters
linearly:

    Y_1(q) beta + c_i sign(qd_i) + v_i qd_i + b_i - g_i s_i = -Y_P(q) P     (rows with P)

one least-squares problem over all joints and poses (residuals in effort units). Without a
known payload the right side is zero and the problem is homogeneous: nothing fixes the
scale, so the gains keep their prior values. A gain is also kept when the payload exerts no
effort on its joint (a first axis along gravity); then the data give only ``c_i / g_i``,
``v_i / g_i`` and ``o_i``, and the friction of that joint is expressed with the prior gain.
Coulomb friction needs velocities of both signs (else it acts like the offset), viscous
friction varied speeds.

The corrected model is the physically consistent one nearest the prior that reproduces
``beta`` (:mod:`.consistent`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import replace
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike

from .._errors import InputError
from .._typing import Array
from ..model.defaults import DEFAULT_BASE_ORIENTATION, DEFAULT_GRAVITY, model_gravity
from ..model.joint_types import effort_units
from ..model.validate import (
    as_float_array,
    check_base_orientation,
    check_gravity,
    payload_entries,
)
from ..reference.gravity import checked_base_gravity
from . import plausibility as _checks
from .calibrated import Calibration, LinkChange
from .consistent import COM_BOX, nearest_consistent
from .drives import fit_signals
from .leastsq import (
    IdentificationError,
    _check_like,
    _check_samples,
    _check_weights,
    _fit,
    _require_dof,
)
from .reduced import ONE, SIGN, SIGNAL, SPEED, YP, check_size, memory_named, reduce_samples
from .robot import _structure

if TYPE_CHECKING:
    from ..model.model import Model

__all__ = ["Calibration", "LinkChange", "calibrate"]

#: A fitted gain whose standard error exceeds this fraction of it is kept at its prior.
WEAK_GAIN = 0.5

# Parameter kinds, in the order in which an undetermined one is given up (kept at its prior).
_GAIN, _COULOMB, _VISCOUS, _OFFSET = "gain", "coulomb", "viscous", "offset"
_KINDS = (_GAIN, _COULOMB, _VISCOUS, _OFFSET)


# -- the fit -----------------------------------------------------------------------------
def _payload_centroids(robot: Model, payload: Mapping[str, Any] | None) -> list[tuple[int, Array]]:
    """The known loads as (link index, compact centroid (4,))."""
    out: list[tuple[int, Array]] = []
    if payload is None:
        return out
    for link, c in payload_entries(payload, "known_payload"):
        index = robot.link_index(link)
        out.append((index, np.asarray(c.as_compact(), dtype=float)))
    return out


def _mounted(value: ArrayLike | None, k: int, has_payload: bool) -> Array:
    if value is None:
        return np.full(k, 1.0 if has_payload else 0.0)
    m = as_float_array(value, "payload_mounted")
    if m.shape != (k,):
        raise InputError(f"payload_mounted has shape {m.shape}, expected ({k},): one per pose")
    if not np.all((m == 0.0) | (m == 1.0)):
        bad = int(np.flatnonzero((m != 0.0) & (m != 1.0))[0])
        raise InputError(f"payload_mounted[{bad}] is {float(m[bad])!r}; expected 0/1 or False/True")
    return m


def _gain_prior(gains: bool | ArrayLike, n: int) -> tuple[Array, bool]:
    if isinstance(gains, (bool, np.bool_)):
        return np.ones(n), bool(gains)
    g = as_float_array(gains, "gains")
    if g.shape != (n,):
        raise InputError(f"gains has shape {g.shape}, expected ({n},) (a prior per joint)")
    if not np.all(np.isfinite(g)) or np.any(g == 0.0):
        raise InputError("prior gains must be finite and non-zero")
    return g, True


@memory_named
def calibrate(
    robot: Model,
    q: ArrayLike,
    signal: ArrayLike,
    *,
    qd: ArrayLike | None = None,
    known_payload: Mapping[str, Any] | None = None,
    payload_mounted: ArrayLike | None = None,
    gains: bool | ArrayLike = True,
    offsets: bool = True,
    friction: bool = True,
    weights: ArrayLike | None = None,
    gravity: ArrayLike = DEFAULT_GRAVITY,
    base_orientation: ArrayLike = DEFAULT_BASE_ORIENTATION,
    com_box: float = COM_BOX,
) -> Calibration:
    """Calibrate ``robot`` from the signals its drives report (model: module docstring).

    Parameters
    ----------
    robot : Model
        The robot's kinematics and prior link centroids (its robot file).
    q, signal : array (K, n)
        Poses [rad or m] and the drive signals there, joints in ``robot.joint_names``
        order.
    qd : array (K, n), optional
        Joint velocities at the samples; without them friction is not fitted.
    known_payload : {link: Centroid}, optional
        A load of known mass and centre of mass (in the link's frame); it fixes the scale
        of the gains.
    payload_mounted : array (K,) of 0/1, optional
        Where the known payload was mounted; default: on every row (which fixes no gain:
        mount it on some rows only).
    gains : bool or array (n,)
        Fit the drive gains (``True``; prior 1), keep them at 1 (``False``: the signal is
        an effort already), or fit them with these prior values (kept where the data do
        not determine them).
    offsets, friction : bool
        Fit signal offsets, and Coulomb and viscous friction.
    weights : array broadcastable to (K, n), optional
        Relative weights (inverse variances) of the efforts.
    gravity, base_orientation
        As in :meth:`Model.gravity_torques`.
    com_box : float
        Half-width [m] of the box around each prior centre of mass the corrected one stays
        in (:mod:`dqgravity.identification.consistent`).

    Raises
    ------
    IdentificationError
        When the poses do not determine the base parameters of the link centroids.
    InputError
        For bad shapes, non-finite values, unknown links; for a robot whose reduced
        problem exceeds :data:`~dqgravity.identification.reduced.MAX_REDUCED_BYTES`, and
        when memory runs out (the message names the sizes).

    Notes
    -----
    The poses are taken a chunk at a time and reduced to a small triangular factor per
    joint (:mod:`dqgravity.identification.reduced`), so that memory does not grow with the
    number of poses beyond the inputs themselves: ``dqgravity calibrate`` of a million
    poses of a UR5 peaks at 0.33 GB (``benchmarks/bench_calibration_scale.py``).
    """
    qa, sa = _check_samples(robot, q, signal, "signal")
    k_rows, n = qa.shape
    qda = None if qd is None else _check_like(robot, qd, "qd", qa.shape)
    w = _check_weights(weights, sa.shape)
    if not (isinstance(com_box, (int, float)) and 0.0 < float(com_box) < math.inf):
        raise InputError(f"com_box must be a positive length in metres, got {com_box!r}")
    g_world = model_gravity(robot, gravity)
    g0 = checked_base_gravity(g_world, base_orientation)
    structure = _structure(robot, g0)
    r = len(structure.columns)
    if r == 0:
        raise IdentificationError(
            "no joint effort depends on any link centroid", undetermined=("all",)
        )
    mounted = _mounted(payload_mounted, k_rows, known_payload is not None)
    loads = _payload_centroids(robot, known_payload)
    prior_gain, fit_gains = _gain_prior(gains, n)
    names = robot.joint_names
    undetermined: dict[str, str] = {}
    notes: list[str] = []
    units = effort_units(robot.joint_type)

    # the data, reduced a chunk of poses at a time to a factor per joint (.reduced)
    chunk = check_size(robot, r, r + 4 * n)
    data = reduce_samples(robot, qa, sa, qda, g0, structure.columns, loads, mounted, w, chunk)
    # columns: beta, then per joint [coulomb, viscous, offset, gain], each a feature
    feature = {
        _COULOMB: (r + SIGN, 1.0),
        _VISCOUS: (r + SPEED, 1.0),
        _OFFSET: (r + ONE, 1.0),
        _GAIN: (r + SIGNAL, -1.0),
    }
    available = {_COULOMB: qda is not None, _VISCOUS: qda is not None, _OFFSET: True, _GAIN: True}
    wanted = {_COULOMB: friction, _VISCOUS: friction, _OFFSET: offsets, _GAIN: fit_gains}
    active = {kind: np.array(wanted[kind] and available[kind]).repeat(n) for kind in _KINDS}
    if friction and qda is None:
        for j in range(n):
            undetermined[f"coulomb {names[j]!r}"] = "no velocities (qd) given"
            undetermined[f"viscous {names[j]!r}"] = "no velocities (qd) given"
    if (fit_gains and not np.any(mounted)) or (fit_gains and np.all(mounted)):
        why = (
            "no known payload: nothing in the data fixes the scale of the signals"
            if not np.any(mounted)
            else "the known payload is mounted on every row: mount it on some rows only"
        )
        notes.append(f"gains not fitted: {why}; they keep their prior values")
        for j in range(n):
            undetermined[f"gain {names[j]!r}"] = why
        active[_GAIN][:] = False
    unloaded: list[int] = []
    if fit_gains and np.any(active[_GAIN]):
        # Rows of a joint the payload exerts no effort on are homogeneous in that joint's
        # own unknowns here (g_i s_i = friction + b_i), which zero fits exactly: its gain
        # starts at the prior and is left to the fit in signal units, where the link
        # centroids seen by other joints may fix it.
        size = np.sqrt(data.payload_ms)
        unloaded = np.flatnonzero(size <= 1e-6 * float(size.max())).tolist()
        active[_GAIN][unloaded] = False
        # a joint on which no gravity effort acts at all (an axis along gravity) has none
        seen = data.seen
        for j in [j for j in unloaded if seen[j] <= 1e-9 * float(seen.max())]:
            unloaded.remove(j)
            undetermined[f"gain {names[j]!r}"] = _why(_GAIN, True)

    def columns() -> tuple[Array, list[tuple[str, int]]]:
        """The columns over the features (n, r + 5, unknowns), and their labels."""
        labels = [("beta", i) for i in range(r)]
        for kind in (_COULOMB, _VISCOUS, _OFFSET, _GAIN):
            if available[kind]:
                labels += [(kind, int(j)) for j in np.flatnonzero(active[kind])]
        maps = np.zeros((n, r + 5, len(labels)))
        maps[:, :r, :r] = np.eye(r)
        for c, (kind, j) in enumerate(labels[r:], start=r):
            row, value = feature[kind]
            maps[j, row, c] = value
        return maps, labels

    maps, labels = columns()
    if k_rows * n <= maps.shape[2]:
        raise IdentificationError(
            f"{k_rows} poses give {k_rows * n} signals, fewer than the {maps.shape[2]} unknowns "
            f"({r} base parameters of the link centroids and the drives' gains, offsets and "
            f"friction): record at least {maps.shape[2] // n + 2} poses, e.g. from "
            "dqgravity suggest-poses --calibration",
            undetermined=("all",),
        )
    while True:
        fixed = np.where(active[_GAIN], 0.0, prior_gain) if fit_gains else prior_gain
        target = np.zeros((n, r + 5))  # fixed s - y_P
        target[:, r + SIGNAL] = fixed
        target[:, r + YP] = -1.0
        rhs = data.apply(target)
        norms = np.linalg.norm(data.stack(maps, weighted=False), axis=0)
        scale = np.where(norms > 0, 1.0 / np.where(norms > 0, norms, 1.0), 0.0)
        dead = [labels[c] for c in np.flatnonzero(norms == 0.0) if labels[c][0] != "beta"]
        if dead:
            for kind, j in dead:
                active[kind][j] = False
                undetermined[f"{kind} {names[j]!r}"] = _why(kind, False)
            maps, labels = columns()
            continue
        fit = _fit(data.stack(maps), rhs, None, scale, rows=data.rows)
        if not len(fit.null):
            break
        weight = np.abs(fit.null / np.where(scale > 0, scale, 1.0))
        weight = (weight / weight.max(axis=1, keepdims=True)).max(axis=0)
        involved = [labels[c] for c in np.flatnonzero(weight > 1e-3)]
        for kind in _KINDS:
            chosen = [(kd, j) for kd, j in involved if kd == kind]
            if chosen:
                for kd, j in chosen:
                    active[kd][j] = False
                    undetermined[f"{kd} {names[j]!r}"] = _why(kd, False)
                maps, labels = columns()
                break
        else:
            raise IdentificationError(
                f"these {k_rows} poses do not determine the link centroids' base parameters "
                f"(condition number {fit.condition_number:.3g}): add varied poses, e.g. from "
                "dqgravity suggest-poses --calibration",
                undetermined=("base parameters",),
            )

    _require_dof(fit, f"unknowns ({maps.shape[2]})")
    # -- the linear solution starts the fit in signal units -----------------------------
    index = {label: c for c, label in enumerate(labels)}

    def start(kind: str, default: Array) -> Array:
        v: Array = default.copy()
        for j in range(n):
            c = index.get((kind, j))
            if c is not None:
                v[j] = fit.x[c]
        return v

    gain0 = start(_GAIN, prior_gain)
    fitted = {kind: np.array([(kind, j) in index for j in range(n)]) for kind in _KINDS}
    fitted[_GAIN][unloaded] = True
    starts = {
        "beta": fit.x[:r],
        "gain": gain0,
        "coulomb": start(_COULOMB, np.zeros(n)),
        "viscous": start(_VISCOUS, np.zeros(n)),
        "offset": start(_OFFSET, np.zeros(n)) / gain0,
    }
    free_beta: list[Array] = []  # base-parameter directions that go with a free gain
    while True:
        refined = fit_signals(data, fitted, starts)
        free_beta.append(refined.null_beta)
        # a gain the data do not fix, or know to worse than WEAK_GAIN of itself, is no
        # calibration: keep the prior
        weak = [
            j
            for j in np.flatnonzero(fitted[_GAIN]).tolist()
            if j in refined.null_gains or refined.gain_std[j] > WEAK_GAIN * abs(refined.gain[j])
        ]
        if not weak:
            break
        starts = {
            "beta": refined.beta,
            "gain": refined.gain.copy(),
            "coulomb": refined.coulomb.copy(),
            "viscous": refined.viscous.copy(),
            "offset": refined.offset.copy(),
        }
        for j in weak:
            g, std = refined.gain[j], refined.gain_std[j]
            fitted[_GAIN][j] = False
            for kind in (_COULOMB, _VISCOUS):  # what the data give is c / g: keep it
                starts[kind][j] *= prior_gain[j] / g
            starts["gain"][j] = prior_gain[j]
            if j in refined.null_gains:
                why = _why(_GAIN, j in unloaded)
            else:
                why = (
                    f"too weakly determined (estimate {g:.4g} with a standard error of "
                    f"{std:.2g}): the known payload barely loads this joint in these poses; "
                    "kept at its prior"
                )
            undetermined[f"gain {names[j]!r}"] = why
    gain = refined.gain
    # friction asked for but not determined is NaN; not asked for, it is 0
    coulomb = np.where(friction & ~fitted[_COULOMB], math.nan, refined.coulomb)
    viscous = np.where(friction & ~fitted[_VISCOUS], math.nan, refined.viscous)
    for j in range(n):
        if f"gain {names[j]!r}" in undetermined and not math.isnan(coulomb[j]):
            notes.append(
                f"the friction of joint {names[j]!r} is in units of its prior gain "
                f"{prior_gain[j]:g}, as its own gain is not determined"
            )
    residual_rms = np.sqrt(data.squares(refined.residual, weighted=False) / k_rows)
    beta, beta_std = refined.beta, refined.beta_std

    # the base parameters that trade off with a gain the data leave free are not
    # determined either: the corrected model takes them from the prior
    consistent = nearest_consistent(
        np.asarray(robot.link_centroid),
        structure.base_matrix,
        beta,
        beta_std,
        box=float(com_box),
        free_directions=np.vstack(free_beta),
    )
    corrected = replace(robot, link_centroid=consistent.theta.reshape(-1, 4))

    found: list[str] = []
    # in effort units, so that joints with different gains compare
    measured = np.zeros((n, r + 5))  # gain (s - offset), over the features
    measured[:, r + SIGNAL] = 1.0
    measured[:, r + ONE] = -refined.offset
    unit = " " + "/".join(sorted(set(units))) + ("" if w is None else " (weighted)")
    found += _checks.residual_sums_checks(
        names,
        gain**2 * data.squares(refined.residual) / data.w_max,
        gain**2 * data.squares(measured) / data.w_max,
        data.counts,
        unit,
    )
    found += _checks.few_rows(k_rows * n, refined.unknowns, k_rows)
    for j in range(n):
        if not fitted[_GAIN][j]:
            continue
        found += _checks.uncertain(
            f"the gain of joint {names[j]!r}", gain[j], refined.gain_std[j], ""
        )
        if gain[j] < 0:
            found.append(
                f"the gain of joint {names[j]!r} is negative ({gain[j]:.4g}): its signal runs "
                "against the joint (direction -1 in a motors file) or its column's sign is "
                "flipped"
            )
    if not consistent.exact:
        worst = consistent.worst
        found.append(
            "no physically consistent model (masses >= 0, centres within "
            f"{com_box:g} m of the prior's) reproduces the identified base parameters; the "
            f"nearest misses them by up to {worst:.3g} standard errors"
        )
    _checks.warn_all(found)
    return Calibration(
        model=corrected,
        prior=robot,
        gains=gain,
        offsets=refined.offset,
        coulomb=coulomb,
        viscous=viscous,
        gains_std=refined.gain_std,
        offsets_std=refined.offset_std,
        coulomb_std=refined.coulomb_std,
        viscous_std=refined.viscous_std,
        residual_rms=residual_rms,
        undetermined=undetermined,
        notes=tuple(notes),
        warnings=tuple(found),
        base_parameters=beta,
        base_std=beta_std,
        base_matrix=structure.base_matrix,
        consistent=consistent.exact,
        gravity=check_gravity(g_world),
        base_orientation=check_base_orientation(base_orientation),
        n_samples=k_rows,
        condition_number=refined.condition_number,
    )


def _why(kind: str, unloaded: bool) -> str:
    """Why the data do not determine parameter ``kind`` of a joint (``unloaded``: the known
    payload exerts no effort on it)."""
    if kind == _GAIN:
        if unloaded:
            return (
                "the known payload exerts no effort on this joint in these poses (an axis "
                "along gravity, or the load on its axis), and no link the other joints "
                "weigh fixes its scale; kept at its prior"
            )
        return "the data do not separate it from the joint's offset and friction"
    if kind == _COULOMB:
        return (
            "the velocity never changes sign (or is zero): Coulomb friction acts like the "
            "offset; move the joint both ways"
        )
    if kind == _VISCOUS:
        return "the speeds are too little varied (or zero) to tell viscous friction apart"
    return "the data do not separate the offset from gravity and friction"
