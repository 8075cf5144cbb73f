"""The loaders' name of version 0.1, kept so that code importing it keeps working.

The loaders live in :mod:`dqgravity.io` (URDF, MJCF, Denavit-Hartenberg tables, ``load``);
every name taken from here warns once with a :class:`DeprecationWarning` that says where it
lives now. This module will be removed in version 1.0.
"""

from __future__ import annotations

import importlib
import warnings
from typing import Any

__all__ = ["URDF_JOINT_TYPES", "from_dh", "from_mujoco", "load_mjcf", "load_urdf"]

#: Where each name lives now.
_MOVED = {
    "URDF_JOINT_TYPES": "dqgravity.io.urdf.reader",
    "from_dh": "dqgravity.io.dh",
    "from_mujoco": "dqgravity.io.mjcf",
    "load_mjcf": "dqgravity.io.mjcf",
    "load_urdf": "dqgravity.io.urdf.reader",
}


def __getattr__(name: str) -> Any:
    module = _MOVED.get(name)
    if module is None:
        raise AttributeError(f"module 'dqgravity.loaders' has no attribute {name!r}")
    warnings.warn(
        f"dqgravity.loaders.{name} is {module}.{name} since 0.2; dqgravity.loaders goes in 1.0",
        DeprecationWarning,
        stacklevel=2,
    )
    return getattr(importlib.import_module(module), name)
