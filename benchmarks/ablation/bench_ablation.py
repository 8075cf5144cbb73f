"""Ablation: the gravity passes in C with dual quaternions against 4x4 homogeneous matrices.

    python benchmarks/ablation/bench_ablation.py           # the full run (a few seconds)
    python benchmarks/ablation/bench_ablation.py --quick   # fewer and shorter samples

or, from another benchmark, ``run(quick) -> list[dict]`` (one dict per robot, the table's
columns; see :func:`run`).

``matrix_passes.c`` holds both kernels, compiled with the library's ``passes.c`` into one
shared library by :func:`build.build` (the system C compiler, setup.py's flags):
``dq_batch`` runs the library's own ``dqg_passes``, ``matrix_batch`` the same two passes
with a rotation matrix and a translation per joint, sharing the library's sin and cos and
its efforts step. Both read the same plan (:func:`dqgravity.fast.plan.make_plan`, packed
by the library's ``dqg_pack`` once per call), run serially and one configuration at a
time (no lanes, no threads) and are called through ctypes on the same NumPy arrays
without a copy, so that the two differ in their algebra only (``matrix_passes.c`` lists
what each does per joint).

Robots: the built-in UR5, Panda and Talos (``talos_full_v2.urdf``) from
example-robot-data (skipped with a note if it is not installed), and a chain of 1,000
revolute joints made with :class:`dqgravity.Builder`. Before timing, both kernels must
give the efforts of ``robot.gravity_torques`` to 1e-12 times the largest effort (at least
1) on 8 configurations, and count a NaN; a tree of every joint kind with a random gravity
is checked too, untimed.

Timing: a batch of configurations uniform within the joint limits (``[-pi, pi]`` where a
joint has none), ``16384 // n`` of them at least one (q and efforts fit the L2 cache), one
ctypes call per batch (its overhead, under a microsecond, is below 1% of a call). 40
rounds (6 with ``--quick``), each one sample of about 4 ms of calls (2 ms) per kernel,
the kernels taking turns to go first, with the garbage collector off: each time is the
best sample, and "paired" the median over the rounds of one round's ratio, which a
machine shared with other work disturbs less than the best samples' ratio.
"""

from __future__ import annotations

import argparse
import ctypes
import gc
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

import dqgravity as dqg
from dqgravity.fast.plan import make_plan

# benchmarks/, for make_chain_urdf.py and peers.py (peers.py puts its own folder on
# sys.path in the same way)
sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from make_chain_urdf import chain_model
from peers import random_configs
from robot_data import robots_dir

try:
    from .build import build, check_plan  # imported as a module of a package
except ImportError:  # run as a script: this file's directory is on sys.path
    from build import build, check_plan  # type: ignore[no-redef,import-not-found]

__all__ = ["models", "run"]

Array = np.ndarray
Kernel = Callable[..., int]

GRAVITY = (0.0, 0.0, -9.81)
RTOL = 1e-12
CHECK_CONFIGS = 8
CHAIN_JOINTS = 1_000
CACHE_DOUBLES = 16_384  # q of a batch: 128 KiB, as much again for the efforts
KERNELS = ("dq", "matrix")


def every_kind_tree(seed: int = 1) -> dqg.Model:
    """A random tree of 30 links, link k hung from a random earlier one by the joint kinds
    (revolute, continuous, prismatic, helical, fixed) in turn, for the correctness check."""
    rng = np.random.default_rng(seed)
    b = dqg.Builder("every kind")
    for k in range(30):
        b.add_link(f"link{k}", mass=float(rng.uniform(0.1, 5.0)), com=rng.normal(size=3) * 0.2)
        if k > 0:
            kind = ("revolute", "continuous", "prismatic", "helical", "fixed")[k % 5]
            pose = {"xyz": rng.normal(size=3) * 0.3, "rpy": rng.uniform(-np.pi, np.pi, 3)}
            axis, pitch = rng.normal(size=3), float(rng.normal() * 0.05)
            b.add_joint(
                f"j{k}", f"link{rng.integers(k)}", f"link{k}", kind, **pose, axis=axis, pitch=pitch
            )
    return b.build()


def models() -> tuple[list[tuple[str, dqg.Model]], list[str]]:
    """The timed robots (label, model) and notes on any that are missing."""
    out: list[tuple[str, dqg.Model]] = [("UR5", dqg.load("ur5"))]
    notes = []
    rdir = robots_dir()
    if rdir is None:
        notes.append("Panda and Talos skipped: example-robot-data is not installed")
    else:
        out.append(("Panda", dqg.load(rdir / "panda_description/urdf/panda.urdf")))
        out.append(("Talos", dqg.load(rdir / "talos_data/robots/talos_full_v2.urdf")))
    out.append((f"chain {CHAIN_JOINTS:,}", chain_model(CHAIN_JOINTS)))
    return out, notes


def kernels(lib: ctypes.CDLL) -> dict[str, Kernel]:
    return {"dq": lib.dq_batch, "matrix": lib.matrix_batch}


def call(fn: Kernel, plan: Array, g0: Array, q: Array, out: Array) -> int:
    """fn on the arrays themselves (no copy): efforts of q (rows, n) into out."""
    for a in (plan, g0, q, out):
        assert a.dtype == np.float64 and a.flags.c_contiguous
    assert q.shape == out.shape and q.ndim == 2 and q.shape[1] == plan.shape[0] - 1
    assert out.flags.writeable
    bad = int(fn(plan.ctypes.data, q.shape[1], g0.ctypes.data, q.ctypes.data, out.ctypes.data,
                 q.shape[0]))  # fmt: skip
    if bad < 0:
        raise MemoryError("the ablation's scratch could not be allocated")
    return bad


def check(lib: ctypes.CDLL, label: str, model: dqg.Model, g: tuple[float, ...]) -> dict[str, float]:
    """Both kernels against ``model.gravity_torques`` (raises AssertionError beyond RTOL
    times the largest effort, at least 1): the largest difference of each, in N m (or N),
    and the largest effort ("scale")."""
    g0 = np.array(g)
    plan = make_plan(model, g0=g0)
    check_plan(lib, plan)
    q = random_configs(model, CHECK_CONFIGS, 5)
    expected = model.gravity_torques(q, gravity=g)
    scale = max(1.0, float(np.max(np.abs(expected))))
    diffs = {"scale": scale}
    for name, fn in kernels(lib).items():
        out = np.full(q.shape, np.nan)
        assert call(fn, plan, g0, q, out) == 0, (label, name)
        diff = float(np.max(np.abs(out - expected)))
        if not diff <= RTOL * scale:
            raise AssertionError(
                f"{label}: the {name} kernel differs from gravity_torques by {diff:.3g} "
                f"(allowed {RTOL * scale:.3g})"
            )
        diffs[name] = diff
        nan_q = q.copy()
        nan_q[CHECK_CONFIGS // 2, model.n // 2] = np.nan
        assert call(fn, plan, g0, nan_q, np.empty(q.shape)) == 1, (label, name, "NaN count")
    return diffs


def time_kernels(
    lib: ctypes.CDLL, model: dqg.Model, rounds: int, sample: float
) -> tuple[dict[str, float], float, int]:
    """Seconds per configuration of each kernel, the best of ``rounds`` samples of about
    ``sample`` seconds each (the kernels alternating, one sample each per round); the
    median over the rounds of the ratio matrix / dq of one round's two samples; and the
    batch size."""
    g0 = np.array(GRAVITY)
    plan = make_plan(model, g0=g0)
    check_plan(lib, plan)
    rows = max(1, CACHE_DOUBLES // model.n)
    q = random_configs(model, rows, 7)
    fns = kernels(lib)
    outs = {name: np.empty(q.shape) for name in fns}
    calls = {}
    for name, fn in fns.items():  # warm up, and size the samples
        call(fn, plan, g0, q, outs[name])
        t0 = time.perf_counter()
        call(fn, plan, g0, q, outs[name])
        calls[name] = max(1, int(sample / max(time.perf_counter() - t0, 1e-9)))
    times: dict[str, list[float]] = {name: [] for name in fns}
    was_enabled = gc.isenabled()
    gc.disable()
    try:
        for r in range(rounds):
            for name in list(fns) if r % 2 == 0 else list(reversed(fns)):
                fn, out, k = fns[name], outs[name], calls[name]
                args = (plan.ctypes.data, model.n, g0.ctypes.data, q.ctypes.data, out.ctypes.data)
                t0 = time.perf_counter()
                for _ in range(k):
                    fn(*args, rows)
                times[name].append((time.perf_counter() - t0) / (k * rows))
    finally:
        if was_enabled:
            gc.enable()
    assert np.array_equal(outs["dq"], model.gravity_torques(q)), "dq kernel after timing"
    paired = float(np.median(np.array(times["matrix"]) / np.array(times["dq"])))
    return {name: min(t) for name, t in times.items()}, paired, rows


def run(quick: bool = False) -> list[dict[str, Any]]:
    """Check both kernels on every robot, time them, print the table and return its rows:
    ``{"robot", "n", "configs", "dq_ns", "matrix_ns", "ratio", "paired_ratio",
    "dq_max_diff", "matrix_max_diff", "max_effort"}`` (ns per configuration, the best
    sample of each; ratio matrix / dq of those, paired_ratio the median of the rounds'
    ratios; differences from ``gravity_torques`` and the largest effort in N m or N)."""
    rounds, sample = (6, 0.002) if quick else (40, 0.004)
    robots, notes = models()
    rows: list[dict[str, Any]] = []
    with tempfile.TemporaryDirectory(prefix="dqgravity-ablation-") as tmp:
        lib = build(tmp)
        check(lib, "every-kind tree", every_kind_tree(), (1.5, -2.0, -9.0))
        for label, model in robots:
            diffs = check(lib, label, model, GRAVITY)
            best, paired, batch = time_kernels(lib, model, rounds, sample)
            rows.append(
                {
                    "robot": label,
                    "n": model.n,
                    "configs": batch,
                    "dq_ns": best["dq"] * 1e9,
                    "matrix_ns": best["matrix"] * 1e9,
                    "ratio": best["matrix"] / best["dq"],
                    "paired_ratio": paired,
                    "dq_max_diff": diffs["dq"],
                    "matrix_max_diff": diffs["matrix"],
                    "max_effort": diffs["scale"],
                }
            )
    print_table(rows, notes)
    return rows


def print_table(rows: list[dict[str, Any]], notes: list[str]) -> None:
    head = (
        "robot",
        "n",
        "configs / call",
        "dual quaternion [ns/config]",
        "4x4 matrix [ns/config]",
        "matrix / DQ",
        "paired",
        "max |diff| DQ",
        "max |diff| matrix",
    )
    cells = [head] + [
        (
            r["robot"],
            f"{r['n']:,}",
            f"{r['configs']:,}",
            f"{r['dq_ns']:,.1f}",
            f"{r['matrix_ns']:,.1f}",
            f"{r['ratio']:.2f}",
            f"{r['paired_ratio']:.2f}",
            f"{r['dq_max_diff']:.1e}",
            f"{r['matrix_max_diff']:.1e}",
        )
        for r in rows
    ]
    widths = [max(len(row[k]) for row in cells) for k in range(len(head))]

    def line(row: tuple[str, ...]) -> str:
        pairs = enumerate(zip(row, widths, strict=True))
        return "| " + " | ".join(c.ljust(w) if k == 0 else c.rjust(w) for k, (c, w) in pairs) + " |"

    print(line(cells[0]))
    print("|" + "|".join(("-" * (w + 1)) + (":" if k else "-") for k, w in enumerate(widths)) + "|")
    for row in cells[1:]:
        print(line(row))
    print(
        "\nSerial, one configuration at a time, the same plan and the same sin/cos polynomials. "
        "Times: the best sample of each kernel; matrix / DQ their ratio, paired the median "
        "ratio of the two kernels' samples round by round. max |diff|: from "
        "robot.gravity_torques over 8 configurations [N m or N], within 1e-12 times the "
        "largest effort (at least 1): "
        + ", ".join(f"{r['robot']} {r['max_effort']:.3g}" for r in rows)
        + "."
    )
    for note in notes:
        print(f"Note: {note}")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="fewer and shorter samples")
    args = parser.parse_args(argv)
    run(quick=args.quick)
    return 0


if __name__ == "__main__":
    sys.exit(main())
