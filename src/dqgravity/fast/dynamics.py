"""The dynamics of a moving robot on the compiled C core, for NumPy arrays and lists.

:func:`inverse_dynamics` (recursive Newton-Euler), :func:`mass_matrix` (composite rigid
bodies), :func:`nonlinear_effects` and :func:`dynamics_regressor` validate their arguments
at the boundary and hand the model's dynamics plan (:func:`dynamics_plan`) to the C core
(``csrc/dynamics.c``): twists ``w + eps v`` and wrenches ``n + eps f`` in each joint frame
``O_i``, moved between frames by ``B_i = N_i J_i`` (eq. 35-36) as the gravity passes move
centroids (eq. 24, 32-33); gravity enters as the base's acceleration ``-g_0``, so that
``inverse_dynamics(q, 0, 0)`` is :func:`dqgravity.gravity_torques` (eq. 28-29). Batches
split over the CPUs with the GIL released.

These functions are the careful path. The common call, NumPy arrays of one shape with the
default pose arguments and no payload, goes from the front door (:mod:`dqgravity.calls`)
straight to the core (:data:`core_rnea`, :data:`core_crba` with the plan kept on the
model), which checks shapes, dtypes, NaN, joint limits and overflow itself and hands
anything else back to the functions here (which name the bad argument, warn about joint
limits, convert lists and broadcast ``qd`` and ``qdd`` against ``q``).
"""

from __future__ import annotations

from types import MappingProxyType
from typing import TYPE_CHECKING, Any, TypeAlias

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._errors import InputError
from .._typing import Array
from ..algebra.dual_quaternion import dqtranslation
from ..algebra.quaternion import qrotate
from ..model.configuration import refuse_ball_joints
from ..model.defaults import MODEL_POSE, pose_arguments
from ..model.joint_types import joint_rates
from ..model.payload import payload_inertias
from ..model.validate import (
    PayloadLike,
    as_float_array,
    check_batch_size,
    check_q,
)
from ..reference.gravity import model_base_gravity
from .core import THREADS as THREADS
from .core import core
from .plan import fill_joint_columns

if TYPE_CHECKING:
    from ..model.model import Model

__all__ = [
    "DYNAMICS_COLUMNS",
    "DYNAMICS_LAYOUT",
    "KEPT",
    "LINK_COLUMNS",
    "LINK_LAYOUT",
    "THREADS",
    "DynamicsPlanArrays",
    "core_crba",
    "core_rnea",
    "dynamics_plan",
    "dynamics_regressor",
    "inverse_dynamics",
    "make_dynamics_plan",
    "mass_matrix",
    "nonlinear_effects",
]

#: The columns of a dynamics plan row ``i`` (joint ``i``), by name: the one definition of
#: the layout (the C core's ``DQG_DYN_*`` offsets in ``csrc/dynamics.h`` are tested against
#: it). The first columns are those of the gravity plan (:data:`~dqgravity.fast.plan.
#: PLAN_LAYOUT`) in the order the dynamics read them; ``body`` is ``C_i = (m, h = m c)``
#: in ``O_i`` and ``inertia`` the body's rotational inertia about the origin of ``O_i``
#: (``Model.body_inertia``), both with any payload. Row ``n`` holds gravity in the base
#: frame ``g_0`` in columns 0:3. ``axis_kind`` and ``neutral_turns`` let the core leave out
#: the products by the zeros of an axis along x, y or z and of a neutral rotation that is
#: the identity (most joints of most URDFs); an axis along ``-e_k`` is stored as ``e_k``
#: with its turn and slide weights negated, the same motion subspace ``S_i = (turn u, slide
#: u)`` and the same ``B_i``. Columns 42:48 are padding (rows of 384 bytes).
DYNAMICS_LAYOUT: MappingProxyType[str, slice] = MappingProxyType(
    {
        "rn": slice(0, 4),  # r_N, the rotation of N_i
        "rnu": slice(4, 8),  # r_N u, u as a pure quaternion
        "tn": slice(8, 11),  # t_N, the translation of N_i
        "ru": slice(11, 14),  # R(r_N) u, the axis in the parent frame
        "u": slice(14, 17),  # u, the axis in O_i
        "turn": slice(17, 18),  # [rad per unit of q]
        "slide": slice(18, 19),  # [m per unit of q]
        "parent": slice(19, 20),  # the parent joint, -1 for the base
        "body": slice(20, 24),  # C_i = (m, m c) in O_i
        "inertia": slice(24, 30),  # (ixx, ixy, ixz, iyy, iyz, izz) about O_i's origin
        "armature": slice(30, 31),  # [kg m^2 or kg]
        "rn_matrix": slice(31, 40),  # R(r_N), row major
        "axis_kind": slice(40, 41),  # 0, 1, 2: u is e_x, e_y, e_z; 3: another direction
        "neutral_turns": slice(41, 42),  # 0: R(r_N) is the identity; 1: it turns
    }
)

#: Columns of a dynamics plan row (:data:`DYNAMICS_LAYOUT`).
DYNAMICS_COLUMNS = 48

#: The columns of a link row (for the regressor): the link's placement ``joint_from_link``
#: as its rotation and translation, and the joint that moves it (-1: the base).
LINK_LAYOUT: MappingProxyType[str, slice] = MappingProxyType(
    {"r": slice(0, 4), "t": slice(4, 7), "joint": slice(7, 8)}
)

#: Columns of a link row (:data:`LINK_LAYOUT`).
LINK_COLUMNS = 8

#: A dynamics plan as arrays: rows (n + 1, DYNAMICS_COLUMNS) and links (L, LINK_COLUMNS),
#: float64, C-contiguous.
DynamicsPlanArrays: TypeAlias = tuple[NDArray[np.float64], NDArray[np.float64]]

#: Kinds of :func:`_core.dynamics`.
_RNEA, _CRBA, _REGRESSOR = 0, 1, 2

#: Where :func:`dynamics_plan` keeps a model's plan: its instance dictionary, as
#: ``functools.cached_property`` keeps ``Model.plan`` (a property of that name attached to
#: ``Model`` later finds it there).
KEPT = "dynamics_plan"


def _no_core(*args: Any) -> None:
    """What the hot paths call without the core (no plan is then ever kept): nothing."""
    return None


#: The hot paths' calls, for the front door (:mod:`dqgravity.calls`): ``core_rnea(plan, q,
#: qd, qdd, threads)`` and ``core_crba(plan, q, threads)`` with the plan kept on a model
#: (its attribute ``dynamics_plan``, in its instance dictionary); None for any call they do
#: not take.
core_rnea: Any = _no_core if core is None else core.rnea
core_crba: Any = _no_core if core is None else core.crba


def make_dynamics_plan(
    model: Model, payload: PayloadLike = None, g0: ArrayLike | None = None
) -> DynamicsPlanArrays:
    """The dynamics plan of ``model`` as arrays: rows (n + 1, :data:`DYNAMICS_COLUMNS`) and
    links (L, :data:`LINK_COLUMNS`).

    A payload's centroids and inertias (:func:`~dqgravity.model.payload.payload_inertias`)
    are added to the bodies; ``g0`` (3,) fills row ``n`` (default: the model's own gravity
    with the base upright).
    """
    refuse_ball_joints(model, "the C core's dynamics (the reference takes them)")
    n = model.n
    r = model.joint_neutral[:, :4]
    axis, turn, slide, kind = _aligned(model)
    body = np.array(model.body_centroid)
    inertia = np.array(model.body_inertia)
    if payload is not None:
        extra_centroid, extra_inertia = payload_inertias(model, payload)
        body += extra_centroid[1:]
        inertia += extra_inertia[1:]
    col = DYNAMICS_LAYOUT
    plan = np.zeros((n + 1, DYNAMICS_COLUMNS))
    fill_joint_columns(plan, col, model, axis, turn, slide)
    plan[:n, col["body"]] = body
    plan[:n, col["inertia"]] = inertia
    plan[:n, col["armature"]] = model.joint_armature[:, None]
    # R(r_N) row major: its column k is r_N e_k r_N^*
    plan[:n, col["rn_matrix"]] = np.stack(
        [qrotate(r, np.broadcast_to(e, (n, 3))) for e in np.eye(3)], axis=-1
    ).reshape(n, 9)
    plan[:n, col["axis_kind"]] = kind[:, None]
    plan[:n, col["neutral_turns"]] = ~(np.all(r[:, 1:] == 0.0, axis=1) & (np.abs(r[:, 0]) == 1.0))[
        :, None
    ]
    plan[n, 0:3] = np.asarray(model.default_gravity, dtype=float) if g0 is None else g0
    links = np.zeros((len(model.link_names), LINK_COLUMNS))
    links[:, LINK_LAYOUT["r"]] = model.link_placement[:, :4]
    links[:, LINK_LAYOUT["t"]] = dqtranslation(model.link_placement)
    links[:, LINK_LAYOUT["joint"]] = model.link_joint[:, None]
    return plan, links


def _aligned(model: Model) -> tuple[Array, Array, Array, Array]:
    """The joints' axes, turn and slide weights as the plan holds them, and their axis kinds:
    an axis ``+-e_k`` becomes ``e_k`` (kind ``k``) with both weights times its sign, any
    other axis stays as it is (kind 3)."""
    axis = np.array(model.joint_axis, dtype=float).reshape(model.n, 3)
    turn, slide = (
        np.array(w, dtype=float) for w in joint_rates(model.joint_type, model.joint_pitch)
    )
    ones = np.abs(axis) == 1.0
    aligned = (ones.sum(axis=1) == 1) & ((axis == 0.0).sum(axis=1) == 2)
    kind = np.where(aligned, np.argmax(ones, axis=1), 3).astype(float)
    sign = np.where(aligned, np.sum(axis, axis=1), 1.0)
    return axis * sign[:, None], turn * sign, slide * sign, kind


def _limits(model: Model) -> Array | None:
    """The joint limits (2, n) the core tests q against, None for a model without any."""
    if not (np.isfinite(model.joint_lower).any() or np.isfinite(model.joint_upper).any()):
        return None
    return np.ascontiguousarray(np.stack([model.joint_lower, model.joint_upper]))


def dynamics_plan(model: Model) -> Any:
    """The model's dynamics plan in the core (``_core.DynamicsPlan``: checked, immutable),
    with its default gravity and joint limits; made on first use and kept on the model."""
    kept = model.__dict__.get(KEPT)
    if kept is None:
        kept = _made_plan(model, make_dynamics_plan(model), _limits(model))
        model.__dict__[KEPT] = kept  # as cached_property stores (Model is frozen)
    return kept


def _made_plan(model: Model, arrays: DynamicsPlanArrays, limits: Array | None) -> Any:
    if core is None:
        raise RuntimeError(
            f"dqgravity's compiled core is missing: the dynamics of {model.name!r} run "
            "through dqgravity.reference.dynamics instead"
        )
    return core.DynamicsPlan(arrays[0], arrays[1], limits)


def _plan_for(model: Model, payload: PayloadLike) -> Any:
    """The model's plan, or a new one with the payload added to the bodies."""
    if payload is None:
        return dynamics_plan(model)
    return _made_plan(model, make_dynamics_plan(model, payload), None)


def _check_rate(model: Model, x: ArrayLike, what: str) -> Array:
    """``qd`` or ``qdd`` as a finite float64 array (..., n), or InputError naming it."""
    if isinstance(x, np.ndarray) and x.ndim > 0:  # a view may be far bigger than its memory
        check_batch_size(x.shape, x.shape[-1], what)
    arr = as_float_array(x, what)
    if arr.ndim == 0 or arr.shape[-1] != model.n:
        raise InputError(
            f"{what} has shape {arr.shape}, expected (..., {model.n}) for model "
            f"{model.name!r} with {model.n} joints, like q"
        )
    if not np.all(np.isfinite(arr)):
        bad = tuple(int(i) for i in np.argwhere(~np.isfinite(arr))[0])
        raise InputError(f"{what}{list(bad)} is {float(arr[bad])!r}; all values must be finite")
    return arr


def _states(
    model: Model, q: Any, qd: Any, qdd: Any, per_config: int
) -> tuple[Array, Array, Array, tuple[int, ...]]:
    """q, qd, qdd validated and broadcast to one batch shape, each a C-contiguous (N, n)
    array, and that batch shape; refused before any memory is spent when the call's arrays,
    ``per_config`` float64 values a configuration, would not fit."""
    refuse_ball_joints(model, "the C core's dynamics (the reference takes them)")
    n = model.n
    qa = check_q(model, q, limits=True, per_config=per_config)
    qda = _check_rate(model, qd, "qd")
    qdda = _check_rate(model, qdd, "qdd")
    try:
        shape = np.broadcast_shapes(qa.shape, qda.shape, qdda.shape)
    except ValueError:
        raise InputError(
            f"q, qd and qdd have shapes {qa.shape}, {qda.shape} and {qdda.shape}, which do "
            "not broadcast to one batch of configurations"
        ) from None
    check_batch_size(shape, 3 * n + per_config)
    rows = int(np.prod(shape[:-1], dtype=np.int64))  # not reshape(-1, n): n may be 0

    def flat(a: Array) -> Array:
        return np.ascontiguousarray(np.broadcast_to(a, shape).reshape(rows, n))

    return flat(qa), flat(qda), flat(qdda), shape[:-1]


def inverse_dynamics(
    model: Model, q: ArrayLike, qd: ArrayLike, qdd: ArrayLike, **pose: Any
) -> Array:
    """Joint efforts (..., n) that give the robot accelerations ``qdd`` at ``q``, ``qd``.

    Recursive Newton-Euler with dual-quaternion twists and wrenches: root to leaves, each
    body's twist and its derivative in ``O_i``, and its wrench ``F_i = I_i a_i + v_i x*
    I_i v_i``; leaves to root, ``tau_i = turn_i u . n_i + slide_i u . f_i`` (the joint rule
    of :mod:`dqgravity.model.joint_types`), plus ``joint_armature[i] * qdd[i]``, then
    ``F_parent += B_i F_i``. With ``qd = qdd = 0`` these are the gravity torques (eq.
    28-29); equals Pinocchio's ``rnea(model, data, q, qd, qdd)``.

    Parameters
    ----------
    q, qd, qdd : array (..., n)
        Joint positions [rad or m], velocities [rad/s or m/s] and accelerations [rad/s^2
        or m/s^2] in the order of ``joint_names``; batch shapes broadcast together.
    gravity : array (3,) or None
        Gravitational acceleration in the world frame [m/s^2]; None: the model's own.
    base_orientation : array (4,) or None
        ``world_from_base`` as a unit quaternion ``(w, x, y, z)``; None: upright.
    payload : mapping or None
        ``{link_name: Centroid or RigidBody}``, added to the robot for this call (a
        ``Centroid`` is a point mass).
    """
    return _run(_RNEA, model, q, qd, qdd, pose_arguments("inverse_dynamics", pose, MODEL_POSE))


def nonlinear_effects(model: Model, q: ArrayLike, qd: ArrayLike, **pose: Any) -> Array:
    """Coriolis, centrifugal and gravity efforts (..., n): :func:`inverse_dynamics` with
    ``qdd = 0`` (Pinocchio's ``nonLinearEffects``). Arguments as there."""
    shape = np.shape(q)
    zeros = np.zeros(shape if len(shape) else (model.n,))
    return _run(_RNEA, model, q, qd, zeros, pose_arguments("nonlinear_effects", pose, MODEL_POSE))


def mass_matrix(model: Model, q: ArrayLike, *, payload: PayloadLike = None) -> Array:
    """The joint-space mass matrix (..., n, n) at ``q``, symmetric, armature on its diagonal.

    Composite rigid bodies: leaves to root, each body added into its parent moved by
    ``B_i`` (its centroid as in eq. 24, its rotational inertia turned and moved by the
    parallel-axis theorem); then column ``i`` is the wrench of joint ``i``'s unit motion
    on its composite body, taken up to the root. Equals Pinocchio's ``crba`` (symmetrised).
    ``payload`` as for :func:`inverse_dynamics`.
    """
    n = model.n
    qa, _, _, batch = _states(model, q, np.zeros(n), np.zeros(n), per_config=n * n)
    plan = _plan_for(model, payload)
    out = np.empty((qa.shape[0], n, n))
    _call(_CRBA, plan, np.zeros(3), qa, qa, qa, out)
    return out.reshape(batch + (n, n))


def dynamics_regressor(
    model: Model, q: ArrayLike, qd: ArrayLike, qdd: ArrayLike, **pose: Any
) -> Array:
    """The efforts as a linear map of every link's ten inertial parameters, (..., n, 10 L).

    Columns ``10 k .. 10 k + 9`` belong to link ``k`` of ``link_names``: its
    ``(m, m cx, m cy, m cz, Ixx, Ixy, Iyy, Ixz, Iyz, Izz)`` in the link frame, inertia about
    the link frame's origin (:meth:`dqgravity.Model.inertial_parameters`, Pinocchio's
    ``dynamicParameters`` order), so that ``dynamics_regressor(q, qd, qdd) @
    model.inertial_parameters()`` is :func:`inverse_dynamics` without armature. Each
    column is the efforts of a unit of that parameter: the terms of ``I a + v x* I v`` for
    that unit, moved from the link frame into its joint's and up to the root. Arguments as
    for :func:`inverse_dynamics`.
    """
    n, cols = model.n, 10 * len(model.link_names)
    gravity, base_orientation, _ = pose_arguments(
        "dynamics_regressor", pose, MODEL_POSE, payload=False
    )
    qa, qda, qdda, batch = _states(model, q, qd, qdd, per_config=n * cols)
    out = np.empty((qa.shape[0], n, cols))
    g0 = np.ascontiguousarray(model_base_gravity(model, gravity, base_orientation))
    _call(_REGRESSOR, dynamics_plan(model), g0, qa, qda, qdda, out)
    return out.reshape(batch + (n, cols))


def _run(kind: int, model: Model, q: Any, qd: Any, qdd: Any, pose: tuple[Any, ...]) -> Array:
    """The careful path of the efforts: every argument checked, then the core; ``pose`` is
    ``(gravity, base_orientation, payload)``."""
    gravity, base_orientation, payload = pose
    g0 = np.ascontiguousarray(model_base_gravity(model, gravity, base_orientation))
    qa, qda, qdda, batch = _states(model, q, qd, qdd, per_config=model.n)
    plan = _plan_for(model, payload)
    out = np.empty(qa.shape)
    _call(kind, plan, g0, qa, qda, qdda, out)
    return out.reshape(batch + (model.n,))


def _call(kind: int, plan: Any, g0: Array, q: Array, qd: Array, qdd: Array, out: Array) -> None:
    """The core's dynamics on checked arguments (whose NaN were refused already)."""
    assert core is not None  # a plan exists only with the core
    bad = core.dynamics(kind, plan, g0, q, qd, qdd, out, THREADS)
    if bad:  # the arguments were checked finite: the results overflowed
        raise InputError(_overflow(kind, q, qd, qdd))


def _overflow(kind: int, q: Array, qd: Array, qdd: Array) -> str:
    """The message of results that overflowed from finite arguments, with their magnitudes."""
    what = {_RNEA: "efforts", _CRBA: "mass matrices", _REGRESSOR: "regressors"}[kind]
    args = {"q": q} if kind == _CRBA else {"q": q, "qd": qd, "qdd": qdd}
    sizes = ", ".join(
        f"max |{name}| = {float(np.max(np.abs(a))) if a.size else 0.0:.6g}"
        for name, a in args.items()
    )
    return (
        f"the {what} overflow (they are not finite) for finite arguments with {sizes}; "
        "are the positions, velocities and accelerations in rad (or m), rad/s and rad/s^2?"
    )
