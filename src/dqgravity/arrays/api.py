"""The public calls on arrays of JAX, PyTorch or any array API library.

``Model.gravity_torques``, ``centroids``, ``local_gravity``, ``potential_energy``,
``center_of_mass`` and ``gravity_regressor`` come here when an argument is such an array
(:func:`dqgravity._dispatch.foreign_call`); the results are arrays of that library,
with the dtype of ``q`` (float64 or float32; integers give the library's default float)
on ``q``'s device. Every argument is differentiable: ``q``, ``gravity``,
``base_orientation`` and payload centroids made with array fields
(``dqg.Centroid(mass, com)``).

Each call validates its arguments (:mod:`dqgravity.arrays.checks`: shapes and dtypes
always, values only when not traced), turns the model's constants into arrays of the
namespace once (kept in :attr:`dqgravity.Model.levels`), and runs the level passes of
:mod:`dqgravity.arrays.passes`: a Python loop over the depth levels, or, where the
namespace's adapter asks for it (:meth:`~dqgravity.arrays.backends.base.Backend.use_scan`:
JAX on trees at least :data:`SCAN_DEPTH` levels deep and single configurations under
``jit``), one scan over the levels. What differs between libraries is in their adapters
(:mod:`dqgravity.arrays.backends`); this module is written against the adapter only.
Nothing is converted to NumPy inside, so the calls work under ``jax.jit``, ``vmap``,
``grad``, ``jacfwd``, ``jacrev`` and ``torch.compile``.
"""

from __future__ import annotations

from dataclasses import dataclass
from types import ModuleType
from typing import TYPE_CHECKING, Any

import numpy as np

from .._dispatch import is_foreign, namespace
from ..algebra.dual_quaternion import dqtranslation
from ..algebra.quaternion import qto_matrix
from ..model.defaults import DEFAULT_BASE_ORIENTATION, DEFAULT_GRAVITY, model_gravity
from ..model.joint_types import JOINT_REVOLUTE
from . import passes as P
from .backends import Backend, backend_for
from .backends.jax import SCAN_DEPTH
from .checks import check_q, float_dtype, gravity_vector, payload_items, unit_quaternion
from .levels import Layout, Levels, carried_links

if TYPE_CHECKING:
    from ..model.model import Model

__all__ = [
    "SCAN_DEPTH",
    "center_of_mass",
    "centroids",
    "gravity_regressor",
    "gravity_torques",
    "local_gravity",
    "passes",
    "potential_energy",
]


@dataclass(frozen=True, eq=False)
class _Call:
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


def _payload_parts(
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
        d, (start, stop) = next(
            (d, ab) for d, ab in enumerate(layout.bounds) if ab[0] <= slot < ab[1]
        )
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


def _setup(
    model: Model,
    q: Any,
    gravity: Any,
    base_orientation: Any,
    payload: Any,
    *,
    limits: bool,
    motion: bool = True,
    checked: bool = False,
) -> _Call:
    """Validate, convert, and compute the joint transforms of one call (``checked``: ``q``
    is an array of its namespace checked already, as the dynamics check it)."""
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
    body, base = _payload_parts(model, c, payload, dtype, len(batch))
    r: Any = ()
    t: Any = ()
    if motion and model.n:
        qt = xp.moveaxis(qa, -1, 0)
        if c.joint_of_slot is not None:
            qt = be.gather(qt, c.joint_of_slot)
        r, t = P.joint_motion(c, be.contiguous(qt), scan)
    return _Call(xp, be, c, scan, batch, r, t, g0, body, base)


def _last(xp: ModuleType, x: Any) -> Any:
    """(n, *batch) -> (*batch, n)."""
    return xp.moveaxis(x, 0, -1)


def _stack(call: _Call, parts: P.Parts) -> Any:
    """Slot components (S, *batch) -> (*batch, n, components) in joint order."""
    xp = call.xp
    return xp.stack([_last(xp, P.to_joints(call.c, v)) for v in parts], axis=-1)


def _empty(model: Model, q: Any, tail: tuple[int, ...]) -> Any:
    xp = namespace(q)
    dtype = float_dtype(xp, q, "q")
    check_q(model, xp, q, limits=False)
    return xp.zeros((*q.shape[:-1], *tail), dtype=dtype, device=backend_for(xp).device(q))


def passes(
    model: Model,
    q: Any,
    *,
    gravity: Any = DEFAULT_GRAVITY,
    base_orientation: Any = DEFAULT_BASE_ORIENTATION,
    payload: Any = None,
) -> tuple[Any, Any, Any]:
    """Efforts (..., n), accumulated centroids ``A_i`` (..., n, 4) and gravity ``g_i``
    (..., n, 3) in each ``O_i``, as arrays of ``q``'s library: both passes once
    (eq. 28-36). Arguments as for :meth:`dqgravity.Model.gravity_torques`."""
    if model.n == 0 and is_foreign(q):
        return _empty(model, q, (0,)), _empty(model, q, (0, 4)), _empty(model, q, (0, 3))
    call = _setup(model, q, gravity, base_orientation, payload, limits=True)
    effort, a, g = _both_passes(call)
    return effort, _stack(call, a), _stack(call, g)


def _both_passes(call: _Call) -> tuple[Any, P.Parts, P.Parts]:
    """The efforts (..., n) in joint order, and ``A_i``, ``g_i`` as slot components."""
    g = P.gravity_pass(call.c, call.r, call.g0, call.scan)
    a, _ = P.centroid_pass(call.c, call.r, call.t, call.body, call.scan)
    return _last(call.xp, P.to_joints(call.c, P.efforts(call.c, a, g))), a, g


def gravity_torques(
    model: Model,
    q: Any,
    *,
    gravity: Any = DEFAULT_GRAVITY,
    base_orientation: Any = DEFAULT_BASE_ORIENTATION,
    payload: Any = None,
) -> Any:
    """Gravity efforts (..., n) (eq. 28-29) as an array of ``q``'s library."""
    if model.n == 0 and is_foreign(q):
        return _empty(model, q, (0,))
    call = _setup(model, q, gravity, base_orientation, payload, limits=True)
    efforts = P.torques(call.c, call.r, call.t, call.body, call.g0, call.scan)
    return _last(call.xp, P.to_joints(call.c, efforts))


def _pose_call(model: Model, q: Any, pose: dict[str, Any]) -> _Call:
    """:func:`_setup` with the keyword arguments ``gravity``, ``base_orientation``,
    ``payload`` of ``pose`` (the defaults where absent)."""
    return _setup(
        model,
        q,
        pose.get("gravity", DEFAULT_GRAVITY),
        pose.get("base_orientation", DEFAULT_BASE_ORIENTATION),
        pose.get("payload"),
        limits=True,
    )


def centroids(model: Model, q: Any, **pose: Any) -> Any:
    """Accumulated centroids ``A_i`` (..., n, 4) (eq. 32-33); ``pose`` as for :func:`passes`."""
    if model.n == 0 and is_foreign(q):
        return _empty(model, q, (0, 4))
    call = _pose_call(model, q, pose)
    a, _ = P.centroid_pass(call.c, call.r, call.t, call.body, call.scan)
    return _stack(call, a)


def local_gravity(model: Model, q: Any, **pose: Any) -> Any:
    """Gravity ``g_i`` (..., n, 3) in each ``O_i`` (eq. 34); ``pose`` as for :func:`passes`."""
    if model.n == 0 and is_foreign(q):
        return _empty(model, q, (0, 3))
    call = _pose_call(model, q, pose)
    return _stack(call, P.gravity_pass(call.c, call.r, call.g0, call.scan))


def _robot_centroid(call: _Call) -> P.Parts:
    """``A_0`` (4 components, each (*batch)): ``C_0 + sum_roots B_i A_i B_i^{-*}``."""
    if not call.r:
        return call.base
    _, roots = P.centroid_pass(call.c, call.r, call.t, call.body, call.scan)
    return tuple(a + b for a, b in zip(roots, call.base, strict=True))


def potential_energy(
    model: Model,
    q: Any,
    *,
    gravity: Any = DEFAULT_GRAVITY,
    base_orientation: Any = DEFAULT_BASE_ORIENTATION,
    payload: Any = None,
) -> Any:
    """``V = -g_0 . dual(A_0)`` [J], shape (...), as an array of ``q``'s library."""
    call = _setup(model, q, gravity, base_orientation, payload, limits=False)
    a0 = _robot_centroid(call)
    energy = -P.dot(a0[1:], call.g0)
    return call.xp.broadcast_to(energy, call.batch) if not call.r else energy


def center_of_mass(
    model: Model,
    q: Any,
    *,
    gravity: Any = DEFAULT_GRAVITY,
    base_orientation: Any = DEFAULT_BASE_ORIENTATION,
    payload: Any = None,
) -> Any:
    """``dual(A_0) / direct(A_0)`` (eq. 17) [m] in ``O_0``, shape (..., 3); the origin for a
    massless robot. ``gravity`` and ``base_orientation`` are checked but do not change it."""
    call = _setup(model, q, gravity, base_orientation, payload, limits=False)
    xp = call.xp
    a0 = _robot_centroid(call)
    m = xp.broadcast_to(xp.asarray(a0[0], dtype=call.g0[0].dtype), call.batch)
    zero = m == 0.0
    safe = xp.where(zero, xp.ones_like(m), m)
    return xp.stack([xp.where(zero, xp.zeros_like(m), h / safe) for h in a0[1:]], axis=-1)


def gravity_regressor(
    model: Model,
    q: Any,
    *,
    gravity: Any = DEFAULT_GRAVITY,
    base_orientation: Any = DEFAULT_BASE_ORIENTATION,
) -> Any:
    """The regressor ``Y`` (..., n, 4 L) of :func:`dqgravity.reference.regressor.gravity_regressor`
    as an array of ``q``'s library: built in ``O_0`` from one pose pass (eq. 12)."""
    call = _setup(model, q, gravity, base_orientation, None, limits=False)
    xp, c = call.xp, call.c
    n_links = len(model.link_names)
    if not call.r:
        return xp.zeros((*call.batch, 0, 4 * n_links), dtype=call.g0[0].dtype)
    rx, tx = P.pose_pass(c, call.r, call.t, call.scan)
    links = _link_constants(model.levels, c, call.g0[0].dtype, len(call.batch))
    # base_from_link = base_from_joint(link_joint) joint_from_link; the base row is 1
    picked = []
    for k, v in enumerate(rx + tx):
        row = xp.ones_like(v[:1, ...]) if k in (0, 4, 8) else xp.zeros_like(v[:1, ...])
        picked.append(call.be.gather(xp.concat([v, row], axis=0), links["index"]))
    rj, tj = tuple(picked[:9]), tuple(picked[9:])
    rl = P.matmul(rj, links["r"])
    tl = P.add(tj, P.matvec(rj, links["t"]))
    axis = P.matvec(rx, c.u)  # U_i in O_0, (S, *batch)
    w = P.cross(call.g0, axis)  # W_i = g_0 x U_i

    def rows(v: Any) -> Any:
        return xp.expand_dims(v, axis=1)

    def cols(v: Any) -> Any:
        return xp.expand_dims(v, axis=0)

    wi = tuple(rows(v) for v in w)
    arm = tuple(cols(a) - rows(b) for a, b in zip(tl, tx, strict=True))
    torque_m = -P.dot(arm, wi)
    torque_h = P.matvec_t(tuple(cols(v) for v in rl), wi)
    force_m = -rows(P.dot(call.g0, axis))
    turn, slide = rows(c.turn), rows(c.slide)
    mask = links["carries"]
    columns = [
        mask * (turn * torque_m + slide * force_m),
        *(mask * (-turn * h) for h in torque_h),
    ]
    y = P.to_joints(c, xp.stack([xp.broadcast_to(v, torque_m.shape) for v in columns], axis=2))
    nb = len(call.batch)
    y = xp.permute_dims(y, (*range(3, 3 + nb), 0, 1, 2))
    return xp.reshape(y, (*call.batch, model.n, 4 * n_links))


def _link_constants(levels: Levels, c: P.Constants, dtype: Any, nb: int) -> Any:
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
