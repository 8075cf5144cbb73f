"""``dqgravity identify-payload MODEL data.csv --link L`` and ``dqgravity suggest-poses MODEL``.

``identify-payload`` exits with status 1 when a plausibility check warns (on stderr, and
under ``warnings`` with ``--json``), 2 for an error.

Sample files: :mod:`dqgravity.io.samples`. ``suggest-poses`` prints a header row
``q_<joint>,...`` and one pose a line, so its output, with ``tau_<joint>`` columns added
from the measurements, is a sample file.
"""

from __future__ import annotations

import argparse
import json
import shlex

import numpy as np

from ..analysis.limits import search_limits
from ..identification import PayloadEstimate, identify_payload, suggest_poses
from ..identification.poses import calibration_margin
from ..io.load import load
from ..io.samples import read_samples
from ..model.joint_types import effort_units
from ._common import (
    add_json_option,
    add_limits_option,
    add_pose_options,
    limits_from,
    model_command,
    seed,
)

__all__ = ["read_samples", "register"]


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = model_command(
        sub,
        "identify-payload",
        """identify a payload's mass and centre of mass from measured joint efforts

        Fit the centroid (mass and centre of mass in LINK's frame) of a payload to joint
        efforts measured at several poses, after subtracting the model's own efforts. DATA
        is a CSV file: a header row naming the columns q_<joint> and tau_<joint> for every
        movable joint, or no header and 2n numbers a row (q in the model's joint order, then
        tau); lines starting with # are comments.""",
    )
    p.add_argument("data", metavar="DATA", help="CSV file of poses and measured efforts")
    p.add_argument("--link", required=True, help="the link that carries the payload")
    add_pose_options(p, payload=False)
    add_json_option(p)
    p.set_defaults(handler=run_identify)

    s = model_command(
        sub,
        "suggest-poses",
        """poses within joint limits that make identification well conditioned

        Choose N poses within the model's joint limits (infinite limits taken as +-pi) that
        make the identification of a payload on LINK (or, without --link, of all link
        centroids) well conditioned. Prints CSV: a header row q_<joint>,... and one pose a
        line [rad or m].""",
    )
    s.add_argument("-k", type=int, default=20, metavar="N", help="number of poses (default 20)")
    s.add_argument("--link", default=None, help="the payload link (default: whole robot)")
    add_limits_option(s, "draw")
    s.add_argument(
        "--seed",
        type=seed,
        default=None,
        metavar="SEED",
        help="random seed (an integer >= 0), for reproducibility",
    )
    add_pose_options(s, payload=False)
    s.add_argument(
        "--calibration",
        action="store_true",
        help="the experiment for calibrate: every pose twice, passed slowly with the joints "
        "moving up (direction 1) and down (direction -1), so that friction and gravity "
        "separate; the poses keep min(5 %% of the range, 0.05 rad or m) inside each joint's "
        "limits, so that a pass can start on either side",
    )
    s.add_argument("--json", action="store_true", help="print one JSON object instead of CSV")
    s.set_defaults(handler=run_suggest)


def run_identify(args: argparse.Namespace) -> int:
    robot = load(args.model, robot_root=args.root)
    robot.link_index(args.link)  # an unknown link is reported before the file is read
    q, tau = read_samples(args.data, robot)
    est = identify_payload(
        robot,
        q,
        tau,
        link=args.link,
        gravity=tuple(args.gravity),
        base_orientation=tuple(args.base_quat),
    )
    com = np.asarray(est.centroid.com)
    units = set(effort_units(robot.joint_type))
    if args.json:
        doc = {
            "model": robot.name,
            "link": args.link,
            "mass": est.centroid.mass,
            "mass_std": est.mass_std,
            "com": com.tolist(),
            "com_std": est.com_std.tolist(),
            "covariance": est.covariance.tolist(),
            "com_covariance": est.com_covariance.tolist(),
            "residual_rms": est.residual_rms,
            "condition_number": est.condition_number,
            "n_samples": est.n_samples,
            "payload_option": _payload_option(args.link, est),
            "warnings": list(est.warnings),
        }
        print(json.dumps(doc))
        return 1 if est.warnings else 0
    print(
        f"payload on link {args.link!r} of model {robot.name!r}, "
        f"from {est.n_samples} poses in {args.data}"
    )
    rows = [("mass", f"{est.centroid.mass:.4f} ± {est.mass_std:.4f} kg")]
    for axis, c, s in zip("xyz", com, est.com_std, strict=True):
        rows.append((f"com {axis} (link frame)", f"{c:.4f} ± {s:.4f} m"))
    rows.append(("residual rms", f"{est.residual_rms:.4g} {' / '.join(sorted(units))}"))
    rows.append(("condition number", f"{est.condition_number:.4g}"))
    width = max(len(label) for label, _ in rows)
    for label, value in rows:
        print(f"  {label.ljust(width)}  {value}")
    print(f"as an option of torques and envelope: {_payload_option(args.link, est)}")
    return 1 if est.warnings else 0


def _payload_option(link: str, est: PayloadEstimate) -> str:
    """``--payload LINK M X Y Z`` for the estimate, ready to paste (the link quoted for a
    POSIX shell when it needs it)."""
    c = np.asarray(est.centroid.com)
    values = " ".join(f"{float(v):.6g}" for v in (est.centroid.mass, *c))
    return f"--payload {shlex.quote(link)} {values}"


def run_suggest(args: argparse.Namespace) -> int:
    robot = load(args.model, robot_root=args.root)
    limits = limits_from(robot, args.limit)
    margin = calibration_margin(*search_limits(robot, limits)) if args.calibration else 0.0
    poses = suggest_poses(
        robot,
        args.k,
        link=args.link,
        joint_limits=limits,
        seed=args.seed,
        gravity=tuple(args.gravity),
        base_orientation=tuple(args.base_quat),
        margin=margin,
    )
    directions = np.tile([1.0, -1.0], len(poses)) if args.calibration else None
    if args.calibration:
        poses = np.repeat(poses, 2, axis=0)
    if args.json:
        doc = {
            "model": robot.name,
            "link": args.link,
            "joint_names": list(robot.joint_names),
            "poses": poses.tolist(),
        }
        if directions is not None:
            doc["directions"] = directions.tolist()
        print(json.dumps(doc))
        return 0
    target = f"a payload on {args.link!r}" if args.link else "all link centroids"
    if directions is None:
        print(f"# {len(poses)} poses of model {robot.name!r} for identifying {target}")
        print(",".join(f"q_{j}" for j in robot.joint_names))
        for pose in poses:
            print(",".join(repr(float(v)) for v in pose))
        return 0
    for line in _EXPERIMENT.format(k=len(poses) // 2, name=robot.name).splitlines():
        print(f"# {line}".rstrip())
    print(",".join([*(f"q_{j}" for j in robot.joint_names), "direction"]))
    for pose, direction in zip(poses, directions, strict=True):
        print(",".join([*(repr(float(v)) for v in pose), f"{direction:+.0f}"]))
    return 0


_EXPERIMENT = """\
calibration experiment for model {name!r}: {k} poses, each passed twice
For every row, move all joints slowly (about 0.05 to 0.2 rad/s, or m/s) through the
pose, with their values increasing (direction +1) or decreasing (direction -1), and
record q_<joint>, qd_<joint> and the drive signal tau_<joint> (current or register)
while passing; a few samples per pass are enough. Record the whole list twice: without
the known payload (payload column 0) and with it mounted (payload column 1), then run
dqgravity calibrate MODEL data.csv --known-payload LINK M X Y Z -o corrected.urdf"""
