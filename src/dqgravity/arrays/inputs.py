"""One call's validated inputs for the array-API passes: the namespace, its adapter, the
constants of the model's levels as arrays of it, the joint transforms and the pose.

:func:`setup` is what every call of :mod:`dqgravity.arrays.api` and
:mod:`dqgravity.arrays.dynamics` does first: it checks the arguments
(:mod:`dqgravity.arrays.checks`), picks the layout (the adapter's
:meth:`~dqgravity.arrays.backends.base.Backend.use_scan`), turns the model's constants into
arrays of the namespace once (kept in :attr:`dqgravity.Model.levels`) and makes the joint
transforms ``R_i, t_i`` of ``B_i = N_i J_i`` (eq. 35-36).
"""

from __future__ import annotations

from dataclasses import dataclass
from types import ModuleType
from typing import TYPE_CHECKING, Any

import numpy as np

from .._dispatch import is_foreign, namespace
from ..algebra.dual_quaternion import dqtranslation
from ..algebra.quaternion import qto_matrix
from ..model.defaults import model_gravity
from ..model.joint_types import JOINT_REVOLUTE
from . import passes as P
from .backends import Backend, backend_for
from .checks import check_q, float_dtype, gravity_vector, payload_items, unit_quaternion
from .levels import Layout, Levels, carried_links

if TYPE_CHECKING:
    from ..model.model import Model

__all__ = [
    "Call",
    "add_at_slot",
    "empty",
    "last",
    "link_constants",
    "payload_parts",
    "setup",
    "stack",
]


@dataclass(frozen=True, eq=False)
class Call:
    """One call's validated inputs: the namespace, ``q`` in slots (S, *batch), the joint
    transforms ``r, t``, ``g_0``, the body centroids with the payload, and the base's."""

    xp: ModuleType
    be: Backend
    c: P.Constants
    scan: bool
    batch: tuple[int, ...]
    r: Any
    t: Any
    g0: P.Parts
    body: Any
    base: P.Parts


def _constants(
    levels: Levels, be: Backend, dtype: Any, device: Any, layout: Layout, nb: int
) -> P.Constants:
    """The per-slot constants of ``layout`` as arrays of shape (S, 1 x nb), kept."""
    key = (*be.key, str(dtype), str(device), layout.padded, nb)
    found: P.Constants | None = levels.cache.get(key)
    if found is None:
        with be.eager():
            found = levels.cache[key] = _make_constants(levels, be, dtype, device, layout, nb)
    return found


def _make_constants(
    levels: Levels, be: Backend, dtype: Any, device: Any, layout: Layout, nb: int
) -> P.Constants:
    xp = be.xp
    values = levels.constants(layout)
    shape = (layout.slots,) + (1,) * nb

    def arr(v: np.ndarray[Any, Any]) -> Any:
        return xp.reshape(xp.asarray(np.array(v), dtype=dtype, device=device), shape)

    def parts(name: str) -> P.Parts:
        return tuple(arr(v) for v in values[name])

    def index(v: np.ndarray[Any, Any]) -> Any:
        return xp.asarray(np.array(v), device=device)

    def up(spec: Any) -> Any:
        return index(spec) if isinstance(spec, np.ndarray) else spec

    def down(spec: Any) -> Any:
        return (index(spec[0]), spec[1]) if spec else spec

    def level(a: int, b: int) -> dict[str, Any]:
        shape_d = (b - a,) + (1,) * nb
        cut = {
            name: tuple(
                xp.reshape(xp.asarray(np.array(v[a:b]), dtype=dtype, device=device), shape_d)
                for v in values[name]
            )
            for name in ("RN", "RNK", "RNK2", "tN", "RNu", "u", "body")
        }
        for name in ("turn", "slide"):
            v = np.array(values[name][a:b])
            cut[name] = xp.reshape(xp.asarray(v, dtype=dtype, device=device), shape_d)
        return cut

    n = levels.model.n
    identity = layout.slots == n and bool(np.all(layout.joint_of_slot == np.arange(n)))
    return P.Constants(
        backend=be,
        xp=xp,
        layout=layout,
        RN=parts("RN"),
        RNK=parts("RNK"),
        RNK2=parts("RNK2"),
        tN=parts("tN"),
        RNu=parts("RNu"),
        u=parts("u"),
        body=parts("body"),
        turn=arr(values["turn"]),
        slide=arr(values["slide"]),
        revolute=bool(np.all(levels.model.joint_type == JOINT_REVOLUTE)),
        up=tuple(up(s) for s in layout.up),
        down=tuple(down(s) for s in layout.down),
        up_index=index(layout.up_index),
        down_index=index(layout.down_index),
        joint_of_slot=None if identity else index(layout.joint_of_slot),
        slot_of_joint=None if layout.in_order else index(layout.slot_of_joint),
        per_level=() if layout.padded else tuple(level(a, b) for a, b in layout.bounds),
    )


def payload_parts(
    model: Model, c: P.Constants, payload: Any, dtype: Any, nb: int
) -> tuple[Any, P.Parts]:
    """Body centroids ``C_i`` (4 components, (S, 1 x nb); per level for the compact layout)
    and the base's (4 components, ()) with every payload centroid moved into its body's
    frame (eq. 24) and added (eq. 19)."""
    base = tuple(float(v) for v in model.base_centroid)
    layout = c.layout
    body: Any = c.body if layout.padded else [k["body"] for k in c.per_level]
    items = payload_items(model, payload)
    if not items:
        return body, base
    per_slot: dict[int, list[Any]] = {}
    base_parts: list[Any] = list(base)
    xp = c.xp
    device = c.backend.device(c.turn)
    for link, centroid in items:
        compact = centroid.as_compact()
        if not is_foreign(compact):
            compact = xp.asarray(compact, dtype=dtype, device=device)
        if compact.dtype != dtype:
            compact = xp.astype(compact, dtype)
        placement = model.link_placement[link]
        r = tuple(float(v) for v in qto_matrix(placement[:4]).reshape(9))
        t = tuple(float(v) for v in dqtranslation(placement))
        moved = P.move(r, t, tuple(compact[k] for k in range(4)))
        joint = int(model.link_joint[link])
        if joint < 0:
            base_parts = [a + b for a, b in zip(base_parts, moved, strict=True)]
            continue
        slot = int(layout.slot_of_joint[joint])
        found = per_slot.get(slot)
        per_slot[slot] = (
            list(moved) if found is None else [a + b for a, b in zip(found, moved, strict=True)]
        )
    for slot, extra in per_slot.items():
        d, (start, _) = next((d, ab) for d, ab in enumerate(layout.bounds) if ab[0] <= slot < ab[1])
        if layout.padded:
            body = add_at_slot(c, body, slot, extra, dtype, nb)
        else:
            body[d] = add_at_slot(c, body[d], slot - start, extra, dtype, nb)
    return body, tuple(base_parts)


def add_at_slot(
    c: P.Constants, values: P.Parts, slot: int, extra: Any, dtype: Any, nb: int
) -> P.Parts:
    """``values`` (components (w, 1 x nb) or (w, *batch)) with ``extra`` (components of
    shape () or numbers) added to row ``slot`` only: through a one-hot column, which keeps
    ``extra`` differentiable and the call traceable."""
    xp = c.xp
    rows = int(values[0].shape[0])
    onehot = np.zeros(rows)
    onehot[slot] = 1.0
    device = c.backend.device(c.turn)
    e = xp.reshape(xp.asarray(onehot, dtype=dtype, device=device), (rows,) + (1,) * nb)
    return tuple(b + e * m for b, m in zip(values, extra, strict=True))


def setup(
    model: Model, q: Any, pose: tuple[Any, Any, Any], *, limits: bool, checked: bool = False
) -> Call:
    """Validate, convert, and compute the joint transforms of one call whose pose arguments
    are ``pose = (gravity, base_orientation, payload)`` (``checked``: ``q`` is an array of
    its namespace checked already, as the dynamics check it)."""
    gravity, base_orientation, payload = pose
    fields = [f for _, c in payload_items(model, payload) if c.is_array for f in (c.mass, c.com)]
    xp = namespace(q, gravity, base_orientation, *fields)
    be = backend_for(xp)
    like = next(v for v in (q, gravity, base_orientation, *fields) if is_foreign(v))
    if is_foreign(q):
        dtype = float_dtype(xp, q, "q")
        qa = q if q.dtype == dtype else xp.astype(q, dtype)
    else:
        from ..model.validate import as_float_array

        dtype = float_dtype(xp, like, "q")
        qa = xp.asarray(as_float_array(q, "q"), dtype=dtype, device=be.device(like))
    if not checked:
        check_q(model, xp, qa, limits=limits)
    device = be.device(qa)
    g = gravity_vector(xp, model_gravity(model, gravity), dtype, device)
    b = unit_quaternion(xp, base_orientation, dtype, device)
    g0 = P.rotate_inverse(tuple(b[k] for k in range(4)), tuple(g[k] for k in range(3)))
    levels: Levels = model.levels
    scan = be.use_scan(qa, levels)
    layout = levels.padded if scan else levels.compact
    batch = tuple(qa.shape[:-1])
    c = _constants(levels, be, dtype, device, layout, len(batch))
    body, base = payload_parts(model, c, payload, dtype, len(batch))
    r: Any = ()
    t: Any = ()
    if model.n:
        qt = xp.moveaxis(qa, -1, 0)
        if c.joint_of_slot is not None:
            qt = be.gather(qt, c.joint_of_slot)
        r, t = P.joint_motion(c, be.contiguous(qt), scan)
    return Call(xp, be, c, scan, batch, r, t, g0, body, base)


def last(xp: ModuleType, x: Any) -> Any:
    """(n, *batch) -> (*batch, n)."""
    return xp.moveaxis(x, 0, -1)


def stack(call: Call, parts: P.Parts) -> Any:
    """Slot components (S, *batch) -> (*batch, n, components) in joint order."""
    xp = call.xp
    return xp.stack([last(xp, P.to_joints(call.c, v)) for v in parts], axis=-1)


def empty(model: Model, q: Any, tail: tuple[int, ...]) -> Any:
    xp = namespace(q)
    dtype = float_dtype(xp, q, "q")
    check_q(model, xp, q, limits=False)
    return xp.zeros((*q.shape[:-1], *tail), dtype=dtype, device=backend_for(xp).device(q))


def link_constants(levels: Levels, c: P.Constants, dtype: Any, nb: int) -> Any:
    """Per-link constants of the regressor, kept: ``index`` (L,) the slot of each link's
    joint (``S`` for the base), ``r``, ``t`` the placements ``joint_from_link`` (1, L, 1 x nb)
    ... as (L, 1 x nb), ``carries`` (S, L, 1 x nb): joint in slot s carries link l."""
    be, xp, layout = c.backend, c.xp, c.layout
    device = be.device(c.turn)
    key = ("links", *be.key, str(dtype), str(device), layout.padded, nb)
    found = levels.cache.get(key)
    if found is not None:
        return found
    model = levels.model
    joint = model.link_joint
    slot = np.where(joint < 0, layout.slots, layout.slot_of_joint[np.maximum(joint, 0)])
    carries = np.zeros((layout.slots, len(model.link_names)))
    carries[layout.slot_of_joint] = carried_links(model)
    shape = (len(model.link_names),) + (1,) * nb
    with be.eager():

        def arr(v: Any, s: tuple[int, ...]) -> Any:
            return xp.reshape(xp.asarray(np.array(v), dtype=dtype, device=device), s)

        found = levels.cache[key] = {
            "index": xp.asarray(slot.astype(np.int64), device=device),
            "r": tuple(
                arr(v, shape) for v in qto_matrix(model.link_placement[:, :4]).reshape(-1, 9).T
            ),
            "t": tuple(arr(v, shape) for v in dqtranslation(model.link_placement).T),
            "carries": arr(carries, carries.shape + (1,) * nb),
        }
    return found
