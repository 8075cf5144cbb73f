"""``dqgravity torques MODEL --q ...``: gravity efforts at one configuration."""

from __future__ import annotations

import argparse
import json

import numpy as np

from ..fast import compiled as _compiled
from ..model.joint_types import effort_units
from ._common import (
    add_json_option,
    add_pose_options,
    load_model,
    model_command,
    number,
    one_line,
    pose_kwargs,
    without_noise,
)

__all__ = ["register"]


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = model_command(
        sub,
        "torques",
        """gravity compensation torques and forces at one configuration

        Print, per joint, the accumulated centroid A_i = m + eps m c in the joint frame,
        gravity g_i in that frame, and the torque [N m] or force [N] that holds the robot
        still against gravity.""",
    )
    p.add_argument(
        "--q", nargs="+", type=number, required=True, metavar="Q", help="joint positions [rad, m]"
    )
    add_pose_options(p)
    add_json_option(p)
    p.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    robot = load_model(args.model, args.root)
    kwargs = pose_kwargs(args)
    q = np.asarray(args.q, dtype=float)
    # "+ 0.0" turns the -0.0 of a vanishing torque into 0.0 for printing
    tau, a, g = _compiled.passes(robot, q, **kwargs)
    tau, a, g = without_noise(tau), a + 0.0, without_noise(g)
    units = effort_units(robot.joint_type)
    if args.json:
        doc = {
            "model": robot.name,
            "joint_names": list(robot.joint_names),
            "torques": tau.tolist(),
            "units": units,
            "centroids": a.tolist(),
            "gravity": g.tolist(),
        }
        print(json.dumps(doc))
        return 0
    rows = [("joint", "A_i [kg + eps kg m]", "g_i [m/s^2]", "effort")]
    for i, name in enumerate(robot.joint_names):
        ai, gi = a[i], g[i]
        rows.append(
            (
                one_line(name),
                f"{ai[0]:.4g} + eps({ai[1]:.3f}, {ai[2]:.3f}, {ai[3]:.3f})",
                f"({gi[0]:.2f}, {gi[1]:.2f}, {gi[2]:.2f})",
                f"{tau[i]:.6g} {units[i]}",
            )
        )
    widths = [max(len(r[k]) for r in rows) for k in range(4)]
    for r in rows:
        print("  ".join(cell.ljust(w) for cell, w in zip(r, widths, strict=True)).rstrip())
    return 0
