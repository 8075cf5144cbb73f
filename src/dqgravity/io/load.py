"""``load``: one entry point for built-in names and robot files."""

from __future__ import annotations

import os
import re

from .._errors import InputError, UnknownModelError, check_robot_file
from ..model.builtin import BUILTIN_MODELS
from ..model.model import Model

__all__ = ["load", "root_element"]

_ROOT = re.compile(rb"<([A-Za-z_][\w.-]*)")


def root_element(path: str) -> str | None:
    """The name of the first element of an XML file (from its first 64 KiB), if any."""
    try:
        with open(path, "rb") as f:
            head = f.read(1 << 16)
    except OSError:
        return None
    head = re.sub(rb"<\?.*?\?>|<!--.*?-->|<!DOCTYPE[^>]*>", b"", head, flags=re.DOTALL)
    m = _ROOT.search(head)
    return m.group(1).decode("ascii", "replace") if m else None


def load(name_or_path: str | os.PathLike[str], *, robot_root: str | None = None) -> Model:
    """Load a robot model.

    ``name_or_path`` is a built-in model name (``"ur5"``, the paper's example, in any
    case) or the path of a robot file: ``.urdf`` is URDF (see :func:`dqgravity.load_urdf`);
    ``.xml`` or ``.mjcf`` is MuJoCo MJCF (extra ``dqgravity[mjcf]``, see
    :mod:`dqgravity.io.mjcf`), except an ``.xml`` file whose root element is ``<robot>``:
    a URDF saved as ``.xml``, read as URDF. ``robot_root`` (MJCF only) names the body
    (or ``"world"``) of the robot in a scene holding several articulated trees.
    Raises :class:`UnknownModelError` listing the built-in names when it is neither, and
    :class:`~dqgravity.RobotFileNotFoundError` (a ``ParseError`` and a
    ``FileNotFoundError``) for a robot file that does not exist or is a directory.
    """
    key = os.fspath(name_or_path)
    builtin = BUILTIN_MODELS.get(key) or (
        None if os.path.exists(key) else BUILTIN_MODELS.get(key.lower())
    )
    if builtin is not None:
        return builtin()
    if key.lower().endswith(".xml") and root_element(key) == "robot":
        from .urdf.reader import load_urdf  # a URDF saved as .xml

        return load_urdf(key)
    if key.lower().endswith((".xml", ".mjcf")):
        from .mjcf import load_mjcf  # mujoco is imported only when needed

        return load_mjcf(key, robot_root=robot_root)
    if robot_root is not None:
        raise InputError(
            f"robot_root={robot_root!r}: only an MJCF scene can hold several trees to choose from"
        )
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
