"""The fast path: what the public gravity calls run on NumPy arrays, and :meth:`Model.compile`.

:func:`gravity_torques`, :func:`passes`, :func:`centroids` and :func:`local_gravity` validate their
arguments at the boundary and hand the model's plan (:attr:`dqgravity.Model.plan`, see
:mod:`dqgravity.fast.plan`) to the compiled C core (``src/dqgravity/fast/csrc``): the two
passes of the paper written out in C99, batches split over the CPUs with the GIL released.
Without the core (no C compiler at install time) the same calls run the passes in plain
Python (:mod:`dqgravity.fast.fallback`) and warn once (:mod:`dqgravity.fast.core`).
The router of :mod:`dqgravity.calls` sends arrays of JAX, PyTorch or another array API
library (in any argument) to :mod:`dqgravity.arrays.api` instead, and the values of a plain
PyTorch CPU tensor here; the functions of this module take NumPy arrays, lists and numbers.

:class:`CompiledGravity`, returned by :meth:`Model.compile`, is for control loops: gravity,
base orientation and payload are fixed on the object (and validated when set), so that a
call does no more than hand ``q`` and ``out`` to the C core.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from .._errors import InputError
from .._typing import Array
from ..model.configuration import split_q
from ..model.defaults import (
    DEFAULT_BASE_ORIENTATION,
    DEFAULT_GRAVITY,
    model_gravity,
    pose_arguments,
)
from ..model.validate import (
    Payload,
    PayloadLike,
    as_float_array,
    check_base_orientation,
    check_batch_size,
    check_gravity,
    check_q,
    payload_bodies,
    payload_value,
)
from ..reference import gravity as _reference
from . import fallback as _fallback
from .core import THREADS, core, warn_missing
from .plan import BALL_COLUMNS, Plan, ball_columns, make_plan

if TYPE_CHECKING:
    from ..model.model import Model

__all__ = [
    "CompiledGravity",
    "centroids",
    "compile_gravity",
    "default_kernel",
    "gravity_torques",
    "local_gravity",
    "passes",
]


_F8 = np.dtype(np.float64)

#: ``g_0`` for the default gravity and base orientation, which most calls use.
_DEFAULT_G0 = np.array(DEFAULT_GRAVITY)
_DEFAULT_G0.setflags(write=False)


def _payload_plan(model: Model, payload: Any) -> Plan:
    """The model's own plan, or a new one with the payload added to the body centroids."""
    if payload is None:
        return model.plan
    return make_plan(model, payload_bodies(model, payload))


def _base_gravity(gravity: Any, base_orientation: Any) -> Array:
    """``g_0 = r_base^* g r_base`` (eq. 34 at the base), validated.

    The defaults are recognised by identity and cost nothing; anything else is validated
    at every call (a control loop keeps its pose arguments in :class:`CompiledGravity`
    instead, whose :meth:`~CompiledGravity.set` costs about as much once).
    """
    if gravity is DEFAULT_GRAVITY and base_orientation is DEFAULT_BASE_ORIENTATION:
        return _DEFAULT_G0
    return rotated_into_base(check_gravity(gravity), check_base_orientation(base_orientation))


def rotated_into_base(g: Array, r: Array) -> Array:
    """``g_0 = r^* g r`` (eq. 34 at the base) of one checked gravity (3,) and unit
    quaternion (4,), as a new float64 array (3,).

    :func:`dqgravity.reference.gravity.base_gravity` (its oracle, to round-off) written
    out on Python floats: ``R(r)^T g``, the transposed rotation matrix of ``r`` applied to
    ``g``, without the NumPy overhead of the quaternion products on 4-element arrays, which
    the calls with a pose of their own and :meth:`CompiledGravity.set` pay at every call.
    """
    w, x, y, z = r.tolist()
    gx, gy, gz = g.tolist()
    return np.array(
        [
            (1.0 - 2.0 * (y * y + z * z)) * gx
            + 2.0 * (x * y + w * z) * gy
            + 2.0 * (x * z - w * y) * gz,
            2.0 * (x * y - w * z) * gx
            + (1.0 - 2.0 * (x * x + z * z)) * gy
            + 2.0 * (y * z + w * x) * gz,
            2.0 * (x * z + w * y) * gx
            + 2.0 * (y * z - w * x) * gy
            + (1.0 - 2.0 * (x * x + y * y)) * gz,
        ]
    )


def _as_batch(model: Model, q: Any, per_config: int | None = None) -> tuple[Array, tuple[int, ...]]:
    """``q`` validated (a warning when it leaves the joint limits; refused when the call's
    arrays, ``per_config`` values a configuration, would not fit in memory), as a
    C-contiguous float64 (N, n) array, and its batch shape."""
    q = check_q(model, q, limits=True, per_config=per_config)
    batch = q.shape[:-1]
    rows = int(np.prod(batch, dtype=np.int64))  # not reshape(-1, n): n may be 0
    return np.ascontiguousarray(q.reshape(rows, q.shape[-1])), batch


def each_ball_pose(model: Model, plan: Plan, q: Array) -> Any:
    """``(c, plan_c, angles_c)`` for each configuration ``c`` of ``q`` (N, nq) of a model
    with ball joints: ``plan_c`` (one buffer, rewritten for each) has each ball's rotation
    in its first row's placement and ``angles_c`` (1, n) zero on the ball's rows, so that
    the C core's passes run on it unchanged (:func:`dqgravity.fast.plan.ball_columns`)."""
    angles, quats = split_q(model, q)
    folded = ball_columns(model, plan, quats)
    buffer = np.array(plan)
    rows = model.ball_rows
    for c in range(len(q)):
        for cols, part in BALL_COLUMNS:
            buffer[rows, cols] = folded[c, :, part]
        yield c, buffer, angles[c : c + 1]


def _pose_plan(model: Model, pose: dict[str, Any], name: str) -> tuple[Array, Plan]:
    """``g_0`` (3,) and the plan with the payload of the pose keyword arguments ``pose``."""
    gravity, base_orientation, payload = pose_arguments(name, pose)
    return _base_gravity(model_gravity(model, gravity), base_orientation), _payload_plan(
        model, payload
    )


def gravity_torques(model: Model, q: ArrayLike, **pose: Any) -> Array:
    """Joint efforts that hold the robot still against gravity, shape (..., n).

    ``tau_i = -(dual(A_i) x g_i) . u_i`` for a revolute joint [N m] (eq. 28),
    ``f_i = -direct(A_i) g_i . u_i`` for a prismatic joint [N] (eq. 29), and
    ``tau_i + pitch_i f_i`` for a helical joint (:mod:`dqgravity.model.joint_types`). This
    is ``dV/dq`` for the gravitational potential energy ``V`` and equals Pinocchio's
    ``computeGeneralizedGravity`` (``rnea(q, 0, 0)``). Runs the compiled C core; the
    NumPy reference is :func:`dqgravity.reference.gravity.gravity_torques`. Positions
    outside the model's joint limits give a :class:`~dqgravity.JointLimitWarning` naming
    the joints (the efforts are computed all the same), for lists and NumPy arrays of any
    dtype and batch shape; a batch whose arrays would not fit in memory is refused with
    its size (:class:`~dqgravity.InputError`).

    Parameters
    ----------
    q : array (..., n)
        Joint positions [rad or m] in the order of ``joint_names``; any batch shape.
    gravity : array (3,)
        Gravitational acceleration in the world frame [m/s^2].
    base_orientation : array (4,)
        Unit quaternion ``(w, x, y, z)`` of the base frame in the world frame
        (``world_from_base``); its norm must be within 1e-6 of 1.
    payload : mapping or None
        ``{link_name: Centroid}`` (or a list of centroids per link), each com in that
        link's frame, added to the robot for this call.

    Arrays of JAX, PyTorch or another array API library (``q``, ``gravity``,
    ``base_orientation``, or centroids with array fields) run
    :func:`dqgravity.arrays.api.gravity_torques`: the result is an array of that library
    with ``q``'s dtype and device, differentiable and traceable (``jax.jit``, ``vmap``,
    ``grad``; ``torch.compile``).
    """
    if core is None:
        warn_missing()
        return _fallback.gravity_torques(model, q, **pose)
    g0, plan = _pose_plan(model, pose, "gravity_torques")
    qa, batch = _as_batch(model, q)
    out = np.empty((len(qa), model.n))
    if len(model.ball_rows):
        for c, posed, angles in each_ball_pose(model, plan, qa):
            core.gravity(posed, g0, angles, out[c : c + 1], 1)
    else:
        core.gravity(plan, g0, qa, out, THREADS)
    return out.reshape(batch + (model.n,))


def passes(model: Model, q: ArrayLike, **pose: Any) -> tuple[Array, Array, Array]:
    """Efforts (..., n), accumulated centroids (..., n, 4) and ``g_i`` (..., n, 3), in one run.

    Arguments as for :func:`gravity_torques`; other libraries' arrays run
    :func:`dqgravity.arrays.api.passes`.
    """
    if core is None:
        warn_missing()
        return _fallback.passes(model, q, **pose)
    g0, plan = _pose_plan(model, pose, "passes")
    n = model.n
    qa, batch = _as_batch(model, q, per_config=8 * n)  # efforts, centroids and g_i
    out = np.empty((len(qa), n))
    a = np.empty(out.shape + (4,))
    g = np.empty(out.shape + (3,))
    if len(model.ball_rows):
        for c, posed, angles in each_ball_pose(model, plan, qa):
            part = slice(c, c + 1)
            core.passes(posed, g0, angles, out[part], a[part], g[part])
    else:
        core.passes(plan, g0, qa, out, a, g)
    return out.reshape(batch + (n,)), a.reshape(batch + (n, 4)), g.reshape(batch + (n, 3))


def centroids(model: Model, q: ArrayLike, **pose: Any) -> Array:
    """Accumulated centroids ``A_i`` (eq. 32-33) in ``O_i``, shape (..., n, 4).

    Each row is ``(m, m cx, m cy, m cz)`` of the subtree moved by joint ``i``, payload
    included. ``gravity`` and ``base_orientation`` do not change the result; they are
    accepted so the same keyword arguments work for every call.
    """
    return passes(model, q, **pose)[1]


def local_gravity(model: Model, q: ArrayLike, **pose: Any) -> Array:
    """Gravity ``g_i = r_i^* g_{i-1} r_i`` (eq. 34) in each ``O_i``, shape (..., n, 3)."""
    return passes(model, q, **pose)[2]


def compile_gravity(
    model: Model,
    *,
    gravity: ArrayLike = DEFAULT_GRAVITY,
    base_orientation: ArrayLike = DEFAULT_BASE_ORIENTATION,
    payload: PayloadLike = None,
) -> CompiledGravity:
    """A callable ``kernel(q, out=None)`` for control loops; see :class:`CompiledGravity`.

    ``kernel.gravity``, ``kernel.base_orientation`` and ``kernel.payload`` (or
    ``kernel.set(...)``) change the pose arguments without compiling again; they are
    validated when set, and the call itself skips validation to stay fast.
    """
    kind = _BallGravity if len(model.ball_rows) else CompiledGravity
    return kind(model, gravity=gravity, base_orientation=base_orientation, payload=payload)


class _NumPyKernel:
    """What :class:`CompiledGravity` builds on when the C core is missing: every call takes
    the careful path, which then runs :mod:`dqgravity.fast.fallback` on the state of the
    plan set last (made when it is set, swapped in one assignment)."""

    __slots__ = ("_state",)

    def _set_plan(self, plan: Plan, state: Any) -> None:
        # one store: the state with the fallback's constants of its plan
        self._state = state._replace(fallback=_fallback.state_of_plan(plan))

    def _set_threads(self, threads: int) -> None:
        pass

    def __call__(self, q: Any, out: Any = None) -> Array:
        result: Array = self._general(q, out)  # type: ignore[attr-defined]
        return result


_KernelBase: Any = _NumPyKernel if core is None else core.Kernel


class _State(NamedTuple):
    """Everything a call of a :class:`CompiledGravity` reads, made whole by ``set()`` and
    replaced in one step together with the C core's plan (``Kernel._set_plan``): a call
    reads it once, at its start, so that it computes with the old values or the new ones,
    never a mix."""

    gravity: Array  # (3,), read-only
    base: Array  # (4,), read-only
    payload: Payload | None  # parsed once, with a private copy of the mapping
    body_plan: Plan  # the model's plan with the payload, row n unused
    plan: Any  # body_plan with g0 in row n: a core.Plan, or the array without the core
    g0: Array  # (3,), read-only: gravity in the base frame
    fallback: Any = None  # without the core: the plain-Python fallback's constants of plan


def _setting(field: str, name: str, doc: str) -> Any:
    """A property reading ``field`` of the state whose setter is ``self.set(name=value)``
    (validated)."""

    def get(self: Any) -> Array:
        value: Array = getattr(self._state, field)
        return value

    def put(self: Any, value: ArrayLike) -> None:
        self.set(**{name: value})

    return property(get, put, doc=doc)


class CompiledGravity(_KernelBase):  # type: ignore[misc]
    """Gravity efforts of one model for a control loop: ``kernel(q, out=None)``.

    Made by :meth:`Model.compile`. Gravity, base orientation and payload are attributes:
    setting one (``kernel.gravity = (0, 0, -9.8)``, ``kernel.payload = {"tool0":
    Centroid(0.5, (0, 0, 0.05))}``, or several at once with :meth:`set`) validates it and
    takes effect at the next call, without compiling again.

    **The call skips validation**: with ``q`` a C-contiguous float64 array of shape (n,) or
    (N, n) and ``out`` a writable C-contiguous float64 array of the same shape, not
    overlapping ``q`` (``out is q`` is allowed: each configuration is read before its
    efforts are written), the call goes from Python straight into the C core (about the
    cost of one C function call, by position or ``out=`` alike; see the README's
    Performance section for measured figures). Anything else (``out`` left out, a list,
    another dtype, a strided view, a NaN or infinity in ``q``) takes a careful path that
    converts what it may and raises :class:`~dqgravity.InputError` naming what it may not.
    ``out`` of another dtype is refused rather than cast. ``q`` or ``out`` at an address
    not aligned for float64 (``np.frombuffer(b, offset=1)``) takes the careful path too,
    which accepts them: the efforts are computed in aligned memory and copied into
    ``out``. A batch whose efforts would not fit in memory (a broadcast view) is refused
    with its size. The joint limits are not checked here (see
    :func:`gravity_torques`, which checks them).

    Threads: one object may be called from several threads at once, each passing its own
    ``out``; a large batch releases the GIL and is split over the CPUs
    (:data:`dqgravity.fast.core.THREADS`). A call computes with the gravity, base
    orientation and payload set when it started, even if :meth:`set` runs meanwhile (in
    another thread, or in code that converting ``q`` runs).

    Attributes
    ----------
    model : Model
    gravity : array (3,)
        Gravity in the world frame [m/s^2].
    base_orientation : array (4,)
        Unit quaternion ``(w, x, y, z)``, ``world_from_base``.
    payload : mapping or None
        ``{link_name: Centroid or list of Centroid}``, each com in that link's frame.
    """

    __slots__ = ("_n", "model")

    #: Whether the C core's fast path tests ``q`` against the joint limits (and hands
    #: positions outside them to the careful path, which warns).
    _limits = False

    def __init__(
        self,
        model: Model,
        *,
        gravity: ArrayLike = DEFAULT_GRAVITY,
        base_orientation: ArrayLike = DEFAULT_BASE_ORIENTATION,
        payload: PayloadLike = None,
    ) -> None:
        self.model = model
        self._n = model.n
        self._set_threads(THREADS)
        p = payload_value(model, payload)
        self._install(
            check_gravity(model_gravity(model, gravity)).copy(),
            check_base_orientation(base_orientation),
            p,
            _payload_plan(model, p),
        )

    def _install(self, g: Array, b: Array, p: Payload | None, body_plan: Plan) -> None:
        """Make the state of validated values and swap it in, with the core's plan."""
        g0 = rotated_into_base(g, b)
        plan = body_plan.copy()
        plan[-1, 0:3] = g0  # g0, read by the core from the last row
        plan.setflags(write=False)
        for value in (g, b, g0):
            value.setflags(write=False)
        if core is not None:
            limits = None
            if self._limits:
                limits = np.stack([self.model.joint_lower, self.model.joint_upper])
            plan = core.Plan(plan, limits)
        state = _State(g, b, p, body_plan, plan, g0)
        self._set_plan(plan, state)  # one swap: a call sees the old state or the new one

    def set(
        self,
        *,
        gravity: ArrayLike | None = None,
        base_orientation: ArrayLike | None = None,
        payload: Mapping[str, Any] | str | None = "unchanged",
    ) -> None:
        """Change gravity, base orientation and/or payload together, validated.

        Arguments left out keep their value; ``payload=None`` removes the payload. A call
        running in another thread sees either the old or the new values, never a mix.
        """
        state: _State = self._state
        g = state.gravity if gravity is None else check_gravity(gravity).copy()
        b = state.base if base_orientation is None else check_base_orientation(base_orientation)
        p, body_plan = state.payload, state.body_plan
        if isinstance(payload, str):
            if payload != "unchanged":
                raise InputError(f"payload must be a mapping or None, got {payload!r:.80}")
        else:
            p = payload_value(self.model, payload)
            body_plan = _payload_plan(self.model, p)
        self._install(g, b, p, body_plan)

    gravity = _setting(
        "gravity", "gravity", "Gravity in the world frame [m/s^2], shape (3,), read-only."
    )
    base_orientation = _setting(
        "base",
        "base_orientation",
        "``world_from_base`` unit quaternion ``(w, x, y, z)``, shape (4,), read-only.",
    )

    @property
    def payload(self) -> Mapping[str, Any] | None:
        """A copy of the payload mapping set last, or None."""
        p: Payload | None = self._state.payload
        return None if p is None else p.as_mapping()

    @payload.setter
    def payload(self, value: Mapping[str, Any] | None) -> None:
        self.set(payload=value)

    def _general(self, q: Any, out: Any, state: _State | None = None) -> Array:
        """The careful path of a call: convert ``q``, check both arrays, run, raise.

        ``state`` is the one the call started with (the C core passes it); everything is
        computed from it, whatever :meth:`set` does meanwhile.
        """
        if state is None:
            state = self._state
        n = self._n
        size = self.model.nq
        if isinstance(q, np.ndarray) and q.ndim > 0:  # before a broadcast view is copied
            check_batch_size(q.shape, max(n, q.shape[-1]))
        qa = as_float_array(q, "q")
        if qa.ndim not in (1, 2) or qa.shape[-1] != size:
            raise InputError(
                f"q has shape {qa.shape}, expected ({size},) or (N, {size}) for model "
                f"{self.model.name!r}"
            )
        qa = np.ascontiguousarray(check_q(self.model, qa))  # names a NaN or infinity
        shape = qa.shape[:-1] + (n,)
        if out is None:
            out = np.empty(shape)
        else:
            _check_out(out, qa, q, shape)
        if size != n:
            self._balls(state, qa, out)
        elif core is None:
            warn_missing()
            _fallback.kernel_efforts(state.fallback, qa, out)
        elif core.gravity(state.plan, state.g0, qa, out, THREADS):
            check_q(self.model, qa)  # pragma: no cover - checked above
        return out  # type: ignore[no-any-return]

    def _balls(self, state: _State, qa: Array, out: Array) -> None:
        """A model with ball joints: the passes with each ball's rotation in its plan
        (:func:`each_ball_pose`), or the NumPy reference without the C core."""
        q2 = qa.reshape(-1, qa.shape[-1])
        flat = out.reshape(-1, self._n)
        if core is None:
            warn_missing()
            flat[...] = _reference.gravity_torques(
                self.model,
                q2,
                gravity=state.gravity,
                base_orientation=state.base,
                payload=state.payload,
            )
            return
        plan = np.array(state.body_plan)
        plan[-1, 0:3] = state.g0
        for c, posed, angles in each_ball_pose(self.model, plan, q2):
            core.gravity(posed, state.g0, angles, flat[c : c + 1], 1)

    def __repr__(self) -> str:
        state: _State = self._state
        payload = "None" if state.payload is None else sorted(state.payload.mapping)
        return (
            f"CompiledGravity({self.model.name!r}, gravity={state.gravity.tolist()}, "
            f"base_orientation={state.base.tolist()}, payload={payload})"
        )


class _DefaultKernel(CompiledGravity):
    """:attr:`dqgravity.Model.default_kernel`: the default pose arguments, the errors of
    :func:`gravity_torques` (any batch shape ``(..., n)`` in its messages), and its
    joint-limit warning: the C core tests every ``q`` against the limits (a comparison a
    joint) and hands any outside them to this careful path, which warns."""

    __slots__ = ()

    _limits = True

    def _general(self, q: Any, out: Any, state: _State | None = None) -> Array:
        qa = check_q(self.model, q, limits=True)
        return super()._general(qa, out, state)


class _CarefulCall:
    """For a model with ball joints: every call takes the careful path (``q`` has ``nq``
    entries, the efforts ``nv``), which runs the C core once a configuration with each
    ball's rotation in its plan; the core's own fast path, one angle a row, never sees it."""

    __slots__ = ()

    def __call__(self, q: Any, out: Any = None) -> Array:
        result: Array = self._general(q, out)  # type: ignore[attr-defined]
        return result


class _BallGravity(_CarefulCall, CompiledGravity):
    """:class:`CompiledGravity` of a model with ball joints (:class:`_CarefulCall`)."""

    __slots__ = ()


class _BallDefaultKernel(_CarefulCall, _DefaultKernel):
    """:class:`_DefaultKernel` of a model with ball joints (:class:`_CarefulCall`)."""

    __slots__ = ()


def default_kernel(model: Model) -> CompiledGravity:
    """A kernel with the default gravity and base orientation and no payload."""
    if len(model.ball_rows):
        return _BallDefaultKernel(model)
    return _DefaultKernel(model)


def _check_out(out: Any, qa: Array, q: Any, shape: tuple[int, ...] | None = None) -> None:
    """``out`` must be a writable C-contiguous float64 array of ``shape`` (by default
    ``q``'s), apart from ``q`` in memory (or ``q`` itself)."""
    shape = qa.shape if shape is None else shape
    if not isinstance(out, np.ndarray) or isinstance(out, np.ma.MaskedArray):
        raise InputError(f"out must be a numpy array of shape {shape}, got {type(out).__name__}")
    if out.dtype != _F8:
        raise InputError(
            f"out has dtype {out.dtype}; it must be float64 (efforts are not cast to {out.dtype})"
        )
    if out.shape != shape:
        like = " like q" if shape == qa.shape else ", one effort a row"
        raise InputError(f"out has shape {out.shape}; it must be {shape}{like}")
    if not out.flags.writeable:
        raise InputError("out is read-only; pass a writable array")
    if not out.flags.c_contiguous:
        raise InputError("out must be C-contiguous (a strided view cannot be written in place)")
    if out is not q and np.shares_memory(out, qa):
        raise InputError(
            "out overlaps q in memory: pass a separate array, or q itself to overwrite it"
        )
