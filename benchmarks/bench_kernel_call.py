"""The cost of a kernel call by its spellings, and of the joint-limit test.

    python benchmarks/bench_kernel_call.py          # best of 15 repeats
    DQGRAVITY_NUM_THREADS=1 python benchmarks/bench_kernel_call.py   # batches on one core

Rows, on the built-in UR5 (6 joints): ``kernel(q, tau)`` and ``kernel(q, out=tau)`` (the
keyword call must cost the same: Python subclasses of the core's Kernel carry the
vectorcall flag), ``kernel(q)``; ``robot.gravity_torques`` of one configuration and of a
1000-row batch; and the same 1000-row batch through ``robot.default_kernel`` (which tests
the joint limits in C) against ``robot.compile()`` (which does not), in one process.

A second table: a base orientation that changes at every call (a robot on a tilting mount,
an IMU's quaternion), as ``kernel.set(base_orientation=r)`` then ``kernel(q, tau)``, and
as ``robot.gravity_torques(q, base_orientation=r)``, against Pinocchio's
``model.gravity`` set to the gravity in the base frame then
``computeGeneralizedGravity`` (when Pinocchio is installed), in the same process.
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
    print()
    tilting_base()


def tilting_base() -> None:
    """The calls with a base orientation of their own on example-robot-data's UR5, against
    Pinocchio's on the same file when both are installed."""
    from robot_data import robots_dir

    found = robots_dir()
    path = found / "ur_description/urdf/ur5_robot.urdf" if found else None
    try:
        import pinocchio
    except ImportError:
        pinocchio = None
    if path is None or pinocchio is None:
        print("(the tilting-base table needs example-robot-data and Pinocchio)")
        return
    robot = dqg.load(path)
    pm = pinocchio.buildModelFromUrdf(str(path))
    r = np.array([np.cos(0.05), np.sin(0.05), 0.0, 0.0])
    q = np.array([0.1, 0.2, 0.3, 0.4, 0.5, 0.6])
    names: dict[str, object] = {
        "robot": robot,
        "kernel": robot.compile(),
        "q": q,
        "tau": np.empty(robot.n),
        "r": r,
        "pin": pinocchio,
        "pm": pm,
        "pd": pm.createData(),
        "g": np.array([0.0, 0.0, -9.81]),
    }
    peer = "pm.gravity.linear = pin.Quaternion(*r).toRotationMatrix().T @ g"
    exec(peer, names)
    expected = pinocchio.computeGeneralizedGravity(pm, names["pd"], q)
    assert np.allclose(robot.gravity_torques(q, base_orientation=r), expected, atol=1e-9)
    pin_ns = best_ns(f"{peer}; pin.computeGeneralizedGravity(pm, pd, q)", names, 20_000)
    rows = [
        ("kernel.set(base_orientation=r)", "kernel.set(base_orientation=r)"),
        (
            "kernel.set(base_orientation=r); kernel(q, tau)",
            "kernel.set(base_orientation=r); kernel(q, tau)",
        ),
        (
            "robot.gravity_torques(q, base_orientation=r)",
            "robot.gravity_torques(q, base_orientation=r)",
        ),
    ]
    head = "a new base orientation each call (UR5 URDF)"
    print(f"| {head:48s} | {'ns/call':>10s} | {'/ Pinocchio':>11s} |")
    print(f"|{'-' * 50}|{'-' * 12}|{'-' * 13}|")
    for label, stmt in rows:
        ns = best_ns(stmt, names, 20_000)
        print(f"| {label:48s} | {ns:10.1f} | {ns / pin_ns:10.2f}x |")
    peer_label = "Pinocchio: model.gravity, computeGeneralizedGravity"
    print(f"| {peer_label:48s} | {pin_ns:10.1f} | {'1.00x':>11s} |")


if __name__ == "__main__":
    main()
