"""The compiled C core ``dqgravity.fast._core``: whether it was built, and its threads.

``pip install`` builds the core with the system's C compiler (C99; see ``setup.py``). When
no compiler was found the package installs without it and every call runs the same passes
in plain Python instead (:mod:`dqgravity.fast.fallback`, about 15 us for one configuration
of a 6-joint arm where the core takes under 1 us); the first such call warns once with
:class:`FastPathWarning`, saying how to get the core. :func:`fast_path_available` (and
``dqgravity info``) tell which path runs.

Environment variables, read once at import:

``DQGRAVITY_NO_EXTENSION=1``
    Run without the core (the plain-Python fallback) even where it is built (to compare,
    or to test).
``DQGRAVITY_NUM_THREADS=k``
    Threads for large batches (default: the CPUs this process may run on).
"""

from __future__ import annotations

import functools
import os
import warnings
from types import ModuleType

__all__ = [
    "THREADS",
    "FastPathWarning",
    "core",
    "describe",
    "fast_path_available",
    "warn_missing",
]


class FastPathWarning(RuntimeWarning):
    """The compiled core is missing: dqgravity runs its passes in plain Python."""


def _load() -> tuple[ModuleType | None, str]:
    if os.environ.get("DQGRAVITY_NO_EXTENSION", "") not in ("", "0"):
        return None, "DQGRAVITY_NO_EXTENSION is set"
    try:
        from . import _core
    except ImportError as exc:
        return None, f"the extension did not load ({exc})"
    return _core, ""


def _threads() -> int:
    text = os.environ.get("DQGRAVITY_NUM_THREADS", "")
    if text.isascii() and text.isdigit() and int(text) >= 1:
        return min(int(text), 256)
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not on Linux
        return max(1, os.cpu_count() or 1)


#: The extension module, or None when it is missing or disabled.
core, _WHY = _load()

#: Threads a large batch is split over.
THREADS = _threads()


def fast_path_available() -> bool:
    """True when the compiled C core runs the gravity calls; False on the Python fallback."""
    return core is not None


def describe() -> dict[str, object]:
    """Which path runs, for ``dqgravity info``: ``available``, ``path``, ``simd`` (the
    instruction set the batch loop was dispatched to), ``threads`` and, when missing,
    ``why``."""
    if core is None:
        return {"available": False, "path": "plain-Python fallback", "why": _WHY, "threads": 1}
    return {
        "available": True,
        "path": "compiled C core",
        "simd": core.simd_target(),
        "threads": THREADS,
    }


@functools.cache
def warn_missing() -> None:
    """Warn, once per process, that the calls run on the plain-Python fallback."""
    warnings.warn(
        f"dqgravity is running without its compiled core: {_WHY}. Results are the same, "
        "but the calls run in plain Python: about 15 us for one configuration of a 6-joint "
        "arm, where the core takes under 1 us. To build the core, install a C compiler (gcc or "
        "clang, or MSVC on Windows) and the Python headers, then reinstall: pip install "
        "--force-reinstall --no-deps --no-binary dqgravity dqgravity (or pip install . in a "
        "checkout); or install a wheel built where a compiler is (pip wheel ., or "
        "cibuildwheel; see the README)",
        FastPathWarning,
        stacklevel=3,
    )
