"""The front door: every call on a robot model, as a free function ``f(model, ...)``.

As Pinocchio's ``computeGeneralizedGravity(model, data, q)`` and MuJoCo's ``mj_*`` calls
take the model first, each public computation is a function of the model here, and the
same function is attached to :class:`dqgravity.Model` as the method of the same name, so
``robot.gravity_torques(q)`` *is* ``gravity_torques(robot, q)``: one implementation and one
docstring. :class:`~dqgravity.Model` itself (``model/model.py``) imports no algorithm; it
only declares these names, and this module, imported by ``dqgravity/__init__.py`` before
anything can use a model, binds them.

This is also the one router: :func:`route` decides, for every call, where it runs. NumPy
arrays, lists and numbers go to the NumPy implementation (the C core, or without it the
plain-Python fallback, for the gravity passes; the NumPy reference for the rest); a PyTorch
CPU tensor that nothing differentiates goes to the C core too (its values in, a tensor of
its dtype out); any other array of another library (JAX, PyTorch with autograd or on
another device, the array API standard, tracers) goes to :mod:`dqgravity.arrays.api`. The
most common call, ``gravity_torques(q)`` with a NumPy array and the default pose
arguments, is recognised first and goes straight to the model's compiled kernel.

The public signatures live here, once: each call's keyword arguments ``gravity``,
``base_orientation`` and ``payload`` with their defaults. The layers below (the C core's
wrappers in :mod:`dqgravity.fast`, the reference, :mod:`dqgravity.arrays.api`) take them as
``**pose`` and read them with :func:`dqgravity.model.defaults.pose_arguments`; each
function's documentation stays with the implementation that holds it, and the call here
shows it (:func:`_documented_by`).

The model's lazily made companions are attached here too, each computed on first use and
kept on the model (read-only): ``plan`` (the C core's packed rows), ``levels`` (the
array-API passes' depth levels) and ``default_kernel`` (the compiled call with the default
pose arguments, which :func:`gravity_torques` runs for its most common call).
"""

from __future__ import annotations

from collections.abc import Callable
from functools import cached_property, wraps
from typing import Any, ParamSpec, TypeVar

import numpy as np
from numpy.typing import ArrayLike

from ._dispatch import (
    cpu_values,
    foreign_call,
    is_foreign,
    payload_is_foreign,
    plain_cpu_tensor,
    tensor_like,
)
from ._errors import InputError
from ._typing import Array
from .analysis import base_wrench as _base_wrench
from .analysis.envelope import torque_envelope
from .analysis.sweep import torque_sweep
from .arrays.levels import Levels, make_levels
from .fast import compiled as _fast
from .fast import dynamics as _fast_dynamics
from .fast.compiled import compile_gravity, default_kernel
from .fast.core import core
from .fast.plan import Plan, make_plan
from .model.configuration import refuse_ball_joints
from .model.defaults import DEFAULT_BASE_ORIENTATION, DEFAULT_GRAVITY
from .model.model import Model
from .model.validate import PayloadLike, check_batch_size
from .reference import derivatives as _derivatives
from .reference import dynamics as _dynamics
from .reference import energy as _energy
from .reference import regressor as _regressor

__all__ = [
    "base_wrench",
    "center_of_mass",
    "centroids",
    "compile_gravity",
    "default_kernel",
    "dynamics_regressor",
    "gravity_jacobian",
    "gravity_regressor",
    "gravity_torques",
    "inverse_dynamics",
    "levels",
    "local_gravity",
    "mass_matrix",
    "nonlinear_effects",
    "passes",
    "plan",
    "potential_energy",
    "torque_envelope",
    "torque_sweep",
]


_P = ParamSpec("_P")
_R = TypeVar("_R")
_F = TypeVar("_F", bound=Callable[..., Any])

#: The three places a call can run (see :func:`route`).
NUMPY, TENSOR, ARRAYS = "numpy", "tensor", "arrays"


def route(q: Any, gravity: Any, base_orientation: Any, payload: Any, *, on_core: bool) -> str:
    """Where a call with these arguments runs: :data:`NUMPY`, :data:`TENSOR` (a plain
    PyTorch CPU tensor through the C core, for calls with ``on_core``) or :data:`ARRAYS`.

    NumPy arrays, lists and numbers are recognised by their type alone, so they pay a few
    tens of nanoseconds for the other libraries (:func:`dqgravity._dispatch.foreign_call`).
    """
    if not foreign_call(q, gravity, base_orientation, payload):
        return NUMPY
    if on_core and core is not None and plain_cpu_tensor(q, gravity, base_orientation, payload):
        return TENSOR
    return ARRAYS


def _documented_by(source: Callable[..., Any]) -> Callable[[_F], _F]:
    """The decorated function with the documentation of ``source``, the implementation
    that holds it; its signature stays its own (the layers below take ``**pose``)."""

    def document(function: _F) -> _F:
        function.__doc__ = source.__doc__
        return function

    return document


def _routed(
    numpy_call: Callable[..., _R], per_config: int, model: Model, q: Any, **pose: Any
) -> _R:
    """``numpy_call(model, q, **pose)`` behind :func:`route`; the other libraries' arrays
    run the function of the same name in :mod:`dqgravity.arrays.api`. ``per_config``
    (float64 values a configuration's results hold, per joint; 0: none) marks a call the C
    core serves for a plain PyTorch CPU tensor."""
    get = pose.get
    where = route(
        q, get("gravity"), get("base_orientation"), get("payload"), on_core=bool(per_config)
    )
    if where == NUMPY:
        return numpy_call(model, q, **pose)
    name = numpy_call.__name__
    if where == TENSOR:
        shape = tuple(int(k) for k in q.shape)
        if shape:  # refused before the values are copied out of the tensor
            check_batch_size(shape, max(per_config * model.n, shape[-1]))
        values: Any = numpy_call(model, cpu_values(q), **pose)
        if isinstance(values, tuple):
            return tuple(tensor_like(q, v) for v in values)  # type: ignore[return-value]
        return tensor_like(q, values)  # type: ignore[no-any-return]
    refuse_ball_joints(model, f"{name} on arrays of another library (pass NumPy arrays)")
    from .arrays import api

    result: _R = getattr(api, name)(model, q, **pose)
    return result


@_documented_by(_fast.gravity_torques)
def gravity_torques(
    model: Model,
    q: ArrayLike,
    *,
    gravity: ArrayLike = DEFAULT_GRAVITY,
    base_orientation: ArrayLike = DEFAULT_BASE_ORIENTATION,
    payload: PayloadLike = None,
) -> Array:
    if (
        payload is None
        and gravity is DEFAULT_GRAVITY
        and base_orientation is DEFAULT_BASE_ORIENTATION
        and type(q) is np.ndarray
        and 0 < q.ndim < 3
        and core is not None
    ):
        # the common call: the model's own kernel, which checks shape, limits and NaN in
        # C; anything it does not take goes to its careful path
        result: Array = model.default_kernel(q)
        return result
    pose = {"gravity": gravity, "base_orientation": base_orientation, "payload": payload}
    return _routed(_fast.gravity_torques, 1, model, q, **pose)


@_documented_by(_fast.passes)
def passes(
    model: Model,
    q: ArrayLike,
    *,
    gravity: ArrayLike = DEFAULT_GRAVITY,
    base_orientation: ArrayLike = DEFAULT_BASE_ORIENTATION,
    payload: PayloadLike = None,
) -> tuple[Array, Array, Array]:
    pose = {"gravity": gravity, "base_orientation": base_orientation, "payload": payload}
    return _routed(_fast.passes, 8, model, q, **pose)


@_documented_by(_fast.centroids)
def centroids(
    model: Model,
    q: ArrayLike,
    *,
    gravity: ArrayLike = DEFAULT_GRAVITY,
    base_orientation: ArrayLike = DEFAULT_BASE_ORIENTATION,
    payload: PayloadLike = None,
) -> Array:
    pose = {"gravity": gravity, "base_orientation": base_orientation, "payload": payload}
    return _routed(_fast.centroids, 8, model, q, **pose)


@_documented_by(_fast.local_gravity)
def local_gravity(
    model: Model,
    q: ArrayLike,
    *,
    gravity: ArrayLike = DEFAULT_GRAVITY,
    base_orientation: ArrayLike = DEFAULT_BASE_ORIENTATION,
    payload: PayloadLike = None,
) -> Array:
    pose = {"gravity": gravity, "base_orientation": base_orientation, "payload": payload}
    return _routed(_fast.local_gravity, 8, model, q, **pose)


@_documented_by(_energy.center_of_mass)
def center_of_mass(
    model: Model,
    q: ArrayLike,
    *,
    gravity: ArrayLike = DEFAULT_GRAVITY,
    base_orientation: ArrayLike = DEFAULT_BASE_ORIENTATION,
    payload: PayloadLike = None,
) -> Array:
    pose = {"gravity": gravity, "base_orientation": base_orientation, "payload": payload}
    return _routed(_energy.center_of_mass, 0, model, q, **pose)


@_documented_by(_energy.potential_energy)
def potential_energy(
    model: Model,
    q: ArrayLike,
    *,
    gravity: ArrayLike = DEFAULT_GRAVITY,
    base_orientation: ArrayLike = DEFAULT_BASE_ORIENTATION,
    payload: PayloadLike = None,
) -> Array:
    pose = {"gravity": gravity, "base_orientation": base_orientation, "payload": payload}
    return _routed(_energy.potential_energy, 0, model, q, **pose)


@_documented_by(_regressor.gravity_regressor)
def gravity_regressor(
    model: Model,
    q: ArrayLike,
    *,
    gravity: ArrayLike = DEFAULT_GRAVITY,
    base_orientation: ArrayLike = DEFAULT_BASE_ORIENTATION,
) -> Array:
    pose = {"gravity": gravity, "base_orientation": base_orientation}
    return _routed(_regressor.gravity_regressor, 0, model, q, **pose)


@_documented_by(_derivatives.gravity_jacobian)
def gravity_jacobian(
    model: Model,
    q: ArrayLike,
    *,
    gravity: ArrayLike = DEFAULT_GRAVITY,
    base_orientation: ArrayLike = DEFAULT_BASE_ORIENTATION,
    payload: PayloadLike = None,
) -> Array:
    pose = {"gravity": gravity, "base_orientation": base_orientation, "payload": payload}
    return _derivatives.gravity_jacobian(model, q, **pose)


def route_dynamics(*arguments: Any, payload: Any = None) -> str:
    """Where a dynamics call runs: :data:`NUMPY` when every argument (``q``, ``qd``,
    ``qdd``, ``gravity``, ``base_orientation``) is NumPy, a list or a number and the
    payload holds numbers, else :data:`ARRAYS`. Velocities and accelerations count as much
    as ``q``: a JAX ``qd`` sends the call to JAX."""
    if any(is_foreign(x) for x in arguments) or (
        payload is not None and payload_is_foreign(payload)
    ):
        return ARRAYS
    return NUMPY


def _routed_dynamics(reference_call: Callable[_P, _R]) -> Callable[_P, _R]:
    """A dynamics call behind :func:`route_dynamics`. NumPy inputs run the C core's
    function of the same name (:mod:`dqgravity.fast.dynamics`), or without the core the
    reference (:mod:`dqgravity.reference.dynamics`), which a model with ball joints runs
    too; the other libraries' arrays run the
    function of the same name in :mod:`dqgravity.arrays.api`. Name, signature and
    documentation are those of the reference, the specification."""
    name = reference_call.__name__
    numpy_call: Callable[_P, _R] = reference_call if core is None else getattr(_fast_dynamics, name)

    @wraps(reference_call)
    def call(*args: _P.args, **kwargs: _P.kwargs) -> _R:
        arguments = (*args[1:], *(v for k, v in kwargs.items() if k != "payload"))
        if route_dynamics(*arguments, payload=kwargs.get("payload")) == NUMPY:
            if len(getattr(args[0], "ball_rows", ())):
                return reference_call(*args, **kwargs)  # the C core's rows turn by angles
            return numpy_call(*args, **kwargs)
        refuse_ball_joints(args[0], f"{name} on arrays of another library (pass NumPy arrays)")
        from .arrays import api

        other = getattr(api, name, None)
        if other is None:
            raise InputError(
                f"{name} takes NumPy arrays, lists or numbers; arrays of "
                f"{_libraries(arguments)} are not supported by it yet (pass numpy arrays)"
            )
        result: _R = other(*args, **kwargs)
        return result

    return call


def _libraries(arguments: tuple[Any, ...]) -> str:
    """The libraries of the foreign ``arguments``, for an error message."""
    names = {type(x).__module__.partition(".")[0] for x in arguments if is_foreign(x)}
    return ", ".join(sorted(names)) or "another library"


_routed_inverse_dynamics = _routed_dynamics(_dynamics.inverse_dynamics)
_routed_nonlinear_effects = _routed_dynamics(_dynamics.nonlinear_effects)
_routed_mass_matrix = _routed_dynamics(_dynamics.mass_matrix)
_ndarray = np.ndarray
# the hot paths of the dynamics (here only: fast.dynamics is their careful path), with the
# core's calls looked up once; the model's dynamics plan is kept in its instance dictionary
# as ``dynamics_plan`` (fast.dynamics.dynamics_plan), read there as an attribute (a plan
# exists only with the core)
_core_rnea = _fast_dynamics.core_rnea
_core_crba = _fast_dynamics.core_crba
_THREADS = _fast_dynamics.THREADS
_KEPT = _fast_dynamics.KEPT


@_documented_by(_dynamics.inverse_dynamics)
def inverse_dynamics(
    model: Model,
    q: ArrayLike,
    qd: ArrayLike,
    qdd: ArrayLike,
    *,
    gravity: ArrayLike | None = None,
    base_orientation: ArrayLike | None = None,
    payload: PayloadLike = None,
) -> Array:
    if gravity is None and base_orientation is None and payload is None:
        # the common call, the model's own pose, straight to the core once the model's plan
        # is made: the core takes NumPy arrays of one shape, finite, within the limits and
        # with finite efforts, and returns None for anything else (the careful path then
        # checks, raises, warns or converts)
        kept = getattr(model, _KEPT, None)  # none until the careful path makes it
        if kept is not None:
            result: Array | None = _core_rnea(kept, q, qd, qdd, _THREADS)
            if result is not None:
                return result
    return _routed_inverse_dynamics(
        model, q, qd, qdd, gravity=gravity, base_orientation=base_orientation, payload=payload
    )


@_documented_by(_dynamics.nonlinear_effects)
def nonlinear_effects(
    model: Model,
    q: ArrayLike,
    qd: ArrayLike,
    *,
    gravity: ArrayLike | None = None,
    base_orientation: ArrayLike | None = None,
    payload: PayloadLike = None,
) -> Array:
    if gravity is None and base_orientation is None and payload is None and type(q) is _ndarray:
        kept = getattr(model, _KEPT, None)  # the common call, as above, with qdd = 0
        if kept is not None:
            result: Array | None = _core_rnea(kept, q, qd, np.zeros(q.shape), _THREADS)
            if result is not None:
                return result
    return _routed_nonlinear_effects(
        model, q, qd, gravity=gravity, base_orientation=base_orientation, payload=payload
    )


@_documented_by(_dynamics.mass_matrix)
def mass_matrix(model: Model, q: ArrayLike, *, payload: PayloadLike = None) -> Array:
    if payload is None:  # the common call, as above
        kept = getattr(model, _KEPT, None)
        if kept is not None:
            result: Array | None = _core_crba(kept, q, _THREADS)
            if result is not None:
                return result
    return _routed_mass_matrix(model, q, payload=payload)


_routed_dynamics_regressor = _routed_dynamics(_dynamics.dynamics_regressor)


@_documented_by(_dynamics.dynamics_regressor)
def dynamics_regressor(
    model: Model,
    q: ArrayLike,
    qd: ArrayLike,
    qdd: ArrayLike,
    *,
    gravity: ArrayLike | None = None,
    base_orientation: ArrayLike | None = None,
) -> Array:
    return _routed_dynamics_regressor(
        model, q, qd, qdd, gravity=gravity, base_orientation=base_orientation
    )


@_documented_by(_base_wrench.base_wrench)
def base_wrench(
    model: Model,
    q: ArrayLike,
    *,
    gravity: ArrayLike | None = None,
    base_orientation: ArrayLike | None = None,
    payload: PayloadLike = None,
) -> Array:
    pose = {"gravity": gravity, "base_orientation": base_orientation, "payload": payload}
    return _base_wrench.base_wrench(model, q, **pose)


def plan(model: Model) -> Plan:
    """The compiled kernels' plan of ``model``, shape (n + 1, PLAN_COLUMNS), read-only.

    Kept on the model as :attr:`Model.plan` (made on first use); see
    :func:`dqgravity.fast.plan.make_plan`.
    """
    return make_plan(model)


def levels(model: Model) -> Levels:
    """The joints of ``model`` grouped by depth for the array-API passes.

    Kept on the model as :attr:`Model.levels` (made on first use): the compact and padded
    slot layouts, their constants, and a bounded cache of those constants as arrays of the
    namespaces, dtypes and devices met (see :mod:`dqgravity.arrays`).
    """
    return make_levels(model)


def _kept(function: Any, name: str) -> cached_property[Any]:
    """``function(model)`` as a property made on first use and kept on the model."""
    prop: cached_property[Any] = cached_property(function)
    prop.__set_name__(Model, name)
    return prop


def _attach() -> None:
    """Bind the calls to :class:`Model` (each method is the function of the same name)."""
    kept = {"plan": plan, "levels": levels, "default_kernel": default_kernel}
    for name, function in kept.items():
        setattr(Model, name, _kept(function, name))
    methods: dict[str, Any] = {
        "gravity_torques": gravity_torques,
        "centroids": centroids,
        "local_gravity": local_gravity,
        "compile": compile_gravity,
        "gravity_regressor": gravity_regressor,
        "gravity_jacobian": gravity_jacobian,
        "potential_energy": potential_energy,
        "center_of_mass": center_of_mass,
        "torque_envelope": torque_envelope,
        "torque_sweep": torque_sweep,
        "inverse_dynamics": inverse_dynamics,
        "nonlinear_effects": nonlinear_effects,
        "mass_matrix": mass_matrix,
        "dynamics_regressor": dynamics_regressor,
    }
    for name, function in methods.items():
        setattr(Model, name, function)


_attach()
