"""One adapter per array library: :func:`backend_for` picks it, :func:`register` adds one.

The level passes are written once against :class:`~.base.Backend` (the generic array API
adapter); a library that needs something else (a compiled loop, a device rule, memory
layout) gets a subclass in its own module here, and one line in :data:`_FACTORIES`
(or a :func:`register` call from outside the package). Adapters are made once per
namespace and kept.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from types import ModuleType

from .base import Backend

__all__ = ["Backend", "backend_for", "library_of", "register"]

Factory = Callable[[ModuleType], Backend]


def _jax(xp: ModuleType) -> Backend:
    from .jax import JaxBackend

    return JaxBackend(xp)


def _torch(xp: ModuleType) -> Backend:
    from .torch import TorchBackend

    return TorchBackend(xp)


#: Library name -> the factory of its adapter; any other library gets :class:`Backend`.
_FACTORIES: dict[str, Factory] = {"jax": _jax, "torch": _torch}
_MADE: dict[str, Backend] = {}
_LOCK = threading.Lock()


def library_of(xp: ModuleType) -> str:
    """The library of a namespace: ``jax`` for ``jax.numpy``, ``torch`` for
    ``array_api_compat.torch``, ``array_api_strict`` for itself."""
    parts = xp.__name__.split(".")
    if parts[0] == "array_api_compat" and len(parts) > 1:
        return parts[1]
    return parts[0]


def backend_for(xp: ModuleType) -> Backend:
    """The adapter of namespace ``xp`` (made on first use, then kept)."""
    found = _MADE.get(xp.__name__)
    if found is not None and found.xp is xp:
        return found
    with _LOCK:
        factory = _FACTORIES.get(library_of(xp), Backend)
        found = _MADE[xp.__name__] = factory(xp)
    return found


def register(library: str, factory: Factory | None) -> Factory | None:
    """Use ``factory`` to make the adapter of ``library`` (as :func:`library_of` names it;
    None: the generic adapter); returns the factory it replaces, if any."""
    with _LOCK:
        previous = _FACTORIES.pop(library, None)
        if factory is not None:
            _FACTORIES[library] = factory
        for name in [k for k, b in _MADE.items() if library_of(b.xp) == library]:
            del _MADE[name]
    return previous
