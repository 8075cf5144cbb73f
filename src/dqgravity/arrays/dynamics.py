"""The dynamics on arrays of JAX, PyTorch or any array API library, level by level.

``inverse_dynamics``, ``mass_matrix``, ``nonlinear_effects`` and ``dynamics_regressor`` of
:mod:`dqgravity.arrays.api` (where the front door sends another library's arrays) are
these functions: the recursive Newton-Euler algorithm written with twists and wrenches
(Silva, Quiroz-Omana and Adorno, *Dynamics of mobile manipulators using dual quaternion
algebra*, arXiv 2007.08444), the composite rigid bodies for the mass matrix, on the depth
levels of :mod:`dqgravity.arrays.levels` like the gravity passes, so that they ``jit``,
``vmap`` and differentiate, and a tree of any depth traces in ``O(depth)`` operations
(``O(1)`` under JAX's scan).

Formulation. Twists and wrenches are dual vectors, ``xi = w + eps v`` and
``f + eps n``, kept as 6-tuples of components (:mod:`dqgravity.arrays.spatial`); the
unit dual quaternion ``B_i = N_i J_i`` (eq. 35) acts on them through its rotation matrix
and translation ``R_i, t_i``, which the gravity passes already make once per joint
(Rodrigues' formula, :func:`dqgravity.arrays.passes.joint_motion`). Written out, ``B xi
B^*`` is 30 multiplications with the matrix against 54 with the quaternion products, and
the matrices were measured the faster or equal form for these passes
(:mod:`dqgravity.arrays.passes`); the dual-quaternion products themselves are the NumPy
reference's. Each body's inertia is ten numbers in its joint frame ``O_i``: the centroid
``C_i = (m, h)`` of the gravity passes and the rotational inertia ``Model.body_inertia``
about the origin of ``O_i``.

With ``S_i = (turn u_i, slide u_i)`` the joint's unit twist in ``O_i``
(:func:`dqgravity.model.joint_types.joint_rates`):

1. root to leaves, ``V_i = B_i^{-1} V_parent + S_i qd_i`` and
   ``A_i = B_i^{-1} A_parent + S_i qdd_i + V_i x S_i qd_i``, from the base at rest with
   ``A_0 = (0, -g_0)`` (gravity as an upward acceleration of the base, ``g_0`` in ``O_0``
   as in eq. 34);
2. each body's wrench ``F_i = I_i A_i + V_i x* I_i V_i``;
3. leaves to root, ``W_i = F_i + sum_children B_c W_c`` (as eq. 32-33 accumulate the
   centroids);
4. ``tau_i = S_i . W_i + armature_i qdd_i``.

With ``qd = qdd = 0``, ``A_i = (0, -g_i)`` and ``W_i = (-(dual(A_i) x g_i), -direct(A_i)
g_i)``: step 4 is eq. 28-29, the gravity torques.

The mass matrix: every body's inertia moved into ``O_0`` (by the poses ``X_i`` of eq. 12),
summed over each subtree (composite bodies ``I^c_i``, additions only, leaves to root), and
``M_ij = S_i^0 . I^c_j S_j^0`` for ``i`` an ancestor of ``j`` or ``j`` itself, with
``S_i^0`` the joint twists in ``O_0``; the other half by symmetry.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from .._dispatch import is_foreign, namespace
from .._errors import InputError
from ..algebra.centroid import centroid_transform
from ..algebra.dual_quaternion import dqtranslation
from ..algebra.inertia import RigidBody, inertia_about_origin
from ..algebra.quaternion import qto_matrix
from ..model.defaults import DEFAULT_BASE_ORIENTATION, DEFAULT_GRAVITY, MODEL_POSE, pose_arguments
from . import passes as P
from . import spatial as X
from .backends import backend_for
from .checks import array_of, check_q, float_dtype, payload_items
from .inputs import Call, add_at_slot, last, link_constants, setup
from .levels import Levels

if TYPE_CHECKING:
    from ..model.model import Model

__all__ = ["dynamics_regressor", "inverse_dynamics", "mass_matrix", "nonlinear_effects"]

#: The ten inertial parameters of a link in Pinocchio's order ``(m, m cx, m cy, m cz, Ixx,
#: Ixy, Iyy, Ixz, Iyz, Izz)``, each as the unit inertia ``(m, h, six)`` it stands for
#: (``six`` in the order ``(ixx, ixy, ixz, iyy, iyz, izz)``).
_UNIT_PARAMETERS = tuple(
    tuple(1.0 if k == j else 0.0 for k in range(10)) for j in (0, 1, 2, 3, 4, 5, 7, 6, 8, 9)
)


@dataclass(frozen=True, eq=False)
class _Motion:
    """One dynamics call: the gravity call's inputs (``call``), ``qd`` and ``qdd`` in slots
    (S, *batch) (``qdd`` None: zero), the constants of :func:`_constants` and the bodies'
    inertias with the payload (10 components, (S, 1 x nb) or (S, *batch))."""

    call: Call
    qd: Any
    qdd: Any
    k: dict[str, Any]
    inertia: P.Parts


def _constants(levels: Levels, c: P.Constants, dtype: Any, nb: int) -> dict[str, Any]:
    """The dynamics' per-slot constants of ``c``'s layout, kept with the gravity passes':
    ``inertia`` (10 components ``(m, h, ixx .. izz)``), the joint twists ``sw = turn u`` and
    ``sv = slide u`` (3 each), ``armature``, each (S, 1 x nb); ``sw``, ``sv`` also cut level
    by level (``sw_levels``, ``sv_levels``) for the loop; ``ancestor`` (n, n, 1 x nb), 1
    where joint ``i`` is joint ``j`` or one of its ancestors."""
    be, xp, layout = c.backend, c.xp, c.layout
    device = be.device(c.turn)
    key = ("dynamics", *be.key, str(dtype), str(device), layout.padded, nb)
    found: dict[str, Any] | None = levels.cache.get(key)
    if found is not None:
        return found
    values = levels.constants(layout)
    shape = (layout.slots,) + (1,) * nb
    model = levels.model
    above = np.eye(model.n)  # above[j, i]: i is j or an ancestor of j
    for j in range(model.n):
        p = model.joint_parent[j]
        if p >= 0:
            above[j] = np.maximum(above[j], above[p])

    def arr(v: Any, s: tuple[int, ...] = shape) -> Any:
        return xp.reshape(xp.asarray(np.array(v), dtype=dtype, device=device), s)

    turn, slide, u = values["turn"], values["slide"], values["u"]
    with be.eager():
        sw = tuple(arr(turn * a) for a in u)
        sv = tuple(arr(slide * a) for a in u)
        found = {
            "inertia": tuple(arr(v) for v in (*values["body"], *values["inertia"])),
            "sw": sw,
            "sv": sv,
            "armature": arr(values["armature"]),
            "any_armature": bool(np.any(model.joint_armature)),
            "sw_levels": [tuple(v[a:b, ...] for v in sw) for a, b in layout.bounds],
            "sv_levels": [tuple(v[a:b, ...] for v in sv) for a, b in layout.bounds],
            "ancestor": arr(above.T, (model.n, model.n) + (1,) * nb),
        }
        levels.cache[key] = found
    return found


def _payload_inertia(model: Model, m: Call, k: dict[str, Any], payload: Any) -> P.Parts:
    """The bodies' inertias (10 components, (S, ...)) with every payload entry's added to
    its joint's body (payloads on the base do not move, and are left out): a
    :class:`~dqgravity.RigidBody` with its inertia, a :class:`~dqgravity.Centroid` as a
    point mass (array fields kept differentiable)."""
    inertia: P.Parts = k["inertia"]
    items = payload_items(model, payload)
    if not items:
        return inertia
    xp, c = m.xp, m.c
    dtype = m.g0[0].dtype
    nb = len(m.batch)
    device = c.backend.device(c.turn)
    for link, entry in items:
        joint = int(model.link_joint[link])
        if joint < 0:
            continue
        placement = model.link_placement[link]
        if entry.is_array:
            mass = array_of(xp, entry.mass, "payload mass", dtype, device)
            com = array_of(xp, entry.com, "payload com", dtype, device)
            r = tuple(float(v) for v in qto_matrix(placement[:4]).reshape(9))
            t = tuple(float(v) for v in dqtranslation(placement))
            moved = P.add(P.matvec(r, tuple(com[i] for i in range(3))), t)
            extra: tuple[Any, ...] = (*(mass * v for v in (1.0, *moved)), *_point(mass, moved))
        else:
            compact = entry.as_compact()
            six = entry.as_inertia() if isinstance(entry, RigidBody) else np.zeros(6)
            turned = inertia_about_origin(placement, compact, six)
            extra = tuple(float(v) for v in (*centroid_transform(placement, compact), *turned))
        slot = int(c.layout.slot_of_joint[joint])
        inertia = add_at_slot(c, inertia, slot, extra, dtype, nb)
    return inertia


def _point(mass: Any, c: P.Parts) -> P.Parts:
    """The six numbers of ``m (|c|^2 E - c c^T)``: a point mass about the origin."""
    cc = P.dot(c, c)
    return (
        mass * (cc - c[0] * c[0]),
        -mass * c[0] * c[1],
        -mass * c[0] * c[2],
        mass * (cc - c[1] * c[1]),
        -mass * c[1] * c[2],
        mass * (cc - c[2] * c[2]),
    )


def _pose(name: str, pose: dict[str, Any]) -> tuple[Any, Any, Any]:
    """``(gravity, base_orientation, payload)`` of the keyword arguments of the call ``name``
    (:func:`dqgravity.model.defaults.pose_arguments`; None: the model's own pose)."""
    return pose_arguments(name, pose, MODEL_POSE)


def _default(value: Any, default: Any) -> Any:
    return default if value is None else value


def _setup_motion(
    model: Model,
    q: Any,
    qd: Any,
    qdd: Any,
    pose: tuple[Any, Any, Any],
    *,
    limits: bool,
) -> _Motion:
    """Validate and convert ``q``, ``qd``, ``qdd`` (each (..., n), broadcast together;
    ``qd``, ``qdd`` None: zero) and the pose ``(gravity, base_orientation, payload)``, and
    make the joint transforms (:func:`dqgravity.arrays.inputs.setup`)."""
    gravity, base_orientation, payload = pose
    gravity = _default(gravity, DEFAULT_GRAVITY)
    base_orientation = _default(base_orientation, DEFAULT_BASE_ORIENTATION)
    fields = [f for _, e in payload_items(model, payload) if e.is_array for f in (e.mass, e.com)]
    given = {"q": q, "qd": qd, "qdd": qdd}
    given = {name: v for name, v in given.items() if v is not None}
    others = (gravity, base_orientation, *fields)
    xp = namespace(*given.values(), *others)
    be = backend_for(xp)
    like = next(v for v in (*given.values(), *others) if is_foreign(v))
    dtype = float_dtype(xp, q if is_foreign(q) else like, "q")
    device = be.device(like)
    arrays = {}
    for name, v in given.items():
        a = array_of(xp, v, name, dtype, device)
        check_q(model, xp, a, limits=limits and name == "q", what=name)
        arrays[name] = a
    try:
        shape = tuple(np.broadcast_shapes(*(tuple(a.shape) for a in arrays.values())))
    except ValueError:
        shapes = ", ".join(f"{name} {tuple(a.shape)}" for name, a in arrays.items())
        raise InputError(f"the shapes of {shapes} do not broadcast together") from None
    arrays = {
        name: a if tuple(a.shape) == shape else xp.broadcast_to(a, shape)
        for name, a in arrays.items()
    }
    call = setup(model, arrays["q"], (gravity, base_orientation, None), limits=limits, checked=True)
    c = call.c

    def slots(name: str) -> Any:
        if name not in arrays:
            return None
        x = xp.moveaxis(arrays[name], -1, 0)
        if c.joint_of_slot is not None:
            x = be.gather(x, c.joint_of_slot)
        return be.contiguous(x)

    k = _constants(model.levels, c, call.g0[0].dtype, len(call.batch))
    inertia = _payload_inertia(model, call, k, payload)
    return _Motion(call, slots("qd"), slots("qdd"), k, inertia)


def _velocities(m: _Motion) -> P.Parts:
    """Twists ``V_i`` and spatial accelerations ``A_i`` (12 components, each (S, *batch)) in
    every ``O_i``, root to leaves (step 1 of the module docstring)."""
    call, k = m.call, m.k
    c = call.c
    revolute = c.revolute
    has_qd, has_qdd = m.qd is not None, m.qdd is not None

    def step(above: P.Parts, x: tuple[P.Parts, ...]) -> P.Parts:
        r, t, sw, sv, rates = x
        twist = X.twist_to_child(r, t, above[:6])
        w, v = twist[:3], twist[3:]
        accel = X.twist_to_child(r, t, above[6:])
        alpha, a = accel[:3], accel[3:]
        if has_qd:  # V_i = B_i^{-1} V_parent + S qd; A_i += V_i x S qd
            qd = rates[0]
            jw = tuple(e * qd for e in sw)
            alpha = P.add(alpha, P.cross(w, jw))
            a = P.add(a, P.cross(v, jw))
            if not revolute:
                jv = tuple(e * qd for e in sv)
                a = P.add(a, P.cross(w, jv))
                v = P.add(v, jv)
            w = P.add(w, jw)
        if has_qdd:  # A_i += S qdd
            qdd = rates[-1]
            alpha = P.add(alpha, tuple(e * qdd for e in sw))
            if not revolute:
                a = P.add(a, tuple(e * qdd for e in sv))
        return w + v + alpha + a

    zero = 0.0 * call.g0[0]
    base = (zero,) * 9 + tuple(-g for g in call.g0)
    rates = tuple(x for x in (m.qd, m.qdd) if x is not None) or (zero,)
    scan = call.scan
    sw = k["sw"] if scan else k["sw_levels"]
    sv = k["sv"] if scan else k["sv_levels"]
    return P.root_to_leaves(c, step, base, (call.r, call.t, sw, sv, rates), scan)


def _efforts(m: _Motion, wrench: P.Parts) -> Any:
    """``tau_i = S_i . W_i + armature_i qdd_i`` (..., n) in joint order (step 4)."""
    call, k = m.call, m.k
    effort = P.dot(k["sw"], wrench[:3])
    if not call.c.revolute:
        effort = effort + P.dot(k["sv"], wrench[3:])
    if m.qdd is not None and k["any_armature"]:
        effort = effort + k["armature"] * m.qdd
    effort = call.xp.broadcast_to(effort, wrench[0].shape)
    return last(call.xp, P.to_joints(call.c, effort))


def _newton_euler(m: _Motion) -> Any:
    """Steps 1-4 of the module docstring: the efforts (..., n)."""
    call = m.call
    motion = _velocities(m)
    own = X.body_wrench(m.inertia, motion[:6], motion[6:])
    total = P.leaves_to_root(call.c, own, call.r, call.t, X.wrench_to_parent, call.scan)
    return _efforts(m, total)


def _no_joints(model: Model, arrays: tuple[Any, ...], tail: tuple[int, ...]) -> Any:
    """The empty result of a model without joints, shaped by the broadcast batch."""
    given = [a for a in arrays if a is not None]
    xp = namespace(*given)
    like = next(a for a in given if is_foreign(a))
    dtype = float_dtype(xp, like, "q")
    device = backend_for(xp).device(like)
    shapes = []
    for name, a in zip(("q", "qd", "qdd"), arrays, strict=False):
        if a is not None:
            a = array_of(xp, a, name, dtype, device)
            check_q(model, xp, a, limits=False, what=name)
            shapes.append(tuple(a.shape[:-1]))
    batch = tuple(np.broadcast_shapes(*shapes))
    return xp.zeros((*batch, *tail), dtype=dtype, device=device)


def _empty_call(model: Model, *arrays: Any) -> bool:
    return model.n == 0 and any(is_foreign(a) for a in arrays if a is not None)


def inverse_dynamics(model: Model, q: Any, qd: Any, qdd: Any, **pose: Any) -> Any:
    """Efforts ``tau`` (..., n) that move the robot with velocities ``qd`` and accelerations
    ``qdd`` at ``q`` (each (..., n), broadcast together), holding it against gravity: the
    recursive Newton-Euler algorithm of the module docstring, armature included, as an
    array of the arguments' library (dtype and device of ``q``). ``gravity`` [m/s^2] in
    the world frame (None: the model's), ``base_orientation`` ``world_from_base`` (None:
    upright) and ``payload`` (Centroids, with number or array fields, and RigidBodies)
    as for :meth:`dqgravity.Model.gravity_torques`; ``qd = qdd = 0`` gives the gravity
    torques."""
    if _empty_call(model, q, qd, qdd):
        return _no_joints(model, (q, qd, qdd), (0,))
    m = _setup_motion(model, q, qd, qdd, _pose("inverse_dynamics", pose), limits=True)
    return _newton_euler(m)


def nonlinear_effects(model: Model, q: Any, qd: Any, **pose: Any) -> Any:
    """Coriolis, centrifugal and gravity efforts (..., n): :func:`inverse_dynamics` with
    ``qdd = 0`` (the terms of ``qdd`` left out)."""
    if _empty_call(model, q, qd):
        return _no_joints(model, (q, qd), (0,))
    m = _setup_motion(model, q, qd, None, _pose("nonlinear_effects", pose), limits=True)
    return _newton_euler(m)


def mass_matrix(model: Model, q: Any, *, payload: Any = None) -> Any:
    """The joint-space inertia matrix ``M(q)`` (..., n, n), symmetric, armature on its
    diagonal: composite rigid bodies in ``O_0`` (module docstring)."""
    if _empty_call(model, q):
        return _no_joints(model, (q,), (0, 0))
    m = _setup_motion(model, q, None, None, (None, None, payload), limits=True)
    call, k = m.call, m.k
    xp, c = call.xp, call.c
    rx, tx = P.pose_pass(c, call.r, call.t, call.scan)
    in_base = X.inertia_to_parent(rx, tx, m.inertia)  # I_i in O_0, about its origin
    composite = P.leaves_to_root(c, in_base, call.r, call.t, lambda r, t, x: x, call.scan)
    sw = P.matvec(rx, k["sw"])
    sv = P.add(P.cross(tx, sw), P.matvec(rx, k["sv"]))  # S_i in O_0, at its origin
    force = X.apply_inertia(composite, sw + sv)  # I^c_j S_j
    joints = tuple(P.to_joints(c, v) for v in (*sw, *sv))
    force = tuple(P.to_joints(c, v) for v in force)
    # upper[i, j] = S_i . I^c_j S_j for i an ancestor of j (or j): M's upper triangle
    upper = k["ancestor"] * sum(
        xp.expand_dims(a, axis=1) * xp.expand_dims(b, axis=0)
        for a, b in zip(joints, force, strict=True)
    )
    n = model.n
    nb = len(call.batch)
    device = c.backend.device(c.turn)
    eye = xp.reshape(xp.eye(n, dtype=upper.dtype, device=device), (n, n) + (1,) * nb)
    mass = upper + xp.permute_dims(upper, (1, 0, *range(2, 2 + nb))) - eye * upper
    if k["any_armature"]:
        mass = mass + eye * xp.expand_dims(P.to_joints(c, k["armature"]), axis=1)
    return xp.permute_dims(mass, (*range(2, 2 + nb), 0, 1))


def dynamics_regressor(model: Model, q: Any, qd: Any, qdd: Any, **pose: Any) -> Any:
    """``Y`` (..., n, 10 L) with ``Y @ model.inertial_parameters()`` the efforts of
    :func:`inverse_dynamics` (without armature and payload): per link, in the order of
    ``model.link_names``, the columns of ``(m, m cx, m cy, m cz, Ixx, Ixy, Iyy, Ixz, Iyz,
    Izz)`` in the link frame, the inertia about its origin (Pinocchio's order).

    Each link's twist and acceleration are moved into its frame; its wrench is linear in
    its ten parameters (:func:`dqgravity.arrays.spatial.body_wrench` of each unit
    parameter), moved into ``O_0`` and projected on the twist ``S_i^0`` of every joint
    that carries the link."""
    n_links = len(model.link_names)
    if _empty_call(model, q, qd, qdd):
        return _no_joints(model, (q, qd, qdd), (0, 10 * n_links))
    pose_of = pose_arguments("dynamics_regressor", pose, MODEL_POSE, payload=False)
    m = _setup_motion(model, q, qd, qdd, pose_of, limits=False)
    call, k = m.call, m.k
    xp, c, be = call.xp, call.c, call.c.backend
    motion = _velocities(m)
    rx, tx = P.pose_pass(c, call.r, call.t, call.scan)
    links = link_constants(model.levels, c, call.g0[0].dtype, len(call.batch))
    index = links["index"]
    # the base row: at rest, accelerating up against gravity; its pose the identity
    rest = (*(0.0,) * 9, *(-g for g in call.g0))
    identity = (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0)

    def picked(values: P.Parts, row: tuple[Any, ...]) -> P.Parts:
        return tuple(
            be.gather(xp.concat([v, xp.zeros_like(v[:1, ...]) + b], axis=0), index)
            for v, b in zip(values, row, strict=True)
        )

    at = picked(motion, rest)
    xj = picked(rx + tx, identity)
    rp, tp = links["r"], links["t"]  # joint_from_link
    twist = X.twist_to_child(rp, tp, at[:6])
    accel = X.twist_to_child(rp, tp, at[6:])
    rl = P.matmul(xj[:9], rp)
    tl = P.add(xj[9:], P.matvec(xj[:9], tp))
    sw = P.matvec(rx, k["sw"])
    sv = P.add(P.cross(tx, sw), P.matvec(rx, k["sv"]))
    rows = tuple(xp.expand_dims(v, axis=1) for v in (*sw, *sv))
    columns = []
    for unit in _UNIT_PARAMETERS:
        wrench = X.wrench_to_parent(rl, tl, X.body_wrench(unit, twist, accel))
        projected = sum(a * xp.expand_dims(b, axis=0) for a, b in zip(rows, wrench, strict=True))
        columns.append(links["carries"] * projected)
    y = P.to_joints(c, xp.stack(columns, axis=2))  # (n, L, 10, *batch)
    nb = len(call.batch)
    y = xp.permute_dims(y, (*range(3, 3 + nb), 0, 1, 2))
    return xp.reshape(y, (*call.batch, model.n, 10 * n_links))
