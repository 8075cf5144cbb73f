"""The depth-level plan: a model's joints grouped by depth, for the array-API passes.

Joint ``i`` has depth ``0`` when its parent is the base and ``depth(parent) + 1``
otherwise. The passes of :mod:`dqgravity.arrays.passes` run one level at a time, so that
a trace has ``O(depth)`` operations instead of ``O(n)``:

- root to leaves, level ``d`` *gathers* its parents' values from level ``d - 1``
  (gravity ``g_i = r_i^* g_parent r_i``, eq. 34, and poses ``X_i = X_parent B_i``);
- leaves to root, level ``d`` adds a *segment sum* of its children's moved centroids
  ``B_c A_c B_c^{-*}`` from level ``d + 1`` (eq. 32-33).

Everything is laid out in *slots* (joints reordered level after level, the joint axis
first): level ``d`` holds slots ``bounds[d][0] .. bounds[d][1] - 1``, its joints sorted
by their parent's slot, so that siblings are neighbours. Two layouts are made:

- the *compact* one, ``S = n`` slots, used by a Python loop over the levels (each level
  its own width; identity gathers and single-child sums are skipped);
- the *padded* one, ``S = D W`` slots (``D`` levels of the largest width ``W``, unused
  slots with zero centroid and zero rotation), used by ``jax.lax.scan``: every level has
  the same shapes, so one traced step serves all ``D`` of them.

All of it is NumPy, computed once per model (:attr:`dqgravity.Model.levels`); the arrays
of a namespace, dtype and device are made from it on first use and kept in ``cache``, a
small bounded cache (:class:`ConstantCache`): a long-lived model met by many dtypes or
devices keeps only the most recent ones.
"""

from __future__ import annotations

import threading
from collections import OrderedDict
from dataclasses import dataclass, field
from functools import cached_property
from typing import TYPE_CHECKING, Any, TypeAlias

import numpy as np

from .._typing import Array, IntArray
from ..algebra.dual_quaternion import dqtranslation
from ..algebra.quaternion import qrotate, qto_matrix
from ..model.joint_types import joint_rates

if TYPE_CHECKING:
    from ..model.model import Model

__all__ = ["ConstantCache", "Down", "Layout", "Levels", "Up", "carried_links", "make_levels"]

#: How level ``d`` reads its parents' values from level ``d - 1``: ``None`` (the same
#: positions), a ``slice`` of them, or an index array; level 0 reads the base (``None``).
Up: TypeAlias = "slice | IntArray | None"
#: How level ``d`` sums its children's values from level ``d + 1``: ``None`` (one child
#: each, at the same position), ``()`` (no children: the deepest level), or
#: ``(index, k)``: ``index`` (w_d k,) into level ``d + 1`` with one zero row appended
#: (index ``w_{d+1}``), ``k`` children per parent at most.
Down: TypeAlias = "tuple[IntArray, int] | tuple[()] | None"


@dataclass(frozen=True, eq=False)
class Layout:
    """Joints in slots, level by level (see the module docstring)."""

    slots: int
    """``S``: ``n`` for the compact layout, ``D W`` for the padded one."""
    bounds: tuple[tuple[int, int], ...]
    """The slots of each level, (start, stop)."""
    up: tuple[Up, ...]
    """One entry per level: the gathers of the root-to-leaf pass, as :data:`Up`."""
    down: tuple[Down, ...]
    """One entry per level: the segment sums of the leaf-to-root pass, as :data:`Down`."""
    joint_of_slot: IntArray
    """int64 (S,): the joint in each slot (unused slots: joint 0, whose values they never pass
    on)."""
    slot_of_joint: IntArray
    """int64 (n,): the slot of each joint."""
    in_order: bool
    """``slot_of_joint == arange(n)`` with ``S == n``: results need no reordering."""
    padded: bool
    """Every level has ``width`` slots; ``up_index`` and ``down_index`` are the gathers and
    segment sums as arrays (for a scan)."""
    width: int
    """``W``: the width of the widest level (in the padded layout, every level's)."""
    children: int
    """``k``: the most children of one joint (at least 1), the stride of ``down_index``."""
    up_index: IntArray
    """int64 (D, W): the padded layout's gathers, row ``d`` the position of each slot's parent
    in level ``d - 1`` (row 0 unused; all zeros in the compact layout)."""
    down_index: IntArray
    """int64 (D, W k): the padded layout's segment sums, row ``d`` the positions of each slot's
    children in level ``d + 1``, ``k`` per slot (``W``: none; all ``W`` in the compact
    layout)."""

    @property
    def depth(self) -> int:
        """``D``: the number of levels."""
        return len(self.bounds)


def _depths(parent: IntArray) -> IntArray:
    depth = np.zeros(len(parent), dtype=np.int64)
    for i, p in enumerate(parent):  # topological order: a parent comes first
        if p >= 0:
            depth[i] = depth[p] + 1
    return depth


def _grouped(parent: IntArray) -> list[list[int]]:
    """Joints per level, each level sorted by the position of the parent in the level above
    (ties in joint order), so that siblings are neighbours."""
    depth = _depths(parent)
    count = int(depth.max()) + 1 if len(parent) else 0
    levels: list[list[int]] = [[int(i) for i in np.flatnonzero(depth == 0)]]
    for d in range(1, count):
        position = {j: k for k, j in enumerate(levels[d - 1])}
        members = [int(i) for i in np.flatnonzero(depth == d)]
        levels.append(sorted(members, key=lambda i: (position[int(parent[i])], i)))
    return levels


def _up(parents: list[int], above: int) -> Up:
    """The gather of positions ``parents`` from a level of width ``above``."""
    w = len(parents)
    if w == above and parents == list(range(w)):
        return None
    if parents == list(range(parents[0], parents[0] + w)):
        return slice(parents[0], parents[0] + w)
    return np.array(parents, dtype=np.int64)


def _down(kids: list[list[int]], below: int) -> Down:
    """The segment sum of children ``kids[p]`` (positions in a level of width ``below``)."""
    if below == 0:
        return ()
    if below == len(kids) and all(len(c) == 1 and c[0] == p for p, c in enumerate(kids)):
        return None
    k = max(len(c) for c in kids)
    index = np.full((len(kids), k), below, dtype=np.int64)  # ``below``: the zero row
    for p, c in enumerate(kids):
        index[p, : len(c)] = c
    return index.reshape(-1), k


def _layout(parent: IntArray, levels: list[list[int]], padded: bool) -> Layout:
    n = len(parent)
    count = len(levels)
    width = max((len(level) for level in levels), default=0)
    sizes = [width if padded else len(level) for level in levels]
    starts = np.concatenate([[0], np.cumsum(sizes, dtype=np.int64)])
    slots = int(starts[-1])
    joint_of_slot = np.zeros(slots, dtype=np.int64)
    slot_of_joint = np.zeros(n, dtype=np.int64)
    position: dict[int, int] = {}
    for d, level in enumerate(levels):
        for k, j in enumerate(level):
            joint_of_slot[starts[d] + k] = j
            slot_of_joint[j] = starts[d] + k
            position[j] = k
    ups: list[Up] = [None]
    downs: list[Down] = []
    kids_of: list[list[list[int]]] = []
    for d in range(count):
        kids: list[list[int]] = [[] for _ in range(sizes[d])]
        if d + 1 < count:
            for k, j in enumerate(levels[d + 1]):
                kids[position[int(parent[j])]].append(k)
        kids_of.append(kids)
        below = sizes[d + 1] if d + 1 < count else 0
        downs.append(_down(kids, below))
        if d > 0:
            parents = [position[int(parent[j])] for j in levels[d]]
            parents += [0] * (sizes[d] - len(parents))  # unused slots read slot 0
            ups.append(_up(parents, sizes[d - 1]))
    k_max = max((len(c) for kids in kids_of for c in kids), default=0) or 1
    up_index = np.zeros((count, width), dtype=np.int64)
    down_index = np.full((count, width * k_max), width, dtype=np.int64)
    if padded:
        for d in range(count):
            if d > 0:
                up_index[d, : len(levels[d])] = [position[int(parent[j])] for j in levels[d]]
            for p, c in enumerate(kids_of[d]):
                down_index[d, p * k_max : p * k_max + len(c)] = c
    for a in (joint_of_slot, slot_of_joint, up_index, down_index):
        a.setflags(write=False)
    return Layout(
        slots=slots,
        bounds=tuple((int(starts[d]), int(starts[d + 1])) for d in range(count)),
        up=tuple(ups[:count]),
        down=tuple(downs),
        joint_of_slot=joint_of_slot,
        slot_of_joint=slot_of_joint,
        in_order=slots == n and bool(np.all(slot_of_joint == np.arange(n))),
        padded=padded,
        width=width,
        children=k_max,
        up_index=up_index,
        down_index=down_index,
    )


def _slot_constants(model: Model, layout: Layout) -> dict[str, Array]:
    """Per-slot constants (components first, slots last); unused slots hold zeros.

    ``RN`` (9, S) the rotation matrix of ``N_i`` (row by row), ``RNK`` and ``RNK2`` (9, S)
    the products ``R_N K`` and ``R_N K^2`` with ``K = [u]_x`` (the cross-product matrix of
    the axis), so that by Rodrigues' formula the rotation of ``B_i = N_i J_i`` is
    ``R_N + sin(a) R_N K + (1 - cos(a)) R_N K^2`` for a turn ``a``; ``tN`` (3, S) the
    translation of ``N_i``; ``RNu`` (3, S) the axis in the parent frame; ``u`` (3, S);
    ``turn`` and ``slide`` (S,) (:func:`dqgravity.model.joint_types.joint_rates`); ``body``
    (4, S) the body centroids ``C_i``; for the dynamics, ``inertia`` (6, S) the bodies'
    rotational inertias about the joint origins (``Model.body_inertia``) and ``armature``
    (S,).
    """
    s = layout.slots
    real = np.zeros(s, dtype=bool)
    real[layout.slot_of_joint] = True
    j = layout.joint_of_slot
    r = model.joint_neutral[j, :4]
    axis = model.joint_axis[j]
    turn, slide = joint_rates(model.joint_type, model.joint_pitch)
    rot = qto_matrix(r)  # (S, 3, 3)
    k = np.zeros((s, 3, 3))
    k[:, 0, 1], k[:, 0, 2], k[:, 1, 2] = -axis[:, 2], axis[:, 1], -axis[:, 0]
    k[:, 1, 0], k[:, 2, 0], k[:, 2, 1] = axis[:, 2], -axis[:, 1], axis[:, 0]
    values = {
        "RN": rot.reshape(s, 9),
        "RNK": (rot @ k).reshape(s, 9),
        "RNK2": (rot @ k @ k).reshape(s, 9),
        "tN": dqtranslation(model.joint_neutral[j]),
        "RNu": qrotate(r, axis),
        "u": axis,
        "turn": turn[j],
        "slide": slide[j],
        "body": model.body_centroid[j],
        "inertia": model.body_inertia[j],
        "armature": model.joint_armature[j],
    }
    out = {}
    for name, v in values.items():
        v = np.where(real.reshape((s,) + (1,) * (v.ndim - 1)), v, 0.0)
        out[name] = np.ascontiguousarray(v.T)
        out[name].setflags(write=False)
    return out


class ConstantCache:
    """Constants kept per (namespace, dtype, device, layout): at most ``size`` entries, the
    least recently used dropped first; safe to share between threads."""

    def __init__(self, size: int = 16) -> None:
        self.size = size
        self._items: OrderedDict[Any, Any] = OrderedDict()
        self._lock = threading.Lock()

    def get(self, key: Any) -> Any:
        """The value kept under ``key`` (now the most recent), or None."""
        with self._lock:
            found = self._items.get(key)
            if found is not None:
                self._items.move_to_end(key)
            return found

    def __setitem__(self, key: Any, value: Any) -> None:
        with self._lock:
            self._items[key] = value
            self._items.move_to_end(key)
            while len(self._items) > self.size:
                self._items.popitem(last=False)

    def __len__(self) -> int:
        return len(self._items)


@dataclass(frozen=True, eq=False)
class Levels:
    """A model's depth levels: the two layouts and their constants (NumPy, read-only).

    ``cache`` keeps the constants as arrays of the (namespace, dtype, device, layout)
    met most recently (:class:`ConstantCache`), so that a call converts nothing after the
    first.
    """

    model: Model
    compact: Layout
    groups: tuple[tuple[int, ...], ...]
    cache: ConstantCache = field(default_factory=ConstantCache, repr=False)

    @property
    def depth(self) -> int:
        """The number of levels ``D`` (0 for a model without joints)."""
        return self.compact.depth

    @cached_property
    def padded(self) -> Layout:
        """The padded layout (every level ``W`` slots wide), for a scan over the levels."""
        return _layout(self.model.joint_parent, [list(g) for g in self.groups], padded=True)

    def constants(self, layout: Layout) -> dict[str, Array]:
        """The per-slot constants of ``layout`` (see :func:`_slot_constants`)."""
        key = ("numpy", layout.padded)
        found: dict[str, Array] | None = self.cache.get(key)
        if found is None:
            found = self.cache[key] = _slot_constants(self.model, layout)
        return found


def carried_links(model: Model) -> Array:
    """``carries[i, l]`` (n, L) as 0.0 or 1.0: joint ``i`` moves link ``l`` (it is the link's
    joint ``link_joint[l]`` or one of that joint's ancestors)."""
    n = model.n
    above = np.eye(n, dtype=bool)  # above[i, j]: j is i or an ancestor of i
    for i in range(n):
        p = model.joint_parent[i]
        if p >= 0:
            above[i] |= above[p]
    joint = model.link_joint
    carries = np.zeros((n, len(joint)))
    fixed = joint >= 0
    carries[:, fixed] = above[joint[fixed]].T
    return carries


def make_levels(model: Model) -> Levels:
    """The depth levels of ``model`` (what :attr:`dqgravity.Model.levels` keeps)."""
    groups = _grouped(model.joint_parent) if model.n else []
    return Levels(
        model=model,
        compact=_layout(model.joint_parent, groups, padded=False),
        groups=tuple(tuple(g) for g in groups),
    )
