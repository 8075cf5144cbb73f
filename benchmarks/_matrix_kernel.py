"""Ablation: the gravity kernel written with 4x4 homogeneous matrices instead of dual quaternions.

Same passes, same plan-per-joint layout, same numba options and the same care (no row
views, scratch allocated once per call) as ``dqgravity.fast.kernels``; only the algebra
differs. A transform ``[[R, t], [0, 1]]`` is kept as its rotation block R (9 numbers)
and translation t (3), since multiplying by the constant last row is wasted work in
any implementation:

- ``B_i = N_i J_i``: ``R_i = R_N R_J(q_i)`` with Rodrigues' formula for ``R_J`` (one
  sine and one cosine of ``q_i``), ``t_i = t_N + d_i R_N u``;
- gravity ``g_i = R_i^T g_parent``;
- centroid ``A_parent += (m, R_i M + m t_i)``.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numba import njit
from numpy.typing import NDArray

import dqgravity as dqg
from dqgravity.fast.kernels import _passes as dq_passes
from dqgravity.fast.kernels import sincos

__all__ = ["dq_batch_one_lane", "matrix_batch", "matrix_one", "matrix_plan"]

# plan columns: R_N (0:9, row-major), t_N (9:12), R_N u (12:15), u (15:18), pitch (18),
# C_i (19:23), parent (23), type (24)
_COLUMNS = 25
# scratch columns: R_i (0:9), t_i (9:12), g_i (12:15), A_i (15:19)
_WORK = 19


def matrix_plan(model: dqg.Model) -> NDArray[np.float64]:
    """The plan (n, 25) of a model for the matrix kernel."""
    n = model.n
    r = model.joint_neutral[:, :4]
    plan = np.zeros((n, _COLUMNS))
    rot = dqg.qto_matrix(r)
    plan[:, 0:9] = rot.reshape(n, 9)
    plan[:, 9:12] = dqg.dqtranslation(model.joint_neutral)
    plan[:, 12:15] = np.einsum("nij,nj->ni", rot, model.joint_axis)
    plan[:, 15:18] = model.joint_axis
    plan[:, 18] = model.joint_pitch
    plan[:, 19:23] = model.body_centroid
    plan[:, 23] = model.joint_parent
    plan[:, 24] = model.joint_type
    return plan


@njit(cache=True, nogil=True)
def _passes(plan: Any, g0: Any, q: Any, out: Any, j: int, work: Any) -> None:
    # q and out flat (N n,), configuration j at j n, as in dqgravity.fast.kernels._passes
    n = plan.shape[0]
    base = j * n
    for i in range(n):
        qi = q[base + i]
        k = plan[i, 24]
        ux = plan[i, 15]
        uy = plan[i, 16]
        uz = plan[i, 17]
        if k == 1:
            c = 1.0
            s = 0.0
            d = qi
        else:
            s, c = sincos(qi)
            d = plan[i, 18] * qi if k == 2 else 0.0
        v = 1.0 - c
        # Rodrigues: R_J = c I + s [u]x + (1 - c) u u^T
        j00 = c + v * ux * ux
        j01 = v * ux * uy - s * uz
        j02 = v * ux * uz + s * uy
        j10 = v * uy * ux + s * uz
        j11 = c + v * uy * uy
        j12 = v * uy * uz - s * ux
        j20 = v * uz * ux - s * uy
        j21 = v * uz * uy + s * ux
        j22 = c + v * uz * uz
        # R_i = R_N R_J
        for row in range(3):
            a0 = plan[i, 3 * row]
            a1 = plan[i, 3 * row + 1]
            a2 = plan[i, 3 * row + 2]
            work[i, 3 * row] = a0 * j00 + a1 * j10 + a2 * j20
            work[i, 3 * row + 1] = a0 * j01 + a1 * j11 + a2 * j21
            work[i, 3 * row + 2] = a0 * j02 + a1 * j12 + a2 * j22
        work[i, 9] = plan[i, 9] + d * plan[i, 12]
        work[i, 10] = plan[i, 10] + d * plan[i, 13]
        work[i, 11] = plan[i, 11] + d * plan[i, 14]
        p = int(plan[i, 23])
        if p < 0:
            gx = g0[0]
            gy = g0[1]
            gz = g0[2]
        else:
            gx = work[p, 12]
            gy = work[p, 13]
            gz = work[p, 14]
        # g_i = R_i^T g_parent
        work[i, 12] = work[i, 0] * gx + work[i, 3] * gy + work[i, 6] * gz
        work[i, 13] = work[i, 1] * gx + work[i, 4] * gy + work[i, 7] * gz
        work[i, 14] = work[i, 2] * gx + work[i, 5] * gy + work[i, 8] * gz
        work[i, 15] = plan[i, 19]
        work[i, 16] = plan[i, 20]
        work[i, 17] = plan[i, 21]
        work[i, 18] = plan[i, 22]
    for i in range(n - 1, -1, -1):
        m = work[i, 15]
        mx = work[i, 16]
        my = work[i, 17]
        mz = work[i, 18]
        gx = work[i, 12]
        gy = work[i, 13]
        gz = work[i, 14]
        ux = plan[i, 15]
        uy = plan[i, 16]
        uz = plan[i, 17]
        k = plan[i, 24]
        force = -m * (gx * ux + gy * uy + gz * uz)
        if k == 1:
            out[base + i] = force
        else:
            torque = -(
                (my * gz - mz * gy) * ux + (mz * gx - mx * gz) * uy + (mx * gy - my * gx) * uz
            )
            out[base + i] = torque + plan[i, 18] * force if k == 2 else torque
        p = int(plan[i, 23])
        if p >= 0:
            work[p, 15] += m
            work[p, 16] += work[i, 0] * mx + work[i, 1] * my + work[i, 2] * mz + m * work[i, 9]
            work[p, 17] += work[i, 3] * mx + work[i, 4] * my + work[i, 5] * mz + m * work[i, 10]
            work[p, 18] += work[i, 6] * mx + work[i, 7] * my + work[i, 8] * mz + m * work[i, 11]


@njit(cache=True, nogil=True)
def matrix_one(plan: Any, g0: Any, q: Any, out: Any) -> None:
    """Efforts for one configuration ``q`` (n,) into ``out`` (n,)."""
    work = np.empty((q.shape[0], _WORK))
    _passes(plan, g0, q, out, 0, work)


@njit(cache=True, nogil=True)
def matrix_batch(plan: Any, g0: Any, q: Any, out: Any) -> None:
    """Efforts for a batch ``q`` (N, n) into ``out`` (N, n), serially."""
    work = np.empty((q.shape[1], _WORK))
    qf = q.reshape(q.size)
    outf = out.reshape(out.size)
    for j in range(q.shape[0]):
        _passes(plan, g0, qf, outf, j, work)


@njit(cache=True, nogil=True)
def dq_batch_one_lane(plan: Any, g0: Any, q: Any, out: Any) -> None:
    """dqgravity's dual-quaternion passes over a batch one configuration at a time.

    The library's own batch kernel interleaves several configurations; this loop is
    :func:`matrix_batch`'s, so that the two differ only in their algebra.
    """
    work = np.empty((q.shape[1], 14))
    qf = q.reshape(q.size)
    outf = out.reshape(out.size)
    for j in range(q.shape[0]):
        dq_passes(plan, g0[0], g0[1], g0[2], qf, outf, j, work)
