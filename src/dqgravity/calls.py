"""The front door: every call on a robot model, as a free function ``f(model, ...)``.

As Pinocchio's ``computeGeneralizedGravity(model, data, q)`` and MuJoCo's ``mj_*`` calls
take the model first, each public computation is a function of the model here, and the
same function is attached to :class:`dqgravity.Model` as the method of the same name, so
``robot.gravity_torques(q)`` *is* ``gravity_torques(robot, q)``: one implementation and one
docstring. :class:`~dqgravity.Model` itself (``model/model.py``) imports no algorithm; it
only declares these names, and this module, imported by ``dqgravity/__init__.py`` before
anything can use a model, binds them.

The model's lazily made companions are attached here too, each computed on first use and
kept on the model (read-only): ``plan`` (the C core's packed rows), ``levels`` (the
array-API passes' depth levels) and ``default_kernel`` (the compiled call with the default
pose arguments, which :func:`gravity_torques` runs for its most common call).
"""

from __future__ import annotations

from collections.abc import Callable
from functools import cached_property, wraps
from typing import Any, ParamSpec, TypeVar

from ._dispatch import foreign_call
from .analysis.envelope import torque_envelope
from .analysis.sweep import torque_sweep
from .arrays.levels import Levels, make_levels
from .fast.compiled import (
    centroids,
    compile_gravity,
    default_kernel,
    gravity_torques,
    local_gravity,
    passes,
)
from .fast.plan import Plan, make_plan
from .model.model import Model
from .reference import energy as _energy
from .reference import regressor as _regressor
from .reference.derivatives import gravity_jacobian

__all__ = [
    "center_of_mass",
    "centroids",
    "compile_gravity",
    "default_kernel",
    "gravity_jacobian",
    "gravity_regressor",
    "gravity_torques",
    "levels",
    "local_gravity",
    "passes",
    "plan",
    "potential_energy",
    "torque_envelope",
    "torque_sweep",
]


_P = ParamSpec("_P")
_R = TypeVar("_R")


def _routed(numpy_call: Callable[_P, _R]) -> Callable[_P, _R]:
    """``numpy_call`` (NumPy, lists, numbers), or the function of the same name in
    :mod:`dqgravity.arrays.api` when an argument is another library's array (JAX, PyTorch,
    the array API standard): the result is then an array of that library. Name,
    signature and documentation are those of ``numpy_call``."""
    name = numpy_call.__name__

    @wraps(numpy_call)
    def call(*args: _P.args, **kwargs: _P.kwargs) -> _R:
        get = kwargs.get
        q = args[1] if len(args) > 1 else get("q")
        if foreign_call(q, get("gravity"), get("base_orientation"), get("payload")):
            from .arrays import api

            found: _R = getattr(api, name)(*args, **kwargs)
            return found
        return numpy_call(*args, **kwargs)

    return call


center_of_mass = _routed(_energy.center_of_mass)
potential_energy = _routed(_energy.potential_energy)
gravity_regressor = _routed(_regressor.gravity_regressor)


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
    }
    for name, function in methods.items():
        setattr(Model, name, function)


_attach()
