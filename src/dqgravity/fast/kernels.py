"""The gravity algorithm compiled with numba: the fast path behind every public call.

The kernels run the same two passes as the NumPy reference (:mod:`dqgravity.reference.gravity`),
one configuration at a time, with every dual-quaternion product written out by hand:

1. root to leaves, ``B_i = N_i J_i`` (eq. 35-36), kept as its rotation
   ``r_i = r_N (c + s u) = c r_N + s (r_N u)`` with ``c, s = cos, sin(q_i / 2)`` and its
   translation ``t_i = t_N + d_i R(r_N) u`` (the translation of ``N_i`` plus the joint's
   slide ``d_i``), then gravity ``g_i = r_i^* g_parent r_i`` (eq. 34);
2. leaves to root, the effort of joint ``i`` from its finished accumulated centroid
   ``A_i`` (eq. 28-29), then ``A_parent += B_i A_i B_i^{-*}`` (eq. 32-33): the mass is
   unchanged and the moment ``M = m c`` becomes ``m t_i + r_i M r_i^*`` (eq. 24).

The model enters as a *plan*, one float64 array of shape (n, PLAN_COLUMNS) that
:func:`make_plan` builds from the model's flat arrays (``joint_neutral``, ``joint_axis``,
``joint_pitch``, ``joint_parent``, ``joint_type`` and ``body_centroid`` plus the payload):
one row per joint, so that a call unboxes four arrays instead of nine (each costs about
70 ns, as much as a joint) and the terms of ``N_i`` that do not depend on ``q`` are
computed once. Parent indices and type codes are stored as floats, exact below 2**53.

Arguments of every kernel: ``plan`` (n, 24); ``g0`` (3,), gravity in the base frame
``O_0``; ``q`` (n,) or (N, n) [rad or m], C-contiguous; ``out`` of the shape of ``q``,
overwritten with the efforts [N m or N]. The kernels trust their arguments (the public
functions validate them) and allocate one scratch array per call (per thread block in the
parallel batch), never per configuration. Arrays are indexed directly rather than through
row views: a view costs two atomic reference-count updates, which tripled the time per
joint. ``fastmath`` stays off so that results agree with NumPy to about 1e-12; ``nogil``
lets several threads run a kernel at once, each with its own ``out``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any, TypeVar, cast

import numpy as np
from numba import njit, prange
from numba.extending import overload

__all__ = [
    "LANES",
    "LANES_MAX_JOINTS",
    "PARALLEL_MIN_WORK",
    "PLAN_COLUMNS",
    "centroids_gravity_batch",
    "gravity_batch",
    "gravity_batch_parallel",
    "gravity_one",
    "hot",
    "sincos",
]

# Joint type codes, as in _model.py (numba freezes module globals as constants).
_PRISMATIC = 1
_HELICAL = 2

#: Plan columns: r_N (0:4), r_N u (4:8), t_N (8:11), R(r_N) u (11:14), u (14:17),
#: pitch (17), C_i (18:22), parent (22), type (23).
PLAN_COLUMNS = 24

#: Batches with at least this many joint evaluations (configurations x joints) run on
#: every core; below it, starting the threads costs more than it saves.
PARALLEL_MIN_WORK = 6000

# Scratch columns per joint: r_i (0:4), t_i (4:7), g_i (7:10), A_i (10:14).
_WORK = 14

_jit: dict[str, Any] = {"cache": True, "nogil": True, "fastmath": False, "error_model": "numpy"}

_F = TypeVar("_F", bound=Callable[..., Any])


def _compile(**options: Any) -> Callable[[_F], _F]:
    """``numba.njit`` with the options above, typed for mypy."""
    return cast(Callable[[_F], _F], njit(**_jit, **options))


# sin and cos for the kernels: the C library's cost about 25 ns a pair here, as much as
# the rest of a joint's work. Cody-Waite reduction by pi/2 in three parts (as fdlibm's, the
# first two with 33 bits, so that k * part is exact for |k| < 2**20) and fdlibm's minimax
# polynomials on [-pi/4, pi/4]; within 2 ulp of the C library for |x| < 1e5, which is
# where they are used; anything else goes to the C library.
_TWO_OVER_PI = 0.63661977236758134308
_PIO2_1 = 1.57079632673412561417e00
_PIO2_2 = 6.07710050630396597660e-11
_PIO2_3 = 2.02226624871116645580e-21
_S1 = -1.66666666666666324348e-01
_S2 = 8.33333333332248946124e-03
_S3 = -1.98412698298579493134e-04
_S4 = 2.75573137070700676789e-06
_S5 = -2.50507602534068634195e-08
_S6 = 1.58969099521155010221e-10
_C1 = 4.16666666666666019037e-02
_C2 = -1.38888888888741095749e-03
_C3 = 2.48015872894767294178e-05
_C4 = -2.75573143513906633035e-07
_C5 = 2.08757232129817482790e-09
_C6 = -1.13596475577881948265e-11
SINCOS_RANGE = 1e5


@_compile()
def sincos(x: float) -> tuple[float, float]:
    """``(sin x, cos x)``, fast for ``|x| < SINCOS_RANGE``, the C library's elsewhere."""
    if not abs(x) < SINCOS_RANGE:  # also NaN and infinity
        return math.sin(x), math.cos(x)
    k = math.floor(x * _TWO_OVER_PI + 0.5)
    r = ((x - k * _PIO2_1) - k * _PIO2_2) - k * _PIO2_3
    z = r * r
    sr = r + r * z * (_S1 + z * (_S2 + z * (_S3 + z * (_S4 + z * (_S5 + z * _S6)))))
    cr = 1.0 - 0.5 * z + z * z * (_C1 + z * (_C2 + z * (_C3 + z * (_C4 + z * (_C5 + z * _C6)))))
    quadrant = int(k) & 3
    if quadrant == 0:
        return sr, cr
    if quadrant == 1:
        return cr, -sr
    if quadrant == 2:
        return -sr, -cr
    return -cr, sr


@_compile()
def _passes(
    plan: Any, g0x: float, g0y: float, g0z: float, q: Any, out: Any, j: int, work: Any
) -> int:
    """Both passes for configuration ``j``, written to ``out``; ``work`` (n, 14).

    ``q`` and ``out`` are flat (N n,): configuration ``j`` is ``q[j n : (j + 1) n]``, so
    that one configuration needs no view (a reshape costs numba about 250 ns, as much as
    the passes of a 6-joint arm); ``g0x, g0y, g0z`` is gravity in the base frame. On
    return ``work[:, 7:10]`` holds ``g_i`` and ``work[:, 10:14]`` holds ``A_i``. Returns
    how many entries of configuration ``j`` are NaN or infinite, a free check for the
    caller.
    """
    n = plan.shape[0] - 1
    row = j * n
    bad = 0
    # root to leaves: B_i and g_i; a parent's gravity is ready before its children need it
    for i in range(n):
        qi = q[row + i]
        if not math.isfinite(qi):
            bad += 1
        k = plan[i, 23]
        if k == _PRISMATIC:
            c = 1.0
            s = 0.0
            d = qi
        else:
            s, c = sincos(0.5 * qi)
            d = plan[i, 17] * qi if k == _HELICAL else 0.0
        # r_i = c r_N + s r_N u: the direct part of N_i J_i
        rw = c * plan[i, 0] + s * plan[i, 4]
        rx = c * plan[i, 1] + s * plan[i, 5]
        ry = c * plan[i, 2] + s * plan[i, 6]
        rz = c * plan[i, 3] + s * plan[i, 7]
        p = int(plan[i, 22])
        if p < 0:
            gx = g0x
            gy = g0y
            gz = g0z
        else:
            gx = work[p, 7]
            gy = work[p, 8]
            gz = work[p, 9]
        # g_i = r_i^* g r_i = g - w e + v x e with e = 2 v x g, v the vector part of r_i
        ex = 2.0 * (ry * gz - rz * gy)
        ey = 2.0 * (rz * gx - rx * gz)
        ez = 2.0 * (rx * gy - ry * gx)
        work[i, 0] = rw
        work[i, 1] = rx
        work[i, 2] = ry
        work[i, 3] = rz
        work[i, 4] = plan[i, 8] + d * plan[i, 11]
        work[i, 5] = plan[i, 9] + d * plan[i, 12]
        work[i, 6] = plan[i, 10] + d * plan[i, 13]
        work[i, 7] = gx - rw * ex + (ry * ez - rz * ey)
        work[i, 8] = gy - rw * ey + (rz * ex - rx * ez)
        work[i, 9] = gz - rw * ez + (rx * ey - ry * ex)
        work[i, 10] = plan[i, 18]
        work[i, 11] = plan[i, 19]
        work[i, 12] = plan[i, 20]
        work[i, 13] = plan[i, 21]
    # leaves to root: A_i is complete once every child (index > i) has been added
    for i in range(n - 1, -1, -1):
        m = work[i, 10]
        mx = work[i, 11]
        my = work[i, 12]
        mz = work[i, 13]
        gx = work[i, 7]
        gy = work[i, 8]
        gz = work[i, 9]
        ux = plan[i, 14]
        uy = plan[i, 15]
        uz = plan[i, 16]
        k = plan[i, 23]
        # eq. 28-29: tau = -(dual(A) x g) . u, f = -direct(A) g . u
        force = -m * (gx * ux + gy * uy + gz * uz)
        if k == _PRISMATIC:
            out[row + i] = force
        else:
            torque = -(
                (my * gz - mz * gy) * ux + (mz * gx - mx * gz) * uy + (mx * gy - my * gx) * uz
            )
            out[row + i] = torque + plan[i, 17] * force if k == _HELICAL else torque
        p = int(plan[i, 22])
        if p >= 0:
            rw = work[i, 0]
            rx = work[i, 1]
            ry = work[i, 2]
            rz = work[i, 3]
            # r M r^* = M + w e + v x e with e = 2 v x M; then add m t (eq. 24)
            ex = 2.0 * (ry * mz - rz * my)
            ey = 2.0 * (rz * mx - rx * mz)
            ez = 2.0 * (rx * my - ry * mx)
            work[p, 10] += m
            work[p, 11] += mx + rw * ex + (ry * ez - rz * ey) + m * work[i, 4]
            work[p, 12] += my + rw * ey + (rz * ex - rx * ez) + m * work[i, 5]
            work[p, 13] += mz + rw * ez + (rx * ey - ry * ex) + m * work[i, 6]
    return bad


#: Configurations a batch kernel interleaves: the passes are chains of dependent
#: operations joint after joint, and running LANES independent configurations side by side
#: lets the processor overlap them (about 1.4x the throughput on a 6-joint arm).
LANES = 8
#: Above this many joints the scratch of interleaved configurations (LANES * n * 14 * 8
#: bytes) outgrows the cache and gains little; bigger models run one configuration at a time.
LANES_MAX_JOINTS = 1024


@_compile()
def _passes_lanes(
    plan: Any, g0x: float, g0y: float, g0z: float, q: Any, out: Any, j0: int, work: Any, sc: Any
) -> int:
    """:func:`_passes` for configurations ``j0 .. j0 + LANES - 1`` side by side.

    ``work`` (n, 14, LANES) holds the same columns as in :func:`_passes`, one lane per
    configuration; ``sc`` (3, LANES) is scratch for cos, sin and the slide. The same
    operations in the same order: results are identical to :func:`_passes`.
    """
    n = plan.shape[0] - 1
    bad = 0
    for i in range(n):
        k = plan[i, 23]
        p = int(plan[i, 22])
        for b in range(LANES):
            qi = q[(j0 + b) * n + i]
            if not math.isfinite(qi):
                bad += 1
            if k == _PRISMATIC:
                c = 1.0
                s = 0.0
                d = qi
            else:
                s, c = sincos(0.5 * qi)
                d = plan[i, 17] * qi if k == _HELICAL else 0.0
            sc[0, b] = c
            sc[1, b] = s
            sc[2, b] = d
        for b in range(LANES):
            c = sc[0, b]
            s = sc[1, b]
            d = sc[2, b]
            rw = c * plan[i, 0] + s * plan[i, 4]
            rx = c * plan[i, 1] + s * plan[i, 5]
            ry = c * plan[i, 2] + s * plan[i, 6]
            rz = c * plan[i, 3] + s * plan[i, 7]
            if p < 0:
                gx = g0x
                gy = g0y
                gz = g0z
            else:
                gx = work[p, 7, b]
                gy = work[p, 8, b]
                gz = work[p, 9, b]
            ex = 2.0 * (ry * gz - rz * gy)
            ey = 2.0 * (rz * gx - rx * gz)
            ez = 2.0 * (rx * gy - ry * gx)
            work[i, 0, b] = rw
            work[i, 1, b] = rx
            work[i, 2, b] = ry
            work[i, 3, b] = rz
            work[i, 4, b] = plan[i, 8] + d * plan[i, 11]
            work[i, 5, b] = plan[i, 9] + d * plan[i, 12]
            work[i, 6, b] = plan[i, 10] + d * plan[i, 13]
            work[i, 7, b] = gx - rw * ex + (ry * ez - rz * ey)
            work[i, 8, b] = gy - rw * ey + (rz * ex - rx * ez)
            work[i, 9, b] = gz - rw * ez + (rx * ey - ry * ex)
            work[i, 10, b] = plan[i, 18]
            work[i, 11, b] = plan[i, 19]
            work[i, 12, b] = plan[i, 20]
            work[i, 13, b] = plan[i, 21]
    for i in range(n - 1, -1, -1):
        ux = plan[i, 14]
        uy = plan[i, 15]
        uz = plan[i, 16]
        k = plan[i, 23]
        pitch = plan[i, 17]
        p = int(plan[i, 22])
        for b in range(LANES):
            m = work[i, 10, b]
            mx = work[i, 11, b]
            my = work[i, 12, b]
            mz = work[i, 13, b]
            gx = work[i, 7, b]
            gy = work[i, 8, b]
            gz = work[i, 9, b]
            force = -m * (gx * ux + gy * uy + gz * uz)
            if k == _PRISMATIC:
                out[(j0 + b) * n + i] = force
            else:
                torque = -(
                    (my * gz - mz * gy) * ux + (mz * gx - mx * gz) * uy + (mx * gy - my * gx) * uz
                )
                out[(j0 + b) * n + i] = torque + pitch * force if k == _HELICAL else torque
            if p >= 0:
                rw = work[i, 0, b]
                rx = work[i, 1, b]
                ry = work[i, 2, b]
                rz = work[i, 3, b]
                ex = 2.0 * (ry * mz - rz * my)
                ey = 2.0 * (rz * mx - rx * mz)
                ez = 2.0 * (rx * my - ry * mx)
                work[p, 10, b] += m
                work[p, 11, b] += mx + rw * ex + (ry * ez - rz * ey) + m * work[i, 4, b]
                work[p, 12, b] += my + rw * ey + (rz * ex - rx * ez) + m * work[i, 5, b]
                work[p, 13, b] += mz + rw * ez + (rx * ey - ry * ex) + m * work[i, 6, b]
    return bad


@_compile()
def _rows(plan: Any, g0: Any, q: Any, out: Any, start: int, stop: int) -> int:
    """Configurations ``start .. stop - 1`` of flat ``q``: LANES at a time, then singly."""
    n = plan.shape[0] - 1
    gx = g0[0]
    gy = g0[1]
    gz = g0[2]
    bad = 0
    j = start
    if n <= LANES_MAX_JOINTS and stop - start >= LANES:
        lanes = np.empty((n, _WORK, LANES))
        sc = np.empty((3, LANES))
        while j + LANES <= stop:
            bad += _passes_lanes(plan, gx, gy, gz, q, out, j, lanes, sc)
            j += LANES
    work = np.empty((n, _WORK))
    while j < stop:
        bad += _passes(plan, gx, gy, gz, q, out, j, work)
        j += 1
    return bad


@_compile()
def gravity_one(plan: Any, g0: Any, q: Any, out: Any) -> int:
    """Efforts for one configuration, ``q`` and ``out`` (n,).

    Returns the NaN/inf count of ``q``, or -1 without computing if a length is wrong.
    """
    n = plan.shape[0] - 1
    if q.shape[0] != n or out.shape[0] != n:
        return -1
    work = np.empty((n, _WORK))
    return _passes(plan, g0[0], g0[1], g0[2], q, out, 0, work)


@_compile()
def gravity_batch(plan: Any, g0: Any, q: Any, out: Any) -> int:
    """Efforts for a batch, serially: ``q`` and ``out`` (N, n); returns the NaN/inf count."""
    if q.shape[1] != plan.shape[0] - 1 or out.shape != q.shape:
        return -1
    return _rows(plan, g0, q.reshape(q.size), out.reshape(out.size), 0, q.shape[0])


@_compile(parallel=True)
def gravity_batch_parallel(plan: Any, g0: Any, q: Any, out: Any, blocks: int) -> int:
    """Efforts for a batch (N, n) cut into ``blocks`` contiguous blocks run in parallel.

    Each block allocates its own scratch, so that no two threads share one. Returns the
    NaN/inf count.
    """
    if q.shape[1] != plan.shape[0] - 1 or out.shape != q.shape:
        return -1
    big = q.shape[0]
    qf = q.reshape(q.size)
    outf = out.reshape(out.size)
    bad = 0
    for b in prange(blocks):
        bad += _rows(plan, g0, qf, outf, b * big // blocks, (b + 1) * big // blocks)
    return bad


@_compile()
def centroids_gravity_batch(
    plan: Any, g0: Any, q: Any, out: Any, centroids: Any, gravity: Any
) -> int:
    """Efforts (N, n), accumulated centroids ``A_i`` (N, n, 4) and ``g_i`` (N, n, 3)."""
    n = q.shape[1]
    if n != plan.shape[0] - 1 or out.shape != q.shape:
        return -1
    work = np.empty((n, _WORK))
    qf = q.reshape(q.size)
    outf = out.reshape(out.size)
    bad = 0
    for j in range(q.shape[0]):
        bad += _passes(plan, g0[0], g0[1], g0[2], qf, outf, j, work)
        for i in range(n):
            for c in range(4):
                centroids[j, i, c] = work[i, 10 + c]
            for c in range(3):
                gravity[j, i, c] = work[i, 7 + c]
    return bad


def _flat(a: Any) -> Any:
    """``a`` as a flat array: itself if it has one dimension (no view), else a reshape."""
    return a.reshape(a.size)


@overload(_flat)
def _flat_typed(a: Any) -> Any:
    if a.ndim == 1:

        def same(a: Any) -> Any:
            return a

        return same
    return _flat


def _gravity_hot(plan: Any, q: Any, out: Any) -> int:
    """Efforts for ``q`` (n,) or (N, n) with ``g0`` from the plan's last row, serially.

    Returns the NaN/inf count, -1 for a wrong shape, or -2 without computing for a batch
    big enough for :func:`gravity_batch_parallel` (at least ``PARALLEL_MIN_WORK`` joint
    evaluations).
    """
    n = plan.shape[0] - 1
    if q.shape[q.ndim - 1] != n or out.shape != q.shape:
        return -1
    if q.ndim == 2 and q.shape[0] > 1 and q.size >= PARALLEL_MIN_WORK:
        return -2
    rows = q.shape[0] if q.ndim == 2 else 1
    if rows == 1:
        work = np.empty((n, _WORK))
        return _passes(plan, plan[n, 0], plan[n, 1], plan[n, 2], _flat(q), _flat(out), 0, work)
    return _rows(plan, plan[n, 0:3], _flat(q), _flat(out), 0, rows)


_hot: list[Any] = []


def hot() -> Any:
    """The kernel ``(plan, q, out) -> NaN count`` of :class:`~dqgravity.CompiledGravity`.

    Compiled (or loaded from the cache) on first use for C-contiguous float64 ``q`` and
    ``out`` of one or two dimensions only, with further compilation disabled: any other
    argument raises ``TypeError`` at once, in about the time of a successful dispatch,
    and the caller converts it.
    """
    if not _hot:
        from numba import types

        plan_t = types.Array(types.float64, 2, "C")
        sigs = [
            types.int64(
                plan_t, types.Array(types.float64, d, "C"), types.Array(types.float64, d, "C")
            )
            for d in (1, 2)
        ]
        dispatcher = njit(sigs, **_jit)(_gravity_hot)
        dispatcher.disable_compile()
        _hot.append(dispatcher)
    return _hot[0]
