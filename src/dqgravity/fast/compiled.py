"""The compiled fast path: what the public functions call, and :meth:`Model.compile`.

:func:`gravity_torques`, :func:`centroids` and :func:`local_gravity` validate their
arguments cheaply and run the numba kernels of :mod:`dqgravity.fast.kernels`; numba is
imported on the first call, not with the package. Per model, the kernel's plan (the
model's flat arrays packed one row per joint) is built once and kept while the model lives.

:class:`CompiledGravity`, returned by :meth:`Model.compile`, is for control loops: gravity,
base orientation and payload are fixed on the object (and validated when set), so that a
call does no more than hand ``q`` and ``out`` to the kernel.
"""

from __future__ import annotations

import threading
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._errors import InputError
from ..algebra.quaternion import qrotate_inverse
from ..model.defaults import DEFAULT_BASE_ORIENTATION, DEFAULT_GRAVITY
from ..model.validate import (
    PayloadLike,
    check_base_orientation,
    check_gravity,
    check_q,
    payload_bodies,
)
from .plan import Plan, make_plan

if TYPE_CHECKING:
    from ..model.model import Model

__all__ = [
    "CompiledGravity",
    "centroids",
    "compile_gravity",
    "gravity_torques",
    "local_gravity",
    "passes",
]

Array = NDArray[np.float64]

_F8 = np.dtype(np.float64)

#: Batches with at least this many joint evaluations (configurations x joints) run on
#: every core; below it, starting the threads costs more than it saves. Equal to
#: ``dqgravity.fast.kernels.PARALLEL_MIN_WORK``, which numba freezes into the kernels.
PARALLEL_MIN_WORK = 6000

# The parallel kernel runs in one thread at a time: numba's fallback threading layer
# ("workqueue") aborts the process on concurrent launches. A caller that finds it busy
# runs the serial kernel, which with two cores loses nothing.
_parallel_lock = threading.Lock()

_loaded: list[Any] = []


def _kernels() -> Any:
    """:mod:`dqgravity.fast.kernels`, imported (with numba) on first use."""
    if not _loaded:
        from . import kernels as _kernels

        _loaded.append(_kernels)
    return _loaded[0]


def _payload_plan(model: Model, payload: Mapping[str, Any] | None) -> Plan:
    """The model's own plan, or a new one with the payload added to the body centroids."""
    if payload is None:
        return model.plan
    return make_plan(model, payload_bodies(model, payload))


#: ``g_0`` for the default gravity and base orientation, which most calls use.
_DEFAULT_G0 = np.array(DEFAULT_GRAVITY)
_DEFAULT_G0.setflags(write=False)


def _base_gravity(gravity: Any, base_orientation: Any) -> Array:
    """``g_0 = r_base^* g r_base`` (eq. 34 at the base), validated.

    The defaults are recognised by identity and cost nothing; anything else is validated
    at every call (a few microseconds: a control loop holds its pose arguments in
    :class:`CompiledGravity` instead).
    """
    if gravity is DEFAULT_GRAVITY and base_orientation is DEFAULT_BASE_ORIENTATION:
        return _DEFAULT_G0
    return np.ascontiguousarray(
        qrotate_inverse(check_base_orientation(base_orientation), check_gravity(gravity))
    )


def _as_batch(model: Model, q: Any) -> tuple[Array, tuple[int, ...]]:
    """``q`` as a C-contiguous float64 (N, n) array, and its batch shape."""
    if type(q) is not np.ndarray or q.dtype is not _F8 or q.ndim == 0 or q.shape[-1] != model.n:
        q = check_q(model, q)
    batch = q.shape[:-1]
    rows = int(np.prod(batch, dtype=np.int64))  # not reshape(-1, n): n may be 0
    return np.ascontiguousarray(q.reshape(rows, model.n)), batch


def _run_batch(plan: Array, g0: Array, q: Array, out: Array) -> int:
    """The serial or the parallel batch kernel, whichever is faster for ``q`` (N, n)."""
    k = _kernels()
    if q.shape[0] > 1 and q.size >= PARALLEL_MIN_WORK and _parallel_lock.acquire(blocking=False):
        try:
            from numba import get_num_threads

            blocks = min(q.shape[0], get_num_threads())
            return int(k.gravity_batch_parallel(plan, g0, q, out, blocks))
        finally:
            _parallel_lock.release()
    return int(k.gravity_batch(plan, g0, q, out))


def gravity_torques(
    model: Model,
    q: ArrayLike,
    *,
    gravity: ArrayLike = DEFAULT_GRAVITY,
    base_orientation: ArrayLike = DEFAULT_BASE_ORIENTATION,
    payload: PayloadLike = None,
) -> Array:
    """Joint efforts that hold the robot still against gravity, shape (..., n).

    ``tau_i = -(dual(A_i) x g_i) . u_i`` for a revolute joint [N m] (eq. 28),
    ``f_i = -direct(A_i) g_i . u_i`` for a prismatic joint [N] (eq. 29), and
    ``tau_i + pitch_i f_i`` for a helical joint (:mod:`dqgravity.model.joint_types`). This
    is ``dV/dq`` for the gravitational potential energy ``V`` and equals Pinocchio's
    ``computeGeneralizedGravity`` (``rnea(q, 0, 0)``). Runs the compiled kernels; the
    NumPy reference is :func:`dqgravity.reference.gravity.gravity_torques`.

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
    """
    g0 = _base_gravity(gravity, base_orientation)
    plan = model.plan if payload is None else _payload_plan(model, payload)
    k = _kernels()
    if type(q) is np.ndarray and q.dtype is _F8 and q.ndim == 1 and q.flags.c_contiguous:
        out = np.empty(q.shape[0])
        if k.gravity_one(plan, g0, q, out):
            check_q(model, q)  # raises InputError naming the bad entry or the length
        return out
    qa, batch = _as_batch(model, q)
    out = np.empty(qa.shape)
    if _run_batch(plan, g0, qa, out):
        check_q(model, qa)
    return out.reshape(batch + (model.n,))


def passes(
    model: Model,
    q: ArrayLike,
    *,
    gravity: ArrayLike = DEFAULT_GRAVITY,
    base_orientation: ArrayLike = DEFAULT_BASE_ORIENTATION,
    payload: PayloadLike = None,
) -> tuple[Array, Array, Array]:
    """Efforts (..., n), accumulated centroids (..., n, 4) and ``g_i`` (..., n, 3), in one run.

    Arguments as for :func:`gravity_torques`.
    """
    g0 = _base_gravity(gravity, base_orientation)
    plan = _payload_plan(model, payload)
    qa, batch = _as_batch(model, q)
    n = model.n
    out = np.empty(qa.shape)
    a = np.empty(qa.shape + (4,))
    g = np.empty(qa.shape + (3,))
    if _kernels().centroids_gravity_batch(plan, g0, qa, out, a, g):
        check_q(model, qa)
    return out.reshape(batch + (n,)), a.reshape(batch + (n, 4)), g.reshape(batch + (n, 3))


def centroids(
    model: Model,
    q: ArrayLike,
    *,
    gravity: ArrayLike = DEFAULT_GRAVITY,
    base_orientation: ArrayLike = DEFAULT_BASE_ORIENTATION,
    payload: PayloadLike = None,
) -> Array:
    """Accumulated centroids ``A_i`` (eq. 32-33) in ``O_i``, shape (..., n, 4).

    Each row is ``(m, m cx, m cy, m cz)`` of the subtree moved by joint ``i``, payload
    included. ``gravity`` and ``base_orientation`` do not change the result; they are
    accepted so the same keyword arguments work for every call.
    """
    return passes(model, q, gravity=gravity, base_orientation=base_orientation, payload=payload)[1]


def local_gravity(
    model: Model,
    q: ArrayLike,
    *,
    gravity: ArrayLike = DEFAULT_GRAVITY,
    base_orientation: ArrayLike = DEFAULT_BASE_ORIENTATION,
    payload: PayloadLike = None,
) -> Array:
    """Gravity ``g_i = r_i^* g_{i-1} r_i`` (eq. 34) in each ``O_i``, shape (..., n, 3)."""
    return passes(model, q, gravity=gravity, base_orientation=base_orientation, payload=payload)[2]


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
    return CompiledGravity(
        model, gravity=gravity, base_orientation=base_orientation, payload=payload
    )


class CompiledGravity:
    """Gravity efforts of one model for a control loop: ``kernel(q, out=None)``.

    Made by :meth:`Model.compile`. Gravity, base orientation and payload are attributes:
    setting one (``kernel.gravity = (0, 0, -9.8)``, ``kernel.payload = {"tool0":
    Centroid(0.5, (0, 0, 0.05))}``, or several at once with :meth:`set`) validates it and
    takes effect at the next call, without compiling again.

    **The call skips validation**, to cost well under a microsecond on a 6-joint arm:

    - ``q`` should be a C-contiguous float64 array of shape (n,) or (N, n), and ``out``
      (optional) a writable C-contiguous float64 array of the same shape, overwritten and
      returned. Such arrays go straight to the kernel; anything else (a list, another
      dtype, a strided view) takes a slower path that converts and checks it.
    - Only what is free is checked: a wrong length raises :class:`InputError` instead of
      reading past the end, and so does a NaN or infinity in ``q``, which the kernel counts.

    Threads: one object may be called from several threads at once, each passing its own
    ``out``: the kernel releases the GIL and allocates its scratch per call. A batch large
    enough runs on every core.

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

    __slots__ = ("_base", "_body_plan", "_gravity", "_hot", "_n", "_payload", "_plan", "model")

    def __init__(
        self,
        model: Model,
        *,
        gravity: ArrayLike = DEFAULT_GRAVITY,
        base_orientation: ArrayLike = DEFAULT_BASE_ORIENTATION,
        payload: Mapping[str, Any] | None = None,
    ) -> None:
        self.model = model
        self._n = model.n
        self._hot = _kernels().hot()
        self._gravity: Array = check_gravity(gravity).copy()
        self._base: Array = check_base_orientation(base_orientation)
        self._payload: Mapping[str, Any] | None = None
        self._body_plan = _payload_plan(model, payload)
        self._payload = payload
        self._plan: Array = self._body_plan
        self.set()
        # load the kernel now, not inside the first control period
        self(np.zeros(self._n), np.empty(self._n))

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
        g = self._gravity if gravity is None else check_gravity(gravity).copy()
        b = self._base if base_orientation is None else check_base_orientation(base_orientation)
        p, body_plan = self._payload, self._body_plan
        if isinstance(payload, str):
            if payload != "unchanged":
                raise InputError(f"payload must be a mapping or None, got {payload!r}")
        else:
            p, body_plan = payload, _payload_plan(self.model, payload)
        plan = body_plan.copy()
        plan[-1, 0:3] = qrotate_inverse(b, g)  # g0, read by the kernel from the last row
        g.setflags(write=False)
        b.setflags(write=False)
        self._gravity, self._base, self._payload, self._body_plan = g, b, p, body_plan
        self._plan = plan  # one assignment: a call sees the old plan or the new one

    @property
    def gravity(self) -> Array:
        """Gravity in the world frame [m/s^2], shape (3,), read-only."""
        return self._gravity

    @gravity.setter
    def gravity(self, value: ArrayLike) -> None:
        self.set(gravity=value)

    @property
    def base_orientation(self) -> Array:
        """``world_from_base`` unit quaternion ``(w, x, y, z)``, read-only."""
        return self._base

    @base_orientation.setter
    def base_orientation(self, value: ArrayLike) -> None:
        self.set(base_orientation=value)

    @property
    def payload(self) -> Mapping[str, Any] | None:
        """The payload mapping, or None."""
        return self._payload

    @payload.setter
    def payload(self, value: Mapping[str, Any] | None) -> None:
        self.set(payload=value)

    def __call__(self, q: Any, out: Any = None) -> Array:
        """Efforts at ``q`` (n,) or (N, n), written to ``out`` if given; not validated."""
        if out is not None:
            try:
                bad = self._hot(self._plan, q, out)
            except TypeError:  # not C-contiguous float64 arrays of one or two dimensions
                return self._general(q, out)
            if not bad:
                return out  # type: ignore[no-any-return]
        # no out, a big batch (-2), a wrong length (-1) or NaN (> 0): the careful path
        return self._general(q, out)

    def _general(self, q: Any, out: Any) -> Array:
        n = self._n
        plan = self._plan
        q = np.ascontiguousarray(q, dtype=float)
        if q.ndim not in (1, 2) or q.shape[-1] != n:
            raise InputError(f"q has shape {q.shape}, expected ({n},) or (N, {n})")
        if out is None:
            out = np.empty(q.shape)
        elif type(out) is not np.ndarray or out.shape != q.shape or not out.flags.writeable:
            raise InputError(
                f"out must be a writable array of shape {q.shape} like q, got "
                f"{type(out).__name__} of shape {np.shape(out)}"
            )
        result = out
        if out.dtype != np.float64 or not out.flags.c_contiguous or not out.flags.writeable:
            result = np.empty(q.shape)
        if q.ndim == 2 and q.size >= PARALLEL_MIN_WORK:
            bad = _run_batch(plan, plan[-1, 0:3].copy(), q, result)
        else:
            if not q.flags.writeable:
                q = q.copy()
            bad = self._hot(plan, q, result)
        if bad:
            self._fail(q, result)
        if result is not out:
            out[...] = result
        return out  # type: ignore[no-any-return]

    def _fail(self, q: Any, out: Any) -> None:
        q = np.asarray(q)
        n = self._n
        if q.shape[-1:] != (n,) or np.shape(out) != q.shape:
            raise InputError(
                f"q has shape {q.shape} and out {np.shape(out)}; both must be ({n},) or (N, {n})"
            )
        check_q(self.model, q)  # raises InputError naming the first NaN or infinity

    def __repr__(self) -> str:
        payload = "None" if self._payload is None else sorted(self._payload)
        return (
            f"CompiledGravity({self.model.name!r}, gravity={self._gravity.tolist()}, "
            f"base_orientation={self._base.tolist()}, payload={payload})"
        )
