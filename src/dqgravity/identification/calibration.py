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

A load of known mass whose centre of mass ``c`` is not known adds ``Y_m(q) m`` to the
known efforts and its first moment ``m c`` to the unknowns, three columns after the base
parameters' on the rows it is mounted on (:mod:`.known_payload`).

With ``dynamics="fit"`` ``tau`` is the inverse dynamics of the links' ten inertial
parameters and the joints' armatures, ``Y_e(q, qd, qdd) theta_e`` (:mod:`.dynamic`), and
``beta`` are its base parameters: the same linear problem with other columns, and the
corrected model the physically consistent link inertias (every link's pseudo-inertia
positive definite) and armatures (``>= 0``) nearest the prior (:mod:`.inertial`). It needs
``qd`` and ``qdd``.

The stages of :func:`calibrate`, each a function of the values the one before returns:

1. :func:`prepare`: the inputs checked and the poses reduced (:mod:`.reduced`);
2. :func:`asked_for`: the drive parameters asked for that the inputs can give (a
   :class:`FittedSet`);
3. :func:`drop_free`: the linear problem above (:func:`linear_problem`), solved while
   giving up the parameters the data leave free;
4. :func:`refine`: from that solution, the fit in signal units (:mod:`.drives`), which
   keeps weakly determined gains at their prior;
5. :func:`report`: the corrected model, the warnings, the :class:`Calibration`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import replace
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike

from .._errors import InputError
from .._typing import Array, IntArray
from ..model.configuration import refuse_ball_joints
from ..model.coupled import require_tree
from ..model.defaults import DEFAULT_BASE_ORIENTATION, DEFAULT_GRAVITY, model_gravity
from ..model.validate import (
    as_float_array,
    check_base_orientation,
    check_gravity,
    payload_value,
)
from ..reference.gravity import checked_base_gravity
from .calibrated import Calibration, LinkChange
from .consistent import COM_BOX
from .drives import WEAK_GAIN as WEAK_GAIN
from .drives import Refined, refine
from .dynamic import (
    States,
    dynamic_features,
    dynamic_structure,
    parameters_per_row,
    payload_parameters,
)
from .holding import REST_SPEED, rest_kinds
from .known_payload import (
    PASSES,
    check_determined,
    fold_inertia,
    known_payload_of,
    load_features,
    next_com,
    unsettled,
    with_known,
    with_loads,
)
from .leastsq import (
    IdentificationError,
    _check_like,
    _check_samples,
    _check_weights,
)
from .linear import drop_free
from .problem import Problem, asked_for
from .reduced import (
    Features,
    check_size,
    gravity_features,
    memory_named,
    reduce_samples,
)
from .report import report as report
from .robot import _structure
from .trust import gain_prior

if TYPE_CHECKING:
    from ..model.model import Model

__all__ = ["Calibration", "LinkChange", "calibrate"]


# -- the fit -----------------------------------------------------------------------------
#: The ways of treating the motion's efforts (``calibrate(dynamics=...)``).
DYNAMICS_MODES = ("prior", "none", "fit")


def _dynamics_mode(dynamics: str | None, qd: Array | None, qdd: Array | None) -> str:
    """``dynamics`` checked against the inputs, its default filled in."""
    if dynamics is None:
        return "none" if qdd is None else "prior"
    if dynamics not in DYNAMICS_MODES:
        raise InputError(
            f"dynamics must be one of {', '.join(map(repr, DYNAMICS_MODES))}, got {dynamics!r}"
        )
    if dynamics != "none" and (qd is None or qdd is None):
        missing = " and ".join(name for name, v in (("qd", qd), ("qdd", qdd)) if v is None)
        raise InputError(
            f"dynamics={dynamics!r} needs the velocities and accelerations; {missing} not given "
            "(dqgravity.differentiate_log makes them from a log's times and positions)"
        )
    return dynamics


def motion_efforts(
    robot: Model, states: States, pose: Mapping[str, Any], known_payload: Any, mounted: Array
) -> tuple[Array, Array]:
    """The motion's efforts (K, n) of ``robot``'s own inertias (inverse dynamics minus
    gravity) at ``pose`` (``gravity``, ``base_orientation``), and those the known payload
    adds on the rows it is mounted on (K, n): a known effort of the payload like its
    weight, which fixes the gains' scale as its weight does (as ``dynamics="fit"`` counts
    it)."""
    q, qd, qdd = states
    out: Array = robot.inverse_dynamics(q, qd, qdd, **pose) - robot.gravity_torques(q, **pose)
    added = np.zeros_like(out)
    rows = np.flatnonzero(mounted)
    if known_payload is not None and len(rows):
        loaded = {**pose, "payload": known_payload}
        added[rows] = (
            robot.inverse_dynamics(q[rows], qd[rows], qdd[rows], **loaded)
            - robot.gravity_torques(q[rows], **loaded)
            - out[rows]
        )
    return out, added


def _payload_centroids(robot: Model, payload: Any) -> list[tuple[int, Array]]:
    """The known loads as (link index, compact centroid (4,)), from the one payload value."""
    value = payload_value(robot, payload, "known_payload")
    entries = () if value is None else value.entries
    return [(index, np.asarray(c.as_compact(), dtype=float)) for _, index, c in entries]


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


@memory_named
def calibrate(
    robot: Model,
    q: ArrayLike,
    signal: ArrayLike,
    *,
    qd: ArrayLike | None = None,
    qdd: ArrayLike | None = None,
    dynamics: str | None = None,
    known_payload: Mapping[str, Any] | None = None,
    payload_mounted: ArrayLike | None = None,
    gains: bool | ArrayLike | Mapping[str, float] = True,
    offsets: bool = True,
    friction: bool = True,
    weights: ArrayLike | None = None,
    gravity: ArrayLike = DEFAULT_GRAVITY,
    base_orientation: ArrayLike = DEFAULT_BASE_ORIENTATION,
    com_box: float = COM_BOX,
    rest_speed: float = REST_SPEED,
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
    qdd : array (K, n), optional
        Joint accelerations at the samples (with ``qd``; :func:`dqgravity.differentiate_log`
        makes both from a log's positions). They let the fit see a moving robot.
    dynamics : {"prior", "none", "fit"}, optional
        What is done with the motion's efforts (inertia, Coriolis and centrifugal efforts,
        armature): ``"prior"`` (the default with ``qdd``) subtracts those of the prior
        model's inertias before the fit (a known effort, like a known payload's), so that
        the centroids are fitted to gravity alone; ``"none"`` (the default without
        ``qdd``) fits the signals as efforts of a robot at rest; ``"fit"`` identifies the
        link inertias and armatures too, physically consistent (module docstring).
    known_payload : {link: Centroid or mass}, optional
        A load of known mass and centre of mass (in the link's frame), or a number: a
        known mass [kg] whose centre of mass is fitted too (:mod:`.known_payload`;
        ``Calibration.payload``, ``payload_com_std``). Either fixes the gains' scale.
    payload_mounted : array (K,) of 0/1, optional
        Where the known payload was mounted; default: on every row (which fixes no gain:
        mount it on some rows only).
    gains : bool, array (n,) or {joint: value}
        Fit the gains (``True``; prior 1), keep them at 1 (``False``: efforts) or fit them
        from priors (``{joint: value}``: some joints', the others 1); see :mod:`.trust`
        for a gain far from its prior and for signals of unknown unit (masses withheld).
    offsets, friction : bool
        Fit signal offsets, and Coulomb, viscous and static friction (all >= 0).
    weights : array broadcastable to (K, n), optional
        Relative weights (inverse variances) of the efforts.
    gravity, base_orientation
        As in :meth:`Model.gravity_torques`.
    com_box : float
        Half-width [m] of the box around each prior centre of mass the corrected one stays
        in (:mod:`dqgravity.identification.consistent`).
    rest_speed : float
        Below it [rad/s or m/s] a joint holds its static friction (:mod:`.holding`).

    Raises
    ------
    IdentificationError
        When the poses do not determine the base parameters of the link centroids, or
        the centre of mass of a load of known mass only (mounted on every row or on none,
        or on a link no effort of which depends on where a load sits).
    InputError
        For bad shapes, non-finite values, unknown links, a known mass that is not
        finite and positive; for a robot whose reduced
        problem exceeds :data:`~dqgravity.identification.reduced.MAX_REDUCED_BYTES`, and
        when memory runs out (the message names the sizes).

    Notes
    -----
    The poses are taken a chunk at a time and reduced to a small triangular factor per
    joint (:mod:`dqgravity.identification.reduced`), so that memory does not grow with the
    number of poses beyond the inputs themselves: ``dqgravity calibrate`` of a million
    poses of a UR5 peaks at 0.33 GB (``benchmarks/bench_calibration_scale.py``).
    The stages (module docstring): :func:`prepare`, :func:`asked_for`,
    :func:`drop_free` (on :func:`linear_problem`), :func:`refine`, :func:`report`.
    """
    refuse_ball_joints(robot, "calibrate")
    problem = prepare(
        robot,
        q,
        signal,
        qd=qd,
        qdd=qdd,
        dynamics=dynamics,
        known_payload=known_payload,
        payload_mounted=payload_mounted,
        gains=gains,
        offsets=offsets,
        friction=friction,
        weights=weights,
        gravity=gravity,
        base_orientation=base_orientation,
        com_box=com_box,
        rest_speed=rest_speed,
    )
    return _fit_passes(problem)


def _fit_passes(problem: Problem) -> Calibration:
    """:func:`asked_for`, :func:`drop_free`, :func:`refine` and :func:`report` on a
    prepared problem; with loads of known mass only in motion, :func:`refine` again (the
    same parameters, from the pass before's solution) with their rotational inertia taken
    from the centres of mass of the pass before, until those move less than
    ``COM_TOLERANCE`` (:mod:`.known_payload`)."""
    asked = asked_for(problem)
    fitted, linear, dropped = drop_free(problem, asked.fitted)
    start = linear.start(problem.prior_gain)
    refined = refine(problem, fitted.with_gains(asked.unloaded), start, asked.unloaded)
    given_up = dict(refined.undetermined)
    com = _next_com(problem, refined)
    for _ in range(PASSES - 1):  # from the pass before: the same parameters, near the optimum
        if com is None:
            break
        problem = _refolded(problem, com)
        fit = refined.fit
        start = {"beta": fit.beta, "gain": fit.gain, "coulomb": fit.coulomb}
        start |= {"viscous": fit.viscous, "offset": fit.offset}
        refined = refine(problem, refined.fitted, start, asked.unloaded)
        given_up.update(refined.undetermined)
        com = _next_com(problem, refined)
    notes = asked.notes + (() if com is None else (unsettled(problem.loads, com),))
    undetermined = {**asked.undetermined, **dropped, **given_up}
    return report(problem, refined, undetermined, notes, start=fitted)


def _refolded(problem: Problem, com: Array) -> Problem:
    """``problem`` with the rotational inertia of the loads of known mass only taken from
    the centres of mass ``com`` (u, 3) (:func:`.known_payload.fold_inertia`)."""
    assert problem.unfolded is not None
    loads = problem.loads.with_com(com)
    return replace(problem, data=fold_inertia(problem.unfolded, loads), loads=loads)


def _next_com(problem: Problem, refined: Refined) -> Array | None:
    """:func:`.known_payload.next_com` of a fit; None without loads in motion."""
    r = problem.data.r - problem.loads.unknowns
    return None if problem.unfolded is None else next_com(problem.loads, refined.fit.beta[r:])


# -- the inputs ------------------------------------------------------------------------------
def prepare(
    robot: Model,
    q: ArrayLike,
    signal: ArrayLike,
    *,
    qd: ArrayLike | None,
    qdd: ArrayLike | None = None,
    dynamics: str | None = None,
    known_payload: Mapping[str, Any] | None,
    payload_mounted: ArrayLike | None,
    gains: bool | ArrayLike | Mapping[str, float],
    offsets: bool,
    friction: bool,
    weights: ArrayLike | None,
    gravity: ArrayLike,
    base_orientation: ArrayLike,
    com_box: float,
    rest_speed: float = REST_SPEED,
) -> Problem:
    """The arguments of :func:`calibrate` checked, and the poses reduced a chunk at a time.

    Raises the :class:`InputError` or :class:`IdentificationError` that :func:`calibrate`
    documents for bad inputs and for a robot no effort of which depends on a centroid.
    """
    require_tree(robot, "calibrate")
    qa, sa = _check_samples(robot, q, signal, "signal")
    k_rows = qa.shape[0]
    qda = None if qd is None else _check_like(robot, qd, "qd", qa.shape)
    qdda = None if qdd is None else _check_like(robot, qdd, "qdd", qa.shape)
    mode = _dynamics_mode(dynamics, qda, qdda)
    w = _check_weights(weights, sa.shape)
    if not (isinstance(com_box, (int, float)) and 0.0 < float(com_box) < math.inf):
        raise InputError(f"com_box must be a positive length in metres, got {com_box!r}")
    g_world = model_gravity(robot, gravity)
    g0 = checked_base_gravity(g_world, base_orientation)
    if mode == "fit":
        structure = dynamic_structure(robot, g_world, base_orientation)
    else:
        structure = _structure(robot, g0)
    r = len(structure.columns)
    if r == 0:
        raise IdentificationError(
            "no joint effort depends on any link centroid", undetermined=("all",)
        )
    mounted = _mounted(payload_mounted, k_rows, known_payload is not None)
    prior_gain, fit_gains, prior_given = gain_prior(gains, tuple(robot.joint_names))
    pose = {"gravity": g_world, "base_orientation": base_orientation}
    known = known_payload_of(robot, known_payload)
    moving = mode != "none" and bool(known.links)
    check_determined(robot, known, g0, pose, moving, mounted)
    # the loads' first moments, and in motion their rotational inertias (folded below)
    size = r + known.unknowns * (3 if moving else 1)
    features, motion, chunk = _features(
        robot, mode, structure, size, known, (qa, qda, qdda), g_world, base_orientation, mounted
    )
    rest: IntArray | None = None
    rest_notes: tuple[str, ...] = ()
    if friction:
        rest, rest_notes = rest_kinds(qda, qa.shape, rest_speed, tuple(robot.joint_names))
    unfolded = reduce_samples(features, size, sa, qda, w, chunk, known=motion, rest=rest)
    data = fold_inertia(unfolded, known) if moving else unfolded
    return Problem(
        robot=robot,
        data=data,
        structure=structure,
        prior_gain=prior_gain,
        fit_gains=fit_gains,
        offsets=offsets,
        friction=friction,
        has_velocities=qda is not None,
        mounted=mounted,
        weighted=w is not None,
        com_box=float(com_box),
        dynamics=mode,
        gravity=check_gravity(g_world),
        base_orientation=check_base_orientation(base_orientation),
        loads=known,
        unfolded=unfolded if moving else None,
        prior_given=prior_given,
        rest_speed=float(rest_speed),
        rest_notes=rest_notes,
    )


def _features(
    robot: Model,
    mode: str,
    structure: Any,
    size: int,
    known: Any,
    states: tuple[Array, Array | None, Array | None],
    g_world: Array,
    base_orientation: Any,
    mounted: Array,
) -> tuple[Features, Array | None, int]:
    """The features of the rows (:mod:`.reduced`) for ``mode``, the motion's efforts taken
    off as known (``"prior"``), and the poses per chunk."""
    qa, qda, qdda = states
    n = robot.n
    g0 = checked_base_gravity(g_world, base_orientation)
    pose = {"gravity": g_world, "base_orientation": base_orientation}
    moving = mode != "none" and bool(known.links)
    motion = None
    in_motion = None if qda is None or qdda is None else States(qa, qda, qdda)
    if mode == "fit":
        assert in_motion is not None
        chunk = check_size(robot, size, size + 4 * n, per_row=parameters_per_row(robot))
        whole = payload_parameters(robot, known.whole)
        features = dynamic_features(robot, in_motion, pose, structure.columns, whole, mounted)
    else:
        chunk = check_size(robot, size, size + 4 * n)
        loads = _payload_centroids(robot, known.whole)
        features = gravity_features(robot, qa, g0, structure.columns, loads, mounted)
    if mode == "prior":
        assert in_motion is not None
        motion, added = motion_efforts(robot, in_motion, pose, known.whole, mounted)
        features = with_known(features, added)
    if known.links:
        rates = (qda, qdda) if moving else (None, None)
        features = with_loads(features, load_features(robot, known, qa, *rates, g0, pose, mounted))
    return features, motion, chunk
