"""Exceptions raised by dqgravity.

Every error the library raises on bad input is a :class:`DQGravityError`, which is a
:class:`ValueError`, so ``except ValueError`` keeps working for callers who do not care
about the distinction.
"""

from __future__ import annotations

import os
import sys

__all__ = [
    "DQGravityError",
    "InputError",
    "ModelError",
    "ParseError",
    "RobotFileNotFoundError",
    "UnknownModelError",
    "WriteError",
    "quoted",
    "user_stacklevel",
]


class DQGravityError(ValueError):
    """Base class of every error dqgravity raises on bad input."""


class InputError(DQGravityError):
    """A call argument (q, gravity, base orientation, payload, ...) is invalid."""


class ModelError(DQGravityError):
    """A robot description is invalid: bad tree, bad joint, bad mass, ..."""


class UnknownModelError(ModelError):
    """A model name is neither a built-in model nor an existing file."""


class ParseError(ModelError):
    """A robot file cannot be read; the message names the file, element and line."""

    def __init__(
        self,
        message: str,
        *,
        path: str | None = None,
        element: str | None = None,
        line: int | None = None,
    ) -> None:
        self.path = path
        self.element = element
        self.line = line
        where = []
        if path is not None:
            where.append(str(path) if line is None else f"{path}:{line}")
        if element is not None:
            where.append(element)
        prefix = ": ".join(where)
        super().__init__(f"{prefix}: {message}" if prefix else message)


class RobotFileNotFoundError(ParseError, FileNotFoundError):
    """A robot file does not exist (or is a directory, or cannot be opened).

    Both a :class:`ParseError` (so a :class:`DQGravityError` and a ``ValueError``) and a
    ``FileNotFoundError``, so that either ``except`` catches it.
    """

    def __init__(self, message: str, *, path: str) -> None:
        super().__init__(message, path=path)
        self.filename = path

    def __str__(self) -> str:  # the message, not OSError's "[Errno ...]" form
        return BaseException.__str__(self)


class WriteError(DQGravityError, OSError):
    """A file cannot be written (a full disk, a missing folder, a directory or a device in
    its place, no permission). The message names the file and the reason; the file itself
    is left as it was. Both a :class:`DQGravityError` (so a ``ValueError``) and an
    ``OSError``, so that either ``except`` catches it."""

    def __init__(self, path: str, reason: str) -> None:
        super().__init__(f"{path}: cannot write it: {reason}; nothing was written")
        self.filename = path
        self.reason = reason

    def __str__(self) -> str:  # the message, not OSError's "[Errno ...]" form
        return BaseException.__str__(self)


def check_robot_file(path: str) -> None:
    """Raise :class:`RobotFileNotFoundError` unless ``path`` is a file that can be opened."""
    import os

    if os.path.isdir(path):
        raise RobotFileNotFoundError("is a directory, not a robot file", path=path)
    if not os.path.exists(path):
        raise RobotFileNotFoundError("no such file", path=path)
    if not os.access(path, os.R_OK):
        raise RobotFileNotFoundError("cannot be read (permission denied)", path=path)


def check_data_file(path: str, limit: int, what: str) -> int:
    """The size [bytes] of the regular file ``path``, after checks that cost no memory.

    Raises :class:`ParseError` naming the file when it cannot be read, is not a regular
    file (a device, a pipe or a directory) or has more than ``limit`` bytes (``what`` names
    the kind of file in the message, e.g. ``"a sample file"``).
    """
    import os
    import stat

    try:
        info = os.stat(path)
    except OSError as exc:
        raise ParseError(f"cannot read it: {exc.strerror}", path=path) from None
    if not stat.S_ISREG(info.st_mode):
        raise ParseError("not a regular file (a device, a pipe or a directory)", path=path)
    if info.st_size > limit:
        raise ParseError(
            f"{info.st_size:,} bytes, more than the {limit:,} {what} may have", path=path
        )
    return int(info.st_size)


def quoted(value: object, limit: int = 80) -> str:
    """``repr(value)``, cut to about ``limit`` characters for an error message."""
    text = repr(value)
    return text if len(text) <= limit else f"{text[: limit - 5]}...{text[-2:]}"


_PACKAGE_DIR = os.path.dirname(os.path.abspath(__file__)) + os.sep


def user_stacklevel() -> int:
    """The ``stacklevel`` for :func:`warnings.warn`, called by the function that warns, that
    names the first frame outside this package: the user's line, however many of the
    package's calls (front door, router, checks) stand between."""
    frame = sys._getframe(1)
    level = 1
    while frame.f_back is not None and frame.f_code.co_filename.startswith(_PACKAGE_DIR):
        frame = frame.f_back
        level += 1
    return level
