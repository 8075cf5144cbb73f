"""Build the ablation's shared library: ``matrix_passes.c`` with the library's ``passes.c``.

    lib = build(tmpdir)   # a ctypes.CDLL; bench_ablation.py is the user

The library exports, both serial and one configuration at a time (no lanes, no threads)::

    int64 dq_batch(const double *plan, long n, const double *g0, const double *q,
                   double *out, long rows)
    int64 matrix_batch(...)       same signature: 4x4 homogeneous transforms
    ptrdiff_t dqg_plan_check(const double *plan, ptrdiff_t n)

each returning the NaN/inf count of ``q`` (rows, n), or -1 if its scratch or its copy of the
plan (packed as the library packs it) could not be allocated. They trust the plan: check it
with ``dqg_plan_check`` first (:func:`check_plan`).
Compiled by the system C compiler (``$CC``, else ``cc``, ``gcc`` or ``clang`` on the
``PATH``) with setup.py's flags for GCC and Clang: ``-O3 -std=c99 -ffp-contract=off``,
plus ``-fPIC -shared``.
"""

from __future__ import annotations

import ctypes
import os
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np

__all__ = ["FLAGS", "SOURCES", "AblationBuildError", "build", "check_plan", "compiler"]

HERE = Path(__file__).resolve().parent
CSRC = HERE.parent.parent / "src" / "dqgravity" / "fast" / "csrc"
SOURCES = (HERE / "matrix_passes.c", CSRC / "passes.c")
FLAGS = ("-O3", "-std=c99", "-ffp-contract=off", "-fPIC", "-shared")


class AblationBuildError(RuntimeError):
    """No C compiler, or the ablation's sources did not compile."""


def compiler() -> list[str]:
    """The C compiler command: ``$CC`` (which may carry flags), else the first of ``cc``,
    ``gcc`` and ``clang`` on the ``PATH``."""
    env = os.environ.get("CC", "").strip()
    if env:
        command = shlex.split(env)
        if shutil.which(command[0]) is None:
            raise AblationBuildError(f"CC={env!r}, but {command[0]!r} is not on the PATH")
        return command
    for name in ("cc", "gcc", "clang"):
        path = shutil.which(name)
        if path is not None:
            return [path]
    raise AblationBuildError(
        "the ablation needs a C compiler and found none: install gcc or clang, or set CC"
        + (" (MSVC is not supported)" if sys.platform == "win32" else "")
    )


def build(tmpdir: str | os.PathLike[str]) -> ctypes.CDLL:
    """Compile the ablation's shared library into ``tmpdir`` and load it."""
    missing = [str(p) for p in SOURCES if not p.is_file()]
    if missing:
        raise AblationBuildError(f"missing sources: {', '.join(missing)}")
    target = Path(tmpdir) / "dqgravity_ablation.so"
    command = [
        *compiler(),
        *FLAGS,
        f"-I{CSRC}",
        *(str(p) for p in SOURCES),
        "-o",
        str(target),
        "-lm",
    ]
    done = subprocess.run(command, capture_output=True, text=True, check=False)
    if done.returncode != 0:
        raise AblationBuildError(
            f"compiling the ablation failed ({shlex.join(command)}):\n{done.stdout}{done.stderr}"
        )
    lib = ctypes.CDLL(str(target))
    pointer = ctypes.c_void_p
    for name in ("dq_batch", "matrix_batch"):
        fn = getattr(lib, name)
        fn.argtypes = [pointer, ctypes.c_long, pointer, pointer, pointer, ctypes.c_long]
        fn.restype = ctypes.c_int64
    lib.dqg_plan_check.argtypes = [pointer, ctypes.c_ssize_t]
    lib.dqg_plan_check.restype = ctypes.c_ssize_t
    return lib


def check_plan(lib: ctypes.CDLL, plan: np.ndarray) -> int:
    """The joint count of a plan (n + 1, 24), after checking its layout, parents and types."""
    if plan.dtype != np.float64 or not plan.flags.c_contiguous or plan.ndim != 2:
        raise ValueError("the plan must be a C-contiguous float64 array (n + 1, 24)")
    if plan.shape[0] < 1 or plan.shape[1] != 24:
        raise ValueError(f"the plan must have shape (n + 1, 24), not {plan.shape}")
    n = int(plan.shape[0]) - 1
    bad = int(lib.dqg_plan_check(plan.ctypes.data, n))
    if bad >= 0:
        raise ValueError(f"plan row {bad}: bad parent or joint type")
    return n
