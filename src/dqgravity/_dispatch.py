"""Which arguments are arrays of another library than NumPy, and whether they are traced.

The public calls test their arguments with :func:`foreign_call` after their NumPy fast
path: a NumPy array, a list, a tuple or a number is recognised by its type alone (a few
tens of nanoseconds), so NumPy callers pay nothing for the other backends, and
``array_api_compat`` is imported only when an argument really is a JAX array, a PyTorch
tensor or another array-API object. This module imports nothing of the package but its
errors and bounds: it sits on the ground floor with them, so that every layer (the
algebra's :class:`~dqgravity.Centroid` included) may ask it.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from types import ModuleType
from typing import Any

import numpy as np

from ._bounds import MAX_LENGTH, MAX_MASS
from ._errors import InputError

__all__ = [
    "check_centroid_arrays",
    "cpu_values",
    "foreign_call",
    "is_foreign",
    "is_traced",
    "namespace",
    "payload_is_foreign",
    "plain_cpu_tensor",
    "tensor_like",
    "to_numpy",
]

#: Types that are never another library's array: what the NumPy path takes.
_PLAIN = frozenset({np.ndarray, list, tuple, float, int, bool, str, bytes, type(None), dict})
#: Libraries whose arrays may lack ``__array_namespace__`` (``array_api_compat`` wraps them).
_WRAPPED = ("torch", "jax", "jaxlib", "cupy", "dask", "sparse", "ndonnx")


def is_foreign(value: Any) -> bool:
    """True for an array of another library than NumPy (JAX, PyTorch, array-API objects)."""
    kind = type(value)
    if kind in _PLAIN or isinstance(value, (np.ndarray, np.generic)):
        return False
    if hasattr(kind, "__array_namespace__"):
        return True
    return kind.__module__.partition(".")[0] in _WRAPPED and hasattr(value, "shape")


def payload_is_foreign(payload: Any) -> bool:
    """True when a payload mapping holds a :class:`~dqgravity.Centroid` with array fields."""
    if payload is None or not isinstance(payload, Mapping):
        return False
    for value in payload.values():
        for c in value if isinstance(value, (list, tuple)) else (value,):
            if getattr(c, "is_array", False) is True:
                return True
    return False


def foreign_call(q: Any, gravity: Any, base_orientation: Any, payload: Any) -> bool:
    """True when any argument of a gravity call is another library's array: the call then
    runs :mod:`dqgravity.arrays.api` instead of the C core."""
    return (
        is_foreign(q)
        or is_foreign(gravity)
        or is_foreign(base_orientation)
        or (payload is not None and payload_is_foreign(payload))
    )


def plain_cpu_tensor(q: Any, gravity: Any, base_orientation: Any, payload: Any) -> bool:
    """True for a call the C core can serve with the same result: ``q`` a concrete PyTorch
    CPU tensor of float64 or float32 that nothing differentiates (no ``requires_grad``,
    not traced, not wrapped by ``torch.func``), and every other argument plain (NumPy,
    lists, numbers, Centroids of numbers). The C core agrees with the level passes to
    round-off (1e-12) and runs a batch many times faster than eager PyTorch; anything
    that needs autograd, another device or a trace takes the level passes."""
    if type(q).__module__.partition(".")[0] != "torch":
        return False
    import torch

    if type(q) is not torch.Tensor or q.device.type != "cpu" or q.requires_grad:
        return False
    if q.dtype not in (torch.float64, torch.float32) or is_traced(q):
        return False
    wrapped = getattr(getattr(torch._C, "_functorch", None), "is_functorch_wrapped_tensor", None)
    if wrapped is not None and wrapped(q):
        return False
    return not (
        is_foreign(gravity)
        or is_foreign(base_orientation)
        or (payload is not None and payload_is_foreign(payload))
    )


def cpu_values(q: Any) -> np.ndarray[Any, Any]:
    """The values of a :func:`plain_cpu_tensor` as float64 NumPy (no copy for float64)."""
    return np.asarray(q.detach().numpy(), dtype=np.float64)


def tensor_like(q: Any, out: np.ndarray[Any, Any]) -> Any:
    """``out`` as a CPU tensor of ``q``'s dtype (sharing memory when that is float64)."""
    import torch

    return torch.from_numpy(out).to(q.dtype)


def namespace(*values: Any) -> ModuleType:
    """The array API namespace of the foreign ``values`` (through ``array_api_compat``).

    Raises :class:`~dqgravity.InputError` when they come from different libraries, or when
    ``array_api_compat`` is missing for a library that needs it (PyTorch).
    """
    arrays = [v for v in values if is_foreign(v)]
    try:
        import array_api_compat
    except ImportError:  # pragma: no cover - the extras install it
        spaces = {
            id(v.__array_namespace__()): v for v in arrays if hasattr(v, "__array_namespace__")
        }
        if len(spaces) == 1 and len(arrays) == len(values):
            found: ModuleType = next(iter(spaces.values())).__array_namespace__()
            return found
        raise InputError(
            "arrays of JAX or PyTorch need array-api-compat: pip install 'dqgravity[jax]' "
            "or 'dqgravity[torch]'"
        ) from None
    try:
        xp: ModuleType = array_api_compat.array_namespace(*arrays)
    except TypeError as error:
        kinds = sorted({f"{type(v).__module__}.{type(v).__name__}" for v in arrays})
        raise InputError(
            f"the arguments mix arrays of different libraries ({', '.join(kinds)}); "
            "pass them all as one kind"
        ) from error
    return xp


def is_traced(value: Any) -> bool:
    """True while ``value`` is being traced: a JAX tracer (``jit``, ``vmap``, ``grad``, ...)
    or a PyTorch tensor under ``torch.compile`` / ``torch.jit.trace``.

    A traced array has no values yet, so the checks that need them (finiteness, bounds,
    joint limits) are skipped; the shape and dtype checks still run.
    """
    root = type(value).__module__.partition(".")[0]
    if root in ("jax", "jaxlib"):
        import jax

        return isinstance(value, jax.core.Tracer)
    if root == "torch":
        import torch

        tracing = getattr(torch.jit, "is_tracing", None)
        return bool(torch.compiler.is_compiling() or (tracing is not None and tracing()))
    return False


def to_numpy(x: Any) -> np.ndarray[Any, Any]:
    """A concrete array's values as NumPy (for error messages only)."""
    if type(x).__module__.partition(".")[0] == "torch":
        return np.asarray(x.detach().cpu().numpy())
    try:
        return np.asarray(x)
    except (TypeError, ValueError, RuntimeError):
        return np.from_dlpack(x)


def check_centroid_arrays(xp: ModuleType, mass: Any, com: Any) -> None:
    """A centroid's array fields: ``mass`` shape () and ``com`` (3,) always; when concrete,
    finite, ``0 <= mass <= MAX_MASS`` and ``|com| <= MAX_LENGTH``."""
    if tuple(mass.shape) != ():
        raise InputError(f"centroid mass must be a scalar (shape ()), got shape {mass.shape}")
    if tuple(com.shape) != (3,):
        raise InputError(f"centroid com must have shape (3,), got shape {tuple(com.shape)}")
    for value, what in ((mass, "centroid mass"), (com, "centroid com")):
        if xp.isdtype(value.dtype, "complex floating"):
            raise InputError(f"{what} is complex ({value.dtype}); it must hold real numbers")
    if is_traced(mass) or is_traced(com):
        return
    m = float(to_numpy(mass))
    if not math.isfinite(m):
        raise InputError(f"centroid mass must be finite, got {m!r}")
    if m < 0:
        raise InputError(f"centroid mass must be >= 0, got {m!r}")
    if m > MAX_MASS:
        raise InputError(f"centroid mass {m!r} kg is beyond {MAX_MASS:g} kg")
    c = to_numpy(com).astype(float)
    if not np.all(np.isfinite(c)):
        raise InputError(f"centroid com must be finite, got {c.tolist()}")
    if np.max(np.abs(c)) > MAX_LENGTH:
        raise InputError(f"centroid com {c.tolist()} is beyond {MAX_LENGTH:g} m")
