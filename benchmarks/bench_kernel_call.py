"""The cost of a kernel call by its spellings, and of the joint-limit test.

    python benchmarks/bench_kernel_call.py          # best of 15 repeats
    DQGRAVITY_NUM_THREADS=1 python benchmarks/bench_kernel_call.py   # batches on one core

Rows, on the built-in UR5 (6 joints): ``kernel(q, tau)`` and ``kernel(q, out=tau)`` (the
keyword call must cost the same: Python subclasses of the core's Kernel carry the
vectorcall flag), ``kernel(q)``; ``robot.gravity_torques`` of one configuration and of a
1000-row batch; and the same 1000-row batch through ``robot.default_kernel`` (which tests
the joint limits in C) against ``robot.compile()`` (which does not), in one process.
"""

from __future__ import annotations

import timeit

import numpy as np

import dqgravity as dqg


def best_ns(stmt: str, names: dict[str, object], number: int, repeat: int = 15) -> float:
    """The best time of ``repeat`` loops of ``number`` runs of ``stmt``, per run [ns]."""
    return min(timeit.repeat(stmt, globals=names, number=number, repeat=repeat)) / number * 1e9


def main() -> None:
    robot = dqg.load("ur5")
    kernel = robot.compile()
    q = np.array([0.1, 0.2, 0.3, 0.4, 0.5, 0.6])
    tau = np.empty(6)
    batch = np.random.default_rng(0).uniform(-1.0, 1.0, (1000, 6))
    names: dict[str, object] = {
        "kernel": kernel,
        "checked": robot.default_kernel,
        "robot": robot,
        "q": q,
        "tau": tau,
        "Q": batch,
    }
    rows = [
        ("kernel(q, tau)", "kernel(q, tau)", 100_000),
        ("kernel(q, out=tau)", "kernel(q, out=tau)", 100_000),
        ("kernel(q)", "kernel(q)", 100_000),
        ("robot.gravity_torques(q)", "robot.gravity_torques(q)", 50_000),
        ("robot.gravity_torques(Q), 1000 rows", "robot.gravity_torques(Q)", 500),
        ("default_kernel(Q) (limits tested)", "checked(Q)", 500),
        ("compile()(Q) (not tested)", "kernel(Q)", 500),
    ]
    print(f"| {'call (UR5)':38s} | {'ns/call':>10s} |")
    print(f"|{'-' * 40}|{'-' * 12}|")
    for label, stmt, number in rows:
        print(f"| {label:38s} | {best_ns(stmt, names, number):10.1f} |")


if __name__ == "__main__":
    main()
