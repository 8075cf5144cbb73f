"""The gravity passes in plain Python, for when the compiled core is missing.

Without the C core (no compiler at install time) a call used to run the NumPy reference of
:mod:`dqgravity.reference.gravity`, whose many small array operations cost about a
millisecond for one configuration of a 6-joint arm: too slow for a 1 kHz control loop.
Here the same two passes are written with every dual-quaternion product expanded by hand,
as in the C core (``src/dqgravity/fast/csrc/steps.h``), over a model's constants kept as
Python floats:

1. root to leaves: ``r_i = c r_N + s (r_N u)`` and ``t_i = t_N + d R(r_N) u``, the rotation
   and translation of ``B_i = N_i J_i(q_i)`` (eq. 35-36) with ``c, s = cos, sin(turn q_i /
   2)`` and ``d = slide q_i``, then ``g_i = r_i^* g_parent r_i`` (eq. 34);
2. leaves to root: the efforts of eq. 28-29, ``turn * torque + slide * force`` (the rule of
   :func:`dqgravity.model.joint_types.joint_rates`), from the finished ``A_i``, which then
   moves into its parent as ``(m, m t_i + r_i M r_i^*)`` (eq. 24, 32-33).

The same function serves one configuration (``q_i`` Python floats, ``math.sin``: a scalar
operation costs tens of nanoseconds where a NumPy one costs a microsecond) and a batch
(``q_i`` columns of shape (N,), ``numpy.sin``: each operation then covers the whole batch).
Results agree with the reference to about 1e-15 (tested to 1e-12).

Validation is that of the reference (the same functions, in the same order), so errors and
warnings are the same; the constants of a model are computed once and kept, immutable, in
:data:`_MODEL_STATES`, and those of a :class:`~dqgravity.CompiledGravity` when it is set.
"""

from __future__ import annotations

import math
import threading
import weakref
from collections.abc import Callable
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from .._typing import Array
from ..model.defaults import (
    DEFAULT_BASE_ORIENTATION,
    DEFAULT_GRAVITY,
    model_gravity,
    pose_arguments,
)
from ..model.validate import check_q, payload_bodies
from ..reference import gravity as _reference
from .plan import PLAN_LAYOUT, Plan

if TYPE_CHECKING:
    from ..model.model import Model

__all__ = ["State", "gravity_torques", "kernel_efforts", "passes", "state_of_plan"]

#: What the pass from the root reads of a joint, as Python floats: ``r_N`` (4), ``r_N u``
#: (4), ``t_N`` (3), ``R(r_N) u`` (3), ``turn / 2``, ``slide``, and the parent (an int, -1
#: for the base).
Down = tuple[
    float, float, float, float, float, float, float, float, float, float, float,
    float, float, float, float, float, int,
]  # fmt: skip

#: What the pass from the leaves reads of a joint: ``turn u`` (3), ``slide u`` (3), whose
#: products with the torque and force terms make the effort, whether each is not zero, and
#: the parent.
Up = tuple[float, float, float, float, float, float, bool, bool, int]

#: A body centroid ``(m, m cx, m cy, m cz)`` as Python floats.
Body = tuple[float, float, float, float]


class State(NamedTuple):
    """Everything a call reads besides ``q``, as Python floats; immutable, so that a kernel
    swaps a new one in with one assignment and a call reads it once."""

    down: tuple[Down, ...]
    up: tuple[Up, ...]
    bodies: tuple[Body, ...]
    g0: tuple[float, float, float]


def _joints_of_plan(plan: Plan, n: int) -> tuple[tuple[Down, ...], tuple[Up, ...]]:
    """The joint constants of the plan's first ``n`` rows (:data:`~.plan.PLAN_COLUMNS`)."""
    col = PLAN_LAYOUT
    turn, slide = plan[:n, col["turn"]][:, 0], plan[:n, col["slide"]][:, 0]
    placement = [plan[:n, col[name]] for name in ("rn", "rnu", "tn", "ru")]
    down = np.concatenate([*placement, 0.5 * turn[:, None], slide[:, None]], axis=1)
    axis = plan[:n, col["u"]]
    up = np.concatenate([turn[:, None] * axis, slide[:, None] * axis], axis=1)
    parents = plan[:n, col["parent"]][:, 0].astype(np.int64).tolist()
    flags = zip((turn != 0).tolist(), (slide != 0).tolist(), parents, strict=True)
    return (
        tuple((*row, p) for row, p in zip(down.tolist(), parents, strict=True)),
        tuple((*row, *f) for row, f in zip(up.tolist(), flags, strict=True)),
    )


def _bodies(body: Array) -> tuple[Body, ...]:
    return tuple(tuple(row) for row in body.tolist())


def state_of_plan(plan: Plan) -> State:
    """The state of a plan (n + 1, PLAN_COLUMNS) whose row ``n`` holds ``g_0``
    (:func:`dqgravity.fast.plan.make_plan`), as :class:`~dqgravity.CompiledGravity` keeps."""
    n = plan.shape[0] - 1
    g0 = plan[n, 0:3].tolist()
    body = plan[:n, PLAN_LAYOUT["body"]]
    return State(*_joints_of_plan(plan, n), _bodies(body), (g0[0], g0[1], g0[2]))


#: Each model's state for the default gravity and base orientation without payload, made on
#: first use. A model is immutable, so the entry never goes stale; it goes with the model.
_MODEL_STATES: weakref.WeakKeyDictionary[Model, State] = weakref.WeakKeyDictionary()
_MODEL_STATES_LOCK = threading.Lock()


def _model_state(model: Model) -> State:
    state = _MODEL_STATES.get(model)
    if state is None:
        g0 = _reference.checked_base_gravity(model.default_gravity, DEFAULT_BASE_ORIENTATION)
        g = g0.tolist()
        down, up = _joints_of_plan(model.plan, model.n)
        state = State(down, up, _bodies(model.body_centroid), (g[0], g[1], g[2]))
        with _MODEL_STATES_LOCK:
            state = _MODEL_STATES.setdefault(model, state)
    return state


def _checked_q(model: Model, q: ArrayLike) -> Array:
    """:func:`dqgravity.model.validate.check_q` of ``q``, which raises its errors; a single
    configuration that is plainly valid skips its NumPy finiteness test (5 us, as long as
    the passes themselves)."""
    if type(q) is np.ndarray and q.dtype == np.float64 and q.shape == (model.n,):
        # a finite sum has finite terms; an overflowing one only takes the long way
        if math.isfinite(sum(q.tolist())):
            return q
    return check_q(model, q)


def _prepare(model: Model, q: ArrayLike, pose: dict[str, Any], name: str) -> tuple[Array, State]:
    """Validated ``q`` (..., n) and the state of the call with the pose arguments ``pose``
    (``gravity``, ``base_orientation``, ``payload``, each defaulted): the checks of
    :func:`dqgravity.reference.gravity.prepare`, in its order, on the same functions."""
    gravity, base_orientation, payload = pose_arguments(name, pose)
    qa = _checked_q(model, q)
    state = _model_state(model)
    if gravity is not DEFAULT_GRAVITY or base_orientation is not DEFAULT_BASE_ORIENTATION:
        g = _reference.checked_base_gravity(
            model_gravity(model, gravity), base_orientation
        ).tolist()
        state = state._replace(g0=(g[0], g[1], g[2]))
    if payload is not None:
        state = state._replace(bodies=_bodies(payload_bodies(model, payload)))
    return qa, state


def _run(
    state: State, q: list[Any], sin: Callable[[Any], Any], cos: Callable[[Any], Any]
) -> tuple[list[Any], list[list[Any]], list[tuple[Any, Any, Any]]]:
    """Both passes: efforts (n), accumulated centroids (n lists of 4) and ``g_i`` (n
    triples), of ``q`` (n), each entry a float or an array over the batch."""
    g0 = state.g0
    frames: list[tuple[Any, Any, Any, Any, Any, Any, Any]] = []
    grav: list[tuple[Any, Any, Any]] = []
    keep_frame, keep_gravity = frames.append, grav.append
    # root to leaves: B_i's rotation r and translation t, and g_i = r^* g_parent r
    for (nw, nx, ny, nz, uw, ux, uy, uz, tx, ty, tz, vx, vy, vz, half, slide, p), qi in zip(
        state.down, q, strict=True
    ):
        if half:
            c = cos(half * qi)
            s = sin(half * qi)
            rw = c * nw + s * uw
            rx = c * nx + s * ux
            ry = c * ny + s * uy
            rz = c * nz + s * uz
        else:  # a prismatic joint does not turn: r = r_N
            rw, rx, ry, rz = nw, nx, ny, nz
        gx, gy, gz = g0 if p < 0 else grav[p]
        # r^* g r = g - w e + v x e with e = 2 v x g, v the vector part of r
        ex = 2.0 * (ry * gz - rz * gy)
        ey = 2.0 * (rz * gx - rx * gz)
        ez = 2.0 * (rx * gy - ry * gx)
        keep_gravity(
            (
                gx - rw * ex + (ry * ez - rz * ey),
                gy - rw * ey + (rz * ex - rx * ez),
                gz - rw * ez + (rx * ey - ry * ex),
            )
        )
        if slide:
            d = slide * qi
            keep_frame((rw, rx, ry, rz, tx + d * vx, ty + d * vy, tz + d * vz))
        else:
            keep_frame((rw, rx, ry, rz, tx, ty, tz))
    acc = [list(body) for body in state.bodies]
    n = len(acc)
    tau: list[Any] = [0.0] * n
    up = state.up
    # leaves to root: A_i is complete (its children added) when its turn comes
    for i in range(n - 1, -1, -1):
        wx, wy, wz, zx, zy, zz, turns, slides, p = up[i]
        m, mx, my, mz = acc[i]
        gx, gy, gz = grav[i]
        # turn * torque + slide * force = -(M x g) . (turn u) - m g . (slide u) (eq. 28-29),
        # each term left out where it is zero
        if turns:
            effort = (my * gz - mz * gy) * wx + (mz * gx - mx * gz) * wy + (mx * gy - my * gx) * wz
            if slides:
                effort = effort + m * (gx * zx + gy * zy + gz * zz)
        else:
            effort = m * (gx * zx + gy * zy + gz * zz)
        tau[i] = -effort
        if p >= 0:
            rw, rx, ry, rz, tx, ty, tz = frames[i]
            # r M r^* = M + w e + v x e with e = 2 v x M; plus m t (eq. 24)
            ex = 2.0 * (ry * mz - rz * my)
            ey = 2.0 * (rz * mx - rx * mz)
            ez = 2.0 * (rx * my - ry * mx)
            above = acc[p]
            above[0] = above[0] + m
            above[1] = above[1] + (mx + rw * ex + (ry * ez - rz * ey) + m * tx)
            above[2] = above[2] + (my + rw * ey + (rz * ex - rx * ez) + m * ty)
            above[3] = above[3] + (mz + rw * ez + (rx * ey - ry * ex) + m * tz)
    return tau, acc, grav


#: Batches of at most this many rows run row by row on Python floats: the columns' NumPy
#: operations cost about a microsecond each whatever the batch, the floats' about 2 us per
#: joint and row (a UR5: 14 us a row against 390 us for a batch of any size up to 100).
_ROW_BY_ROW = 16


def _columns(qa: Array, rows: int, n: int) -> list[Any]:
    return list(np.ascontiguousarray(qa.reshape(rows, n).T))


def _efforts(state: State, qa: Array) -> Array:
    """Efforts (..., n) of validated ``q`` (..., n)."""
    n = len(state.down)
    if qa.ndim == 1:
        return np.array(_run(state, qa.tolist(), math.sin, math.cos)[0], dtype=np.float64)
    rows = int(np.prod(qa.shape[:-1], dtype=np.int64))
    out = np.empty((rows, n))
    if rows <= _ROW_BY_ROW:
        for k, row in enumerate(qa.reshape(rows, n).tolist()):
            out[k] = _run(state, row, math.sin, math.cos)[0]
    else:
        for i, value in enumerate(_run(state, _columns(qa, rows, n), np.sin, np.cos)[0]):
            out[:, i] = value
    return out.reshape(qa.shape)


def _all(state: State, qa: Array) -> tuple[Array, Array, Array]:
    """Efforts (..., n), accumulated centroids (..., n, 4) and ``g_i`` (..., n, 3)."""
    n = len(state.down)
    batch = qa.shape[:-1]
    if qa.ndim == 1:
        tau, acc, grav = _run(state, qa.tolist(), math.sin, math.cos)
        return (
            np.array(tau, dtype=np.float64),
            np.array(acc, dtype=np.float64).reshape(n, 4),
            np.array(grav, dtype=np.float64).reshape(n, 3),
        )
    rows = int(np.prod(batch, dtype=np.int64))
    tau, acc, grav = _run(state, _columns(qa, rows, n), np.sin, np.cos)
    out, a, g = np.empty((rows, n)), np.empty((rows, n, 4)), np.empty((rows, n, 3))
    for i in range(n):
        out[:, i] = tau[i]
        for k in range(4):
            a[:, i, k] = acc[i][k]  # a mass is the same for every row: broadcast
        for k in range(3):
            g[:, i, k] = grav[i][k]
    return out.reshape(batch + (n,)), a.reshape(batch + (n, 4)), g.reshape(batch + (n, 3))


def gravity_torques(model: Model, q: ArrayLike, **pose: Any) -> Array:
    """:func:`dqgravity.reference.gravity.gravity_torques` (same arguments, errors and
    result to round-off), in plain Python for one configuration, by columns for a batch. A
    model with ball joints runs the reference itself."""
    if len(model.ball_rows):
        return _reference.gravity_torques(model, q, **pose)
    qa, state = _prepare(model, q, pose, "gravity_torques")
    return _efforts(state, qa)


def passes(model: Model, q: ArrayLike, **pose: Any) -> tuple[Array, Array, Array]:
    """:func:`dqgravity.reference.gravity.passes`: efforts (..., n), accumulated centroids
    (..., n, 4) and ``g_i`` (..., n, 3), as :func:`gravity_torques` runs them."""
    if len(model.ball_rows):
        return _reference.passes(model, q, **pose)
    qa, state = _prepare(model, q, pose, "passes")
    return _all(state, qa)


def kernel_efforts(state: State, qa: Array, out: Array) -> None:
    """Efforts of validated ``qa`` (n,) or (N, n) into ``out`` of the same shape: the call
    of a :class:`~dqgravity.CompiledGravity` whose :class:`State` is ``state``."""
    if qa.ndim == 1:
        out[:] = _run(state, qa.tolist(), math.sin, math.cos)[0]
    else:
        out[...] = _efforts(state, qa)
