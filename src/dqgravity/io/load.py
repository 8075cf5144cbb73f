"""``load``: one entry point for built-in names and robot files."""

from __future__ import annotations

import os

from .._errors import UnknownModelError, check_robot_file
from ..model.builtin import BUILTIN_MODELS
from ..model.model import Model

__all__ = ["load"]


def load(name_or_path: str | os.PathLike[str]) -> Model:
    """Load a robot model.

    ``name_or_path`` is a built-in model name (``"ur5"``, the paper's example) or the
    path of a robot file: ``.urdf`` is URDF (see :func:`dqgravity.load_urdf`); ``.xml``
    or ``.mjcf`` is MuJoCo MJCF (extra ``dqgravity[mjcf]``, see :mod:`dqgravity.io.mjcf`).
    Raises :class:`UnknownModelError` listing the built-in names when it is neither, and
    :class:`~dqgravity.RobotFileNotFoundError` (a ``ParseError`` and a
    ``FileNotFoundError``) for a robot file that does not exist or is a directory.
    """
    key = os.fspath(name_or_path)
    if key in BUILTIN_MODELS:
        return BUILTIN_MODELS[key]()
    if key.lower().endswith((".xml", ".mjcf")):
        from .mjcf import load_mjcf  # mujoco is imported only when needed

        return load_mjcf(key)
    if key.lower().endswith(".urdf"):
        from .urdf.reader import load_urdf

        return load_urdf(key)
    suffix = os.path.splitext(key)[1]
    if os.path.isdir(key):
        check_robot_file(key)
    if suffix and os.path.isfile(key):
        raise UnknownModelError(
            f"{key}: unknown robot file type {suffix!r}; dqgravity reads .urdf (URDF), "
            ".xml or .mjcf (MuJoCo MJCF), or a built-in name "
            f"({', '.join(sorted(BUILTIN_MODELS))})"
        )
    raise UnknownModelError(
        f"unknown model {key!r}: not a built-in model ({', '.join(sorted(BUILTIN_MODELS))}) "
        "and not a robot file"
    )
