"""Payload identification accuracy on the example-robot-data UR5: a Monte Carlo table.

    python benchmarks/bench_identification.py [--trials 300] [--poses 40] [--noise 0.02]

For each payload mass, ``--trials`` times: a centre of mass drawn uniformly in +-5 cm
around (0, 0, 8 cm) in the ``tool0`` frame, ``--poses`` poses drawn uniformly within the
joint limits (or from :func:`dqgravity.suggest_poses` with ``--suggested``), efforts from
the model plus Gaussian noise of ``--noise`` N m on every joint, and
:func:`dqgravity.identify_payload`. Prints the relative mass error and the distance of the
centre of mass from the truth (median, 95th percentile, max), the share of trials beyond
3 mm, and the spread of the mass error in units of the reported standard error (1 when the
reported uncertainty is right).
"""

from __future__ import annotations

import argparse
import platform
import sysconfig
from pathlib import Path

import numpy as np

import dqgravity as dqg

UR5_URDF = (
    Path(sysconfig.get_paths()["purelib"])
    / "cmeel.prefix/share/example-robot-data/robots/ur_description/urdf/ur5_robot.urdf"
)
MASSES = (0.2, 0.5, 1.0, 2.0, 5.0)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=300)
    parser.add_argument("--poses", type=int, default=40)
    parser.add_argument("--noise", type=float, default=0.02, help="torque noise [N m]")
    parser.add_argument("--suggested", action="store_true", help="poses from suggest_poses")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()

    robot = dqg.load(UR5_URDF)
    lower, upper = robot.joint_lower, robot.joint_upper
    rng = np.random.default_rng(args.seed)
    poses = "suggest_poses" if args.suggested else "uniform random"
    print(
        f"UR5 (example-robot-data), payload on tool0, {args.poses} {poses} poses, "
        f"noise {args.noise} N m, {args.trials} trials per mass\n"
    )
    print(
        "| payload | mass error, median | max | com error, median | 95 % | max "
        "| trials > 3 mm | mass error / mass_std, sd |"
    )
    print("|---|---|---|---|---|---|---|---|")
    for mass in MASSES:
        dm, dc, z = [], [], []
        for trial in range(args.trials):
            com = np.array([0.0, 0.0, 0.08]) + rng.uniform(-0.05, 0.05, 3)
            if args.suggested:
                q = dqg.suggest_poses(robot, args.poses, link="tool0", seed=trial)
            else:
                q = rng.uniform(lower, upper, (args.poses, robot.n))
            tau = robot.gravity_torques(q, payload={"tool0": dqg.Centroid(mass, com)})
            tau = tau + rng.normal(0.0, args.noise, tau.shape)
            est = dqg.identify_payload(robot, q, tau, link="tool0")
            dm.append(abs(est.centroid.mass - mass) / mass)
            dc.append(float(np.linalg.norm(np.asarray(est.centroid.com) - com)))
            z.append((est.centroid.mass - mass) / est.mass_std)
        m, c = np.array(dm) * 100, np.array(dc) * 1000
        print(
            f"| {mass:g} kg | {np.median(m):.2g} % | {m.max():.2g} % | {np.median(c):.2f} mm "
            f"| {np.percentile(c, 95):.2f} mm | {c.max():.2f} mm | {np.mean(c > 3):.1%} "
            f"| {np.std(z):.2f} |"
        )
    print(f"\nmachine: {platform.machine()}, Python {platform.python_version()}")


if __name__ == "__main__":
    main()
