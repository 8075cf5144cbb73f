"""The plan: a model's flat arrays packed one row per joint for the compiled kernels.

A call of the kernels reads one array instead of six (each array a kernel unpacks costs
about as much as a joint of work on a small arm), and the terms of ``N_i`` that do not
depend on ``q`` are computed once here instead of at every call.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, TypeAlias

import numpy as np
from numpy.typing import NDArray

from ..algebra.dual_quaternion import dqtranslation
from ..algebra.quaternion import qmul, qrotate

if TYPE_CHECKING:
    from ..model.model import Model

__all__ = ["PLAN_COLUMNS", "Plan", "make_plan"]

#: Columns of a plan row ``i`` (joint ``i``): ``r_N`` (0:4), the rotation of ``N_i``;
#: ``r_N u`` (4:8), ``u`` as a pure quaternion; ``t_N`` (8:11), the translation of
#: ``N_i``; ``R(r_N) u`` (11:14), the axis in the parent frame; ``u`` (14:17); ``pitch``
#: (17); ``C_i`` (18:22), the body centroid with any payload; ``parent`` (22) and joint
#: type code (23), stored as floats (exact below 2**53). Row ``n`` holds gravity in the
#: base frame ``g_0`` in columns 0:3 (for :class:`dqgravity.CompiledGravity`).
PLAN_COLUMNS = 24

#: A plan: float64, shape (n + 1, PLAN_COLUMNS), C-contiguous; rows as in
#: :data:`PLAN_COLUMNS`.
Plan: TypeAlias = NDArray[np.float64]


def make_plan(
    model: Model, body: NDArray[np.float64] | None = None, g0: NDArray[np.float64] | None = None
) -> Plan:
    """The plan (n + 1, PLAN_COLUMNS) of ``model``.

    ``body`` (n, 4) replaces ``model.body_centroid`` (to include a payload); ``g0`` (3,)
    fills row ``n``. Without either, the result is read-only (it is what
    :attr:`dqgravity.Model.plan` keeps).
    """
    n = model.n
    neutral = model.joint_neutral
    axis = model.joint_axis
    r = neutral[:, :4]
    plan = np.zeros((n + 1, PLAN_COLUMNS))
    plan[:n, 0:4] = r
    plan[:n, 4:8] = qmul(r, np.concatenate([np.zeros((n, 1)), axis], axis=1))
    plan[:n, 8:11] = dqtranslation(neutral)
    plan[:n, 11:14] = qrotate(r, axis)
    plan[:n, 14:17] = axis
    plan[:n, 17] = model.joint_pitch
    plan[:n, 18:22] = model.body_centroid if body is None else body
    plan[:n, 22] = model.joint_parent
    plan[:n, 23] = model.joint_type
    if g0 is not None:
        plan[n, 0:3] = g0
    if body is None and g0 is None:
        plan.setflags(write=False)
    return plan
