"""Files the library writes appear complete or not at all.

Every file dqgravity writes (a corrected URDF or its JSON, a motors file, generated C and
its header, a plot) goes through :func:`write_files`: the content goes to a new temporary
file in the destination's folder, is flushed to the disk (``fsync``) and is then renamed
over the destination (``os.replace``, one step within a file system). On any failure the
temporary file is removed, the destination is as it was (an input rewritten in place
included), and :class:`~dqgravity.WriteError` names the file and the reason.

The rules, checked before anything is written:

* an existing destination must be a regular file that may be written (a symbolic link is
  followed: the file it points to is replaced). A directory, a device (``/dev/full``,
  ``/dev/null``, a terminal), a pipe and anything under ``/dev`` or ``/proc``
  (``/dev/stdout`` stands for whatever standard output is) are refused: the library
  writes regular files only;
* the destination's folder must exist (it is not created);
* the file replaced keeps its permission bits; a new file gets those ``open`` would give
  (``0o666`` less the umask).
"""

from __future__ import annotations

import contextlib
import errno
import os
import stat
from collections.abc import Callable, Sequence
from typing import BinaryIO, Union

from ._errors import WriteError

__all__ = ["Content", "write_file", "write_files"]

#: What a file holds: its bytes, or a function writing them to a binary file.
Content = Union[bytes, Callable[[BinaryIO], object]]  # noqa: UP007 - a run-time alias

_FLAGS = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_BINARY", 0)


def _reason(exc: OSError) -> str:
    return exc.strerror or type(exc).__name__


def _special(path: str) -> bool:
    """``path`` is in the device or process folders, whose names (``/dev/stdout``,
    ``/proc/self/fd/1``) stand for open files, never for a file to replace."""
    return os.name == "posix" and path.startswith(("/dev/", "/proc/"))


def _target(name: str) -> tuple[str, int | None]:
    """The real path that ``name`` designates, and the permission bits of the regular file
    there (None when there is none yet); :class:`WriteError` when it cannot be written."""
    real = os.path.realpath(name)
    if any(_special(p) for p in (os.path.abspath(name), real)):
        raise WriteError(
            name, "it is a device or a process's file (/dev, /proc); give the path of a file"
        )
    try:
        info: os.stat_result | None = os.stat(real)
    except FileNotFoundError:
        info = None
    except OSError as exc:
        raise WriteError(name, _reason(exc)) from None
    if info is not None:
        if stat.S_ISDIR(info.st_mode):
            raise WriteError(name, "it is a directory; give the path of a file in it")
        if not stat.S_ISREG(info.st_mode):
            raise WriteError(
                name, "it is not a regular file (a device or a pipe); give the path of a file"
            )
        if not os.access(real, os.W_OK):
            raise WriteError(name, "permission denied (the file is read-only)")
    if not os.path.isdir(os.path.dirname(real)):
        raise WriteError(name, "its folder does not exist")
    return real, None if info is None else stat.S_IMODE(info.st_mode)


def _stage(name: str, real: str, mode: int | None, content: Content) -> str:
    """``content`` written to a new temporary file beside ``real``; its path."""
    folder, base = os.path.split(real)
    while True:
        temp = os.path.join(folder, f".{base[:200]}.{os.urandom(6).hex()}.tmp")
        try:
            fd = os.open(temp, _FLAGS, 0o666)
            break
        except FileExistsError:  # pragma: no cover - 48 random bits
            continue
        except OSError as exc:
            raise WriteError(name, _reason(exc)) from None
    try:
        with os.fdopen(fd, "wb") as f:
            if isinstance(content, bytes):
                f.write(content)
            else:
                content(f)
            f.flush()
            try:
                os.fsync(f.fileno())
            except OSError as exc:  # a file system without fsync has nothing to flush
                if exc.errno not in (errno.EINVAL, errno.ENOTSUP):
                    raise
        if mode is not None:
            os.chmod(temp, mode)
    except BaseException as exc:
        with contextlib.suppress(OSError):
            os.unlink(temp)
        if isinstance(exc, OSError):
            raise WriteError(name, _reason(exc)) from None
        raise
    return temp


def _sync_folder(folder: str) -> None:
    """Make a rename in ``folder`` durable where the system allows it (POSIX)."""
    with contextlib.suppress(OSError, AttributeError):
        fd = os.open(folder, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


def write_files(items: Sequence[tuple[str | os.PathLike[str], Content]]) -> None:
    """Write every ``(path, content)`` of ``items`` complete or not at all (see the module).

    All the contents are written to temporary files first; the destinations are replaced
    only once every one is complete, so a failure while writing leaves them all as they
    were. ``content`` is bytes or a function writing to the binary file it is given.

    Raises
    ------
    WriteError
        Naming the file and the reason: a full disk, a file-size limit, a missing folder,
        no permission, a directory or a device in the file's place.
    """
    staged: list[tuple[str, str, str]] = []  # (name, real path, temporary path)
    done = 0
    try:
        for path, content in items:
            name = os.fspath(path)
            real, mode = _target(name)
            staged.append((name, real, _stage(name, real, mode, content)))
        for name, real, temp in staged:
            try:
                os.replace(temp, real)
            except OSError as exc:
                raise WriteError(name, _reason(exc)) from None
            done += 1
            _sync_folder(os.path.dirname(real))
    finally:
        for _, _, temp in staged[done:]:
            with contextlib.suppress(OSError):
                os.unlink(temp)


def write_file(path: str | os.PathLike[str], content: Content) -> None:
    """Write ``content`` (bytes, or a function writing to a binary file) to ``path``
    complete or not at all; :class:`~dqgravity.WriteError` naming the file on failure."""
    write_files([(path, content)])
