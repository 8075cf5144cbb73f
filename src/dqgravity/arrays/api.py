"""The public calls on arrays of JAX, PyTorch or any array API library.

``Model.gravity_torques``, ``centroids``, ``local_gravity``, ``potential_energy``,
``center_of_mass`` and ``gravity_regressor``, and the dynamics ``inverse_dynamics``,
``nonlinear_effects``, ``mass_matrix`` and ``dynamics_regressor`` (written in
:mod:`dqgravity.arrays.dynamics`, re-exported here), come here when an argument is such an
array (:func:`dqgravity._dispatch.foreign_call`); the results are arrays of that library,
with the dtype of ``q`` (float64 or float32; integers give the library's default float)
on ``q``'s device. Every argument is differentiable: ``q``, ``gravity``,
``base_orientation`` and payload centroids made with array fields
(``dqg.Centroid(mass, com)``).

Each call validates its arguments (:mod:`dqgravity.arrays.checks`: shapes and dtypes
always, values only when not traced), turns the model's constants into arrays of the
namespace once (kept in :attr:`dqgravity.Model.levels`; both in
:func:`dqgravity.arrays.inputs.setup`), and runs the level passes of
:mod:`dqgravity.arrays.passes`: a Python loop over the depth levels, or, where the
namespace's adapter asks for it (:meth:`~dqgravity.arrays.backends.base.Backend.use_scan`:
JAX on trees at least :data:`SCAN_DEPTH` levels deep and single configurations under
``jit``), one scan over the levels. What differs between libraries is in their adapters
(:mod:`dqgravity.arrays.backends`); this module is written against the adapter only.
Nothing is converted to NumPy inside, so the calls work under ``jax.jit``, ``vmap``,
``grad``, ``jacfwd``, ``jacrev`` and ``torch.compile``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from .._dispatch import is_foreign
from ..model.defaults import pose_arguments
from . import passes as P
from .backends.jax import SCAN_DEPTH
from .dynamics import dynamics_regressor, inverse_dynamics, mass_matrix, nonlinear_effects
from .inputs import Call, empty, last, link_constants, setup, stack

if TYPE_CHECKING:
    from ..model.model import Model

__all__ = [
    "SCAN_DEPTH",
    "center_of_mass",
    "centroids",
    "dynamics_regressor",
    "gravity_regressor",
    "gravity_torques",
    "inverse_dynamics",
    "local_gravity",
    "mass_matrix",
    "nonlinear_effects",
    "passes",
    "potential_energy",
]


def passes(model: Model, q: Any, **pose: Any) -> tuple[Any, Any, Any]:
    """Efforts (..., n), accumulated centroids ``A_i`` (..., n, 4) and gravity ``g_i``
    (..., n, 3) in each ``O_i``, as arrays of ``q``'s library: both passes once
    (eq. 28-36). Arguments as for :meth:`dqgravity.Model.gravity_torques`."""
    if model.n == 0 and is_foreign(q):
        return empty(model, q, (0,)), empty(model, q, (0, 4)), empty(model, q, (0, 3))
    call = _pose_call(model, q, pose, "passes")
    effort, a, g = _both_passes(call)
    return effort, stack(call, a), stack(call, g)


def _both_passes(call: Call) -> tuple[Any, P.Parts, P.Parts]:
    """The efforts (..., n) in joint order, and ``A_i``, ``g_i`` as slot components."""
    g = P.gravity_pass(call.c, call.r, call.g0, call.scan)
    a, _ = P.centroid_pass(call.c, call.r, call.t, call.body, call.scan)
    return last(call.xp, P.to_joints(call.c, P.efforts(call.c, a, g))), a, g


def gravity_torques(model: Model, q: Any, **pose: Any) -> Any:
    """Gravity efforts (..., n) (eq. 28-29) as an array of ``q``'s library."""
    if model.n == 0 and is_foreign(q):
        return empty(model, q, (0,))
    call = _pose_call(model, q, pose, "gravity_torques")
    efforts = P.torques(call.c, call.r, call.t, call.body, call.g0, call.scan)
    return last(call.xp, P.to_joints(call.c, efforts))


def _pose_call(
    model: Model, q: Any, pose: dict[str, Any], name: str, *, limits: bool = True
) -> Call:
    """:func:`setup` with the pose keyword arguments ``pose`` of the call ``name`` (the
    defaults where absent)."""
    return setup(model, q, pose_arguments(name, pose), limits=limits)


def centroids(model: Model, q: Any, **pose: Any) -> Any:
    """Accumulated centroids ``A_i`` (..., n, 4) (eq. 32-33); ``pose`` as for :func:`passes`."""
    if model.n == 0 and is_foreign(q):
        return empty(model, q, (0, 4))
    call = _pose_call(model, q, pose, "centroids")
    a, _ = P.centroid_pass(call.c, call.r, call.t, call.body, call.scan)
    return stack(call, a)


def local_gravity(model: Model, q: Any, **pose: Any) -> Any:
    """Gravity ``g_i`` (..., n, 3) in each ``O_i`` (eq. 34); ``pose`` as for :func:`passes`."""
    if model.n == 0 and is_foreign(q):
        return empty(model, q, (0, 3))
    call = _pose_call(model, q, pose, "local_gravity")
    return stack(call, P.gravity_pass(call.c, call.r, call.g0, call.scan))


def _robot_centroid(call: Call) -> P.Parts:
    """``A_0`` (4 components, each (*batch)): ``C_0 + sum_roots B_i A_i B_i^{-*}``."""
    if not call.r:
        return call.base
    _, roots = P.centroid_pass(call.c, call.r, call.t, call.body, call.scan)
    return tuple(a + b for a, b in zip(roots, call.base, strict=True))


def potential_energy(model: Model, q: Any, **pose: Any) -> Any:
    """``V = -g_0 . dual(A_0)`` [J], shape (...), as an array of ``q``'s library."""
    call = _pose_call(model, q, pose, "potential_energy", limits=False)
    a0 = _robot_centroid(call)
    energy = -P.dot(a0[1:], call.g0)
    return call.xp.broadcast_to(energy, call.batch) if not call.r else energy


def center_of_mass(model: Model, q: Any, **pose: Any) -> Any:
    """``dual(A_0) / direct(A_0)`` (eq. 17) [m] in ``O_0``, shape (..., 3); the origin for a
    massless robot. ``gravity`` and ``base_orientation`` are checked but do not change it."""
    call = _pose_call(model, q, pose, "center_of_mass", limits=False)
    xp = call.xp
    a0 = _robot_centroid(call)
    m = xp.broadcast_to(xp.asarray(a0[0], dtype=call.g0[0].dtype), call.batch)
    zero = m == 0.0
    safe = xp.where(zero, xp.ones_like(m), m)
    return xp.stack([xp.where(zero, xp.zeros_like(m), h / safe) for h in a0[1:]], axis=-1)


def gravity_regressor(model: Model, q: Any, **pose: Any) -> Any:
    """The regressor ``Y`` (..., n, 4 L) of :func:`dqgravity.reference.regressor.gravity_regressor`
    as an array of ``q``'s library: built in ``O_0`` from one pose pass (eq. 12)."""
    call = setup(model, q, pose_arguments("gravity_regressor", pose, payload=False), limits=False)
    xp, c = call.xp, call.c
    n_links = len(model.link_names)
    if not call.r:
        return xp.zeros((*call.batch, 0, 4 * n_links), dtype=call.g0[0].dtype)
    rx, tx = P.pose_pass(c, call.r, call.t, call.scan)
    links = link_constants(model.levels, c, call.g0[0].dtype, len(call.batch))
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
