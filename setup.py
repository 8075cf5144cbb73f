"""Build of the compiled core ``dqgravity.fast._core``; the metadata is in pyproject.toml.

The extension is optional: without a working C compiler the package installs without it
(and runs on its NumPy path). Flags depend on the compiler, which is why this file exists:
GCC and Clang get ``-O3 -std=c99 -ffp-contract=off`` (no fused multiply-adds, so that the
results agree with the NumPy reference to the last bits), MSVC its own equivalents. No
``-ffast-math``, no ``-march=native``: the interleaved passes carry their own versions for
AVX2 and AVX-512 where the platform can pick one at load time.

The extension includes NumPy's C headers (it allocates arrays with the NumPy C API), so
NumPy is a build requirement (pyproject.toml's ``[build-system] requires``). Built
against NumPy 2, it also runs with NumPy 1.x: NumPy 2's headers target an older 1.x API
by default (1.23 for NumPy 2.4's), which the package's ``numpy>=1.24`` satisfies.
"""

from __future__ import annotations

from setuptools import Extension, setup
from setuptools.command.build_ext import build_ext

CSRC = "src/dqgravity/fast/csrc"

FLAGS = {
    "msvc": ["/O2", "/fp:precise"],
    "unix": ["-O3", "-std=c99", "-ffp-contract=off"],
}


class BuildExt(build_ext):
    """``build_ext`` with the flags of the compiler in use."""

    def build_extensions(self) -> None:
        # imported here, not at the top: only building the extension needs NumPy
        try:
            import numpy
        except ImportError:  # as without a compiler: the optional extension is left out
            self.warn("NumPy is not installed: dqgravity.fast._core is not built")
            return
        flags = FLAGS.get(self.compiler.compiler_type, FLAGS["unix"])
        for ext in self.extensions:
            ext.extra_compile_args = flags + list(ext.extra_compile_args or [])
            ext.include_dirs = [*ext.include_dirs, numpy.get_include()]
        super().build_extensions()


setup(
    ext_modules=[
        Extension(
            "dqgravity.fast._core",
            sources=[
                f"{CSRC}/{c}.c"
                for c in ("module", "dynmodule", "boundary", "batch", "passes", "dynamics")
            ],
            depends=[
                *(
                    f"{CSRC}/{h}.h"
                    for h in ("batch", "boundary", "dynamics", "passes", "sincos", "steps")
                ),
                "src/dqgravity/fast/joint_steps.h",
            ],
            optional=True,
        )
    ],
    cmdclass={"build_ext": BuildExt},
)
