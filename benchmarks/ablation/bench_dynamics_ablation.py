"""Ablation: the dynamics' rotations as the 3x3 matrix of r (the library's) or as the
sandwich products r x r^* and r^* x r themselves.

    python benchmarks/ablation/bench_dynamics_ablation.py           # about ten seconds
    python benchmarks/ablation/bench_dynamics_ablation.py --quick

``csrc/dynamics.c`` is compiled twice, with its batch driver and the passes, into two
shared libraries (setup.py's flags, ``-DDQG_DYN_SANDWICH`` for the second), which are
called alike through ctypes on the same NumPy arrays: ``dqg_dynamics_rows`` on one thread
for a batch of ``16384 // n`` configurations (at least one), recursive Newton-Euler (kind
0) and the mass matrix (kind 1). Both must agree with ``inverse_dynamics`` and
``mass_matrix`` to 1e-12 first. The rounds alternate which library goes first; each time
is the best of the rounds' samples, and "paired" the median of the rounds' ratios.
"""

from __future__ import annotations

import argparse
import ctypes
import gc
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import dqgravity as dqg
from dqgravity.fast import dynamics as dyn

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from build import CSRC, compiler

from make_chain_urdf import chain_model
from peers import random_configs
from robot_data import robots_dir

FLAGS = ("-O3", "-std=c99", "-ffp-contract=off", "-fPIC", "-shared")
SOURCES = ("dynamics.c", "batch.c", "passes.c")
VARIANTS = (("matrix of r", ()), ("sandwich r x r*", ("-DDQG_DYN_SANDWICH",)))


def build(tmpdir: Path, name: str, defines: tuple[str, ...]) -> ctypes.CDLL:
    target = tmpdir / f"dyn_{len(defines)}.so"
    command = [*compiler(), *FLAGS, *defines, f"-I{CSRC}"]
    command += [str(CSRC / s) for s in SOURCES] + ["-o", str(target), "-lm", "-lpthread"]
    subprocess.run(command, check=True, capture_output=True, text=True)
    lib = ctypes.CDLL(str(target))
    f = lib.dqg_dynamics_rows
    p = ctypes.c_void_p
    f.argtypes = [ctypes.c_int, p, ctypes.c_ssize_t, p, ctypes.c_ssize_t, p, p, p, p, p]
    f.argtypes += [ctypes.c_ssize_t, ctypes.c_int]
    f.restype = ctypes.c_ssize_t
    return lib


def _call(
    lib: ctypes.CDLL,
    kind: int,
    plan: np.ndarray,
    links: np.ndarray,
    g0: np.ndarray,
    q: np.ndarray,
    qd: np.ndarray,
    qdd: np.ndarray,
    out: np.ndarray,
) -> int:
    n = q.shape[1]
    return int(
        lib.dqg_dynamics_rows(
            kind,
            plan.ctypes.data,
            n,
            links.ctypes.data,
            len(links),
            g0.ctypes.data,
            q.ctypes.data,
            qd.ctypes.data,
            qdd.ctypes.data,
            out.ctypes.data,
            len(q),
            1,
        )
    )


def bench(label: str, robot: dqg.Model, libs: list[ctypes.CDLL], rounds: int) -> list[str]:
    n = robot.n
    rows = max(1, 16384 // n)
    q = random_configs(robot, rows, 1)
    rng = np.random.default_rng(2)
    qd, qdd = rng.normal(size=q.shape), rng.normal(size=q.shape)
    plan, links = dyn.make_dynamics_plan(robot)
    g0 = np.ascontiguousarray(plan[n, :3])
    cells = [label, f"{n:,}"]
    for kind, shape, oracle in (
        (0, (rows, n), dyn.inverse_dynamics(robot, q, qd, qdd)),
        (1, (rows, n, n), dyn.mass_matrix(robot, q)),
    ):
        outs = [np.empty(shape) for _ in libs]
        for lib, out in zip(libs, outs, strict=True):
            assert _call(lib, kind, plan, links, g0, q, qd, qdd, out) == 0
            scale = max(1.0, float(np.max(np.abs(oracle))))
            assert float(np.max(np.abs(out - oracle))) <= 1e-12 * scale, label
        samples: list[list[float]] = [[] for _ in libs]
        gc.disable()
        for r in range(rounds):
            order = range(len(libs)) if r % 2 == 0 else reversed(range(len(libs)))
            for k in order:
                t0 = time.perf_counter()
                _call(libs[k], kind, plan, links, g0, q, qd, qdd, outs[k])
                samples[k].append((time.perf_counter() - t0) / rows)
        gc.enable()
        best = [min(s) for s in samples]
        paired = statistics.median(b / a for a, b in zip(samples[0], samples[1], strict=True))
        cells += [f"{best[0] * 1e9:.0f} ns", f"{best[1] * 1e9:.0f} ns", f"{paired:.3g}"]
    return cells


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args(argv)
    rounds = 8 if args.quick else 60
    robots = [("UR5 (paper)", dqg.load("ur5"))]
    base = robots_dir()
    if base is not None:
        robots += [
            ("Panda", dqg.load(base / "panda_description/urdf/panda.urdf")),
            ("Talos", dqg.load(base / "talos_data/robots/talos_full_v2.urdf")),
        ]
    robots.append(("chain", chain_model(100)))
    with tempfile.TemporaryDirectory() as tmp:
        libs = [build(Path(tmp), name, defines) for name, defines in VARIANTS]
        rows = [bench(label, robot, libs, rounds) for label, robot in robots]
    header = [
        "robot",
        "n",
        "RNEA matrix",
        "RNEA sandwich",
        "paired",
        "CRBA matrix",
        "CRBA sandwich",
        "paired",
    ]
    widths = [max(len(r[k]) for r in [header, *rows]) for k in range(len(header))]
    for r in [header, *rows]:
        print("| " + " | ".join(c.rjust(w) for c, w in zip(r, widths, strict=True)) + " |")
    print(
        "time per configuration, one thread; paired: sandwich / matrix (above 1: the "
        "matrix is faster)"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
