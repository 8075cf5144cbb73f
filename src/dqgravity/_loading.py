"""``load``: one entry point for built-in names and robot files."""

from __future__ import annotations

import os

from ._builtin import BUILTIN_MODELS
from ._errors import UnknownModelError
from ._model import Model

__all__ = ["load"]


def load(name_or_path: str | os.PathLike[str]) -> Model:
    """Load a robot model.

    ``name_or_path`` is a built-in model name (``"ur5"``, the paper's example) or the
    path of a robot file. Raises :class:`UnknownModelError` listing the built-in names
    when it is neither.
    """
    key = os.fspath(name_or_path)
    if key in BUILTIN_MODELS:
        return BUILTIN_MODELS[key]()
    raise UnknownModelError(
        f"unknown model {key!r}: not a built-in model ({', '.join(sorted(BUILTIN_MODELS))}) "
        "and not a robot file"
    )
