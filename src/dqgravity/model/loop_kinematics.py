"""The constraint of closed loops and its analytic Jacobian (:mod:`.loops`).

:func:`constraint` is the readable specification, dual quaternions over the whole tree
(checked against MuJoCo's ``efc_pos`` and ``efc_J``); :class:`LoopChain` evaluates the same
connects with rotation matrices over the joints that move some end of a loop, every end at
once, which is what Newton's method of :class:`~.loops.LoopClosure` runs at each step.
:class:`TendonRows` are the equations of tendon equalities (MJCF ``<equality tendon>``
between fixed tendons): polynomials in linear combinations of the joints' positions.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np

from .._errors import ModelError
from .._typing import Array, IntArray
from ..algebra.dual_quaternion import dqfrom_rt, dqmul, dqtransform_point, dqtranslation
from ..algebra.quaternion import (
    qconj,
    qfrom_axis_angle,
    qmul,
    qrotate,
    qrotate_inverse,
    qto_matrix,
)
from .joint_types import joint_rates

#: A :class:`~dqgravity.Model` and a :class:`~.loops.Loop` (not imported: ``model.py``
#: imports ``loops.py``, which imports this module).
Model = Any
Loop = Any

__all__ = [
    "LoopChain",
    "LoopEnd",
    "PackedEnds",
    "TendonRows",
    "ancestors",
    "check_tendon",
    "constraint",
    "tendon_equation",
]


def _joint_poses(tree: Model, q: Array) -> Array:
    """``X_j = X_parent N_j J_j(q_j)`` (..., n, 8), every joint frame in the base frame
    (eq. 12, 35-36)."""
    turn, slide = joint_rates(tree.joint_type, tree.joint_pitch)
    axis = tree.joint_axis
    b = dqmul(
        tree.joint_neutral,
        dqfrom_rt(qfrom_axis_angle(axis, turn * q), (slide * q)[..., None] * axis),
    )
    x = np.empty_like(b)
    # root to leaves: a parent's pose is known before its children's
    for j, p in enumerate(tree.joint_parent):
        x[..., j, :] = b[..., j, :] if p < 0 else dqmul(x[..., p, :], b[..., j, :])
    return x


def ancestors(tree: Model, link: int) -> Array:
    """Which joints (n,) move ``link``: its joint and that joint's ancestors."""
    out = np.zeros(tree.n)
    j = int(tree.link_joint[link])
    while j >= 0:
        out[j] = 1.0
        j = int(tree.joint_parent[j])
    return out


def _cross(a: Array, b: Array) -> Array:
    """``a x b`` over the last axis (3), broadcasting (``np.cross`` costs more on the
    small arrays of one configuration)."""
    out: Array = a.take(_NEXT, -1) * b.take(_LAST, -1) - a.take(_LAST, -1) * b.take(_NEXT, -1)
    return out


_NEXT, _LAST = [1, 2, 0], [2, 0, 1]
_EYE = np.eye(3)


@dataclass(frozen=True, eq=False)
class LoopEnd:
    """One end of a loop: the link, its anchor, which joints move it."""

    link: int
    anchor: Array  # (3,)
    moved_by: Array  # (n,) 1.0 where a joint moves the link

    def frame(self, tree: Model, x: Array) -> tuple[Array, Array]:
        """The anchor point (..., 3) and the link's orientation (..., 4), base frame."""
        j = int(tree.link_joint[self.link])
        placement = tree.link_placement[self.link]
        pose = placement if j < 0 else dqmul(x[..., j, :], placement)
        pose = np.broadcast_to(pose, x.shape[:-2] + (8,))
        return dqtransform_point(pose, self.anchor), pose[..., :4]

    def rates(self, turn: Array, axis: Array, origin: Array, point: Array) -> tuple[Array, Array]:
        """``dp/dq`` and ``domega/dq`` (..., 3, n) of the anchor point."""
        w = turn[:, None] * axis * self.moved_by[:, None]  # (..., n, 3) angular
        v = _cross(w, point[..., None, :] - origin)
        return v, w


def constraint(
    tree: Model, sides: Sequence[tuple[Loop, LoopEnd, LoopEnd]], q_tree: Array
) -> tuple[Array, Array]:
    """``c`` (..., m) and ``A = dc/dq_tree`` (..., m, n_tree) of the loops at ``q_tree``.

    ``connect``: ``c = p1 - p2``; ``weld`` also ``c_r = vec(r2^* r1 r_rel)``, whose
    derivative is ``(1/2) (e_w I - [e_v]x) R2^T (omega1 - omega2)`` with
    ``e = r2^* r1 r_rel``; that is MuJoCo's orientation error.
    """
    x = _joint_poses(tree, q_tree)
    turn, slide = joint_rates(tree.joint_type, tree.joint_pitch)
    r = x[..., :4]
    axis = qrotate(r, np.broadcast_to(tree.joint_axis, r.shape[:-1] + (3,)))  # (..., n, 3)
    origin = dqtranslation(x)
    rows: list[Array] = []
    jac: list[Array] = []
    for loop, one, two in sides:
        p1, r1 = one.frame(tree, x)
        p2, r2 = two.frame(tree, x)
        v1, w1 = one.rates(turn, axis, origin, p1)
        v2, w2 = two.rates(turn, axis, origin, p2)
        s1, s2 = slide * one.moved_by, slide * two.moved_by
        dp = v1 + s1[:, None] * axis - v2 - s2[:, None] * axis  # (..., n, 3)
        rows.append(p1 - p2)
        jac.append(np.swapaxes(dp, -1, -2))
        if loop.kind == "weld":
            e = qmul(qmul(qconj(r2), r1), np.asarray(loop.rotation))
            dw = qrotate_inverse(r2[..., None, :], w1 - w2)  # (..., n, 3) in link2's axes
            ev = e[..., 1:]
            de = e[..., None, :1] * dw - _cross(ev[..., None, :], dw)
            rows.append(ev)
            jac.append(0.5 * np.swapaxes(de, -1, -2))
    return np.concatenate(rows, axis=-1), np.concatenate(jac, axis=-2)


class PackedEnds(NamedTuple):
    """A :class:`LoopChain`'s loop ends as arrays, one row an end (E of them)."""

    joint: IntArray  # (E,) the chain joint that carries the end, -1 for the base
    anchor: Array  # (E, 3) the end in that joint's frame
    turn: Array  # (E, k) turn weights of the chain's joints that move the end
    slide: Array  # (E, k) their slide weights


@dataclass(frozen=True, eq=False)
class LoopChain:
    """The joints that move some end of a loop, packed for :meth:`LoopClosure.evaluate`:
    the same constraint as :func:`constraint`, with rotation matrices and over these
    joints only (the rest of the tree does not move a loop). Rows ``k`` of every array
    are the joints ``joints[k]`` of the tree, parents first."""

    joints: IntArray  # (k,) tree indices
    parent: tuple[int, ...]  # (k,) index into joints, -1 at the base
    neutral_rotation: Array  # (k, 3, 3) of N_j
    neutral_shift: Array  # (k, 3) of N_j
    neutral_axis: Array  # (k, 3) N_j's rotation of the axis: the axis in the parent
    axis: Array  # (k, 3) in the joint's frame
    cross: Array  # (k, 3, 3) [u]x, and its square: Rodrigues' rotation
    cross2: Array
    turn: Array  # (k,)
    slide: Array  # (k,)
    ends: tuple[tuple[int, Array, Array], ...]  # per side: (joint k or -1, the anchor in
    # the joint's frame (3,), which chain joints move it (k,))
    weld: bool  # a weld among the loops: :func:`constraint` (quaternions) evaluates it
    packed: PackedEnds  # the ends as arrays

    @classmethod
    def of(cls, tree: Model, sides: Sequence[tuple[Loop, LoopEnd, LoopEnd]]) -> LoopChain:
        moved = np.zeros(tree.n, dtype=bool)
        for _, one, two in sides:
            moved |= (one.moved_by > 0) | (two.moved_by > 0)
        joints = np.flatnonzero(moved)
        slot = {int(j): k for k, j in enumerate(joints)}
        parent = tuple(slot.get(int(tree.joint_parent[j]), -1) for j in joints)
        neutral = np.asarray(tree.joint_neutral, dtype=float)[joints]
        rot = qto_matrix(neutral[:, :4]).reshape(len(joints), 3, 3)
        axis = np.asarray(tree.joint_axis, dtype=float)[joints]
        cross = np.zeros((len(joints), 3, 3))
        cross[:, 0, 1], cross[:, 0, 2], cross[:, 1, 2] = -axis[:, 2], axis[:, 1], -axis[:, 0]
        cross -= np.swapaxes(cross, 1, 2)
        turn, slide = (
            np.asarray(v, dtype=float) for v in joint_rates(tree.joint_type, tree.joint_pitch)
        )
        ends = []
        for _, *pair in sides:
            for side in pair:
                placement = np.asarray(tree.link_placement[side.link], dtype=float)
                j = int(tree.link_joint[side.link])
                ends.append(
                    (
                        slot[j] if j >= 0 else -1,
                        dqtransform_point(placement, side.anchor),
                        side.moved_by[joints],
                    )
                )
        return cls(
            joints,
            parent,
            rot,
            dqtranslation(neutral).reshape(len(joints), 3),
            np.einsum("kij,kj->ki", rot, axis),
            axis,
            cross,
            cross @ cross,
            turn[joints],
            slide[joints],
            tuple(ends),
            any(loop.kind == "weld" for loop, _, _ in sides),
            PackedEnds(
                np.array([k for k, _, _ in ends], dtype=np.int64),
                np.array([anchor for _, anchor, _ in ends]).reshape(-1, 3),
                np.array([m * turn[joints] for _, _, m in ends]).reshape(len(ends), -1),
                np.array([m * slide[joints] for _, _, m in ends]).reshape(len(ends), -1),
            ),
        )

    def frames(self, x: Array) -> tuple[Array, Array]:
        """Every chain joint's rotation (B, k + 1, 3, 3) and origin (B, k + 1, 3) in the
        base frame at the tree's positions ``x`` (B, n_tree), ``X_j = X_parent N_j J_j``;
        the last is the base's (identity), for an end on the base (index -1)."""
        a = x[:, self.joints]
        angle = self.turn * a
        sin, cos = np.sin(angle)[..., None, None], np.cos(angle)[..., None, None]
        local = self.neutral_rotation @ (_EYE + sin * self.cross + (1 - cos) * self.cross2)
        shift = (self.neutral_shift + (self.slide * a)[..., None] * self.neutral_axis)[..., None]
        count = len(self.parent)
        rot, origin = np.empty((len(x), count + 1, 3, 3)), np.empty((len(x), count + 1, 3, 1))
        rot[:, count], origin[:, count] = _EYE, 0.0
        # root to leaves: a parent's frame is known before its children's
        for k, p in enumerate(self.parent):
            if p < 0:
                rot[:, k], origin[:, k] = local[:, k], shift[:, k]
            else:
                rot[:, k] = rot[:, p] @ local[:, k]
                origin[:, k] = origin[:, p] + rot[:, p] @ shift[:, k]
        return rot, origin[..., 0]

    def constraint(self, x: Array) -> tuple[Array, Array]:
        """``c`` (B, m) and ``dc/dq`` (B, m, k) over the chain's joints at the tree's
        positions ``x`` (B, n_tree), for connects only (as :func:`constraint`), every end
        of every loop at once (a few dozen NumPy calls in all: on one configuration their
        count, not their size, is the cost)."""
        rot, origin = self.frames(x)
        w = (rot[:, :-1] @ self.axis[..., None])[..., 0]  # the axes in the base frame
        ends = self.packed
        k = ends.joint
        points = origin[:, k] + (rot[:, k] @ ends.anchor[..., None])[..., 0]  # (B, E, 3)
        # a joint turns an end about its axis and slides it along: (B, E, k, 3)
        rates = _cross(w[:, None], points[:, :, None] - origin[:, None, :-1])
        rates = rates * ends.turn[..., None] + w[:, None] * ends.slide[..., None]
        c = (points[:, 0::2] - points[:, 1::2]).reshape(len(x), -1)
        a = np.swapaxes(rates[:, 0::2] - rates[:, 1::2], -1, -2)  # (B, loops, 3, k)
        return c, a.reshape(len(x), -1, len(self.joints))


@dataclass(frozen=True, eq=False)
class TendonRows:
    """The equations of the ``tendon`` loops, one each: with the fixed tendons'
    lengths ``L1 = C1 q_tree`` and ``L2 = C2 q_tree`` (``C2 = 0`` without a second
    tendon) and their references ``r1``, ``r2`` (the lengths at MJCF's ``qpos0``),

        c = (L1 - r1) - sum_k a_k (L2 - r2)^k,    dc/dq_tree = C1 - P'(L2 - r2) C2,

    MuJoCo's ``mjEQ_TENDON`` residual and Jacobian (``a`` its ``polycoef``)."""

    first: Array  # (t, n_tree) C1
    second: Array  # (t, n_tree) C2
    coefficients: Array  # (t, 5) a_0 .. a_4
    references: Array  # (t, 2) r1, r2

    @classmethod
    def of(cls, tree: Model, loops: Sequence[Loop]) -> TendonRows:
        index = {name: i for i, name in enumerate(tree.joint_names)}
        first, second = np.zeros((len(loops), tree.n)), np.zeros((len(loops), tree.n))
        coefficients = np.zeros((len(loops), 5))
        for k, loop in enumerate(loops):
            for joint, coef in loop.tendon1:
                first[k, index[joint]] += coef
            for joint, coef in loop.tendon2:
                second[k, index[joint]] += coef
            coefficients[k, : len(loop.polycoef)] = loop.polycoef
        references = np.array([loop.lengths for loop in loops], dtype=float).reshape(-1, 2)
        return cls(first, second, coefficients, references)

    def constraint(self, x: Array) -> tuple[Array, Array]:
        """``c`` (B, t) and ``dc/dq_tree`` (B, t, n_tree) at the tree's positions ``x``
        (B, n_tree)."""
        u1 = x @ self.first.T - self.references[:, 0]
        u2 = x @ self.second.T - self.references[:, 1]
        a = self.coefficients
        # Horner's rule for P(u2) and P'(u2)
        value, slope = np.zeros(u2.shape), np.zeros(u2.shape)
        for k in range(a.shape[1] - 1, -1, -1):
            slope = slope * u2 + value
            value = value * u2 + a[:, k]
        jac = self.first - slope[..., None] * self.second
        return u1 - value, jac


def tendon_equation(loop: Loop) -> str:
    """A tendon loop's equation, for :meth:`~.loops.Loop.describe`."""

    def length(pairs: tuple[tuple[str, float], ...], ref: float) -> str:
        terms = " + ".join(f"{c:g} {j}" for j, c in pairs).replace("+ -", "- ")
        shift = "" if ref == 0.0 else f" - {ref:g}".replace("- -", "+ ")
        return f"({terms}{shift})"

    rhs = " + ".join(
        f"{a:g}" + ("" if k == 0 else " u" if k == 1 else f" u^{k}")
        for k, a in enumerate(loop.polycoef)
        if a != 0.0
    ).replace("+ -", "- ")
    if not loop.tendon2:
        return f"{length(loop.tendon1, loop.lengths[0])} = {rhs or '0'}"
    where = f"u = {length(loop.tendon2, loop.lengths[1])}"
    return f"{length(loop.tendon1, loop.lengths[0])} = {rhs or '0'}, {where}"


def check_tendon(loop: Loop, joints: set[str]) -> None:
    """Refuse a ``tendon`` loop naming unknown joints or with non-finite numbers."""
    name = f"loop {loop.name!r}"
    if not loop.tendon1:
        raise ModelError(f"{name}: a tendon loop needs tendon1, its (joint, coefficient) pairs")
    for joint, coef in (*loop.tendon1, *loop.tendon2):
        if joint not in joints:
            raise ModelError(f"{name}: its tendon names {joint!r}, not a movable joint")
        if not (isinstance(coef, float) and math.isfinite(coef)):
            raise ModelError(f"{name}: coefficient {coef!r} of {joint!r} is not finite")
    numbers = (*loop.polycoef, *loop.lengths, *(v for _, v in loop.closed_at))
    if (
        not 1 <= len(loop.polycoef) <= 5
        or len(loop.lengths) != 2
        or not all(isinstance(a, float) and math.isfinite(a) for a in numbers)
    ):
        raise ModelError(
            f"{name}: polycoef (1 to 5), lengths (2) and closed_at positions must be finite "
            f"floats; got {loop.polycoef!r}, {loop.lengths!r}"
        )
    for joint, _ in loop.closed_at:
        if joint not in joints:
            raise ModelError(f"{name}: closed_at names {joint!r}, not a movable joint")
