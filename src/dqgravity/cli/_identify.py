"""``dqgravity identify-payload MODEL data.csv --link L`` and ``dqgravity suggest-poses MODEL``.

Sample files (CSV, comma-separated, UTF-8):

* blank lines and lines starting with ``#`` are ignored;
* either the first row is a header (no field in it is a number) naming the columns
  ``q_<joint>`` and ``tau_<joint>`` once for every movable joint of the model, in any
  order, or there is no header and each row holds ``2 n`` numbers: ``q`` of the joints in
  the model's order, then ``tau`` in the same order;
* one pose a row: positions [rad or m] and the measured efforts [N m or N].

``suggest-poses`` prints a header row ``q_<joint>,...`` and one pose a line, so its
output, with ``tau_<joint>`` columns added from the measurements, is a sample file.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import stat

import numpy as np

from .._errors import InputError, ParseError
from .._typing import Array
from ..identification import identify_payload, suggest_poses
from ..io.load import load
from ..model.joint_types import effort_units
from ..model.model import Model
from ..model.validate import as_number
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

        Choose K poses within the model's joint limits (infinite limits taken as +-pi) that
        make the identification of a payload on LINK (or, without --link, of all link
        centroids) well conditioned. Prints CSV: a header row q_<joint>,... and one pose a
        line [rad or m].""",
    )
    s.add_argument("-k", type=int, default=20, metavar="K", help="number of poses (default 20)")
    s.add_argument("--link", default=None, help="the payload link (default: whole robot)")
    add_limits_option(s, "draw")
    s.add_argument(
        "--seed", type=seed, default=None, help="random seed (an integer >= 0), for reproducibility"
    )
    add_pose_options(s, payload=False)
    s.add_argument("--json", action="store_true", help="print one JSON object instead of CSV")
    s.set_defaults(handler=run_suggest)


def _is_number(text: str) -> bool:
    try:
        as_number(text, "field")
    except InputError:
        return text.strip().lower() == "nan"
    return True


#: Largest sample file read [bytes] and longest line [characters]: a million poses of a
#: 50-joint robot fit in both many times over.
MAX_SAMPLE_FILE = 1 << 30
MAX_SAMPLE_LINE = 1 << 20


def _read_lines(name: str) -> list[str]:
    """The lines of a UTF-8 sample file, after checks that cost no memory."""
    try:
        info = os.stat(name)
    except OSError as exc:
        raise ParseError(f"cannot read it: {exc.strerror}", path=name) from None
    if not stat.S_ISREG(info.st_mode):
        raise ParseError("not a regular file (a device, a pipe or a directory)", path=name)
    if info.st_size > MAX_SAMPLE_FILE:
        raise ParseError(
            f"{info.st_size:,} bytes, more than the {MAX_SAMPLE_FILE:,} a sample file may have",
            path=name,
        )
    lines: list[str] = []
    try:
        with open(name, encoding="utf-8", newline="") as f:
            for number, line in enumerate(iter(lambda: f.readline(MAX_SAMPLE_LINE + 1), ""), 1):
                if len(line) > MAX_SAMPLE_LINE:
                    raise ParseError(
                        f"line longer than {MAX_SAMPLE_LINE:,} characters", path=name, line=number
                    )
                lines.append(line.rstrip("\r\n"))
    except UnicodeDecodeError as exc:
        raise ParseError(
            f"not UTF-8 text (byte {exc.object[exc.start]:#04x} at offset {exc.start}): save it "
            "as UTF-8 (UTF-16 and latin-1 files are not read)",
            path=name,
        ) from None
    if lines and ";" in lines[0] and "," not in lines[0]:
        raise ParseError(
            "fields are separated by ';': sample files use ',' (and '.' for decimals)",
            path=name,
            line=1,
        )
    return lines


def read_samples(path: str | os.PathLike[str], robot: Model) -> tuple[Array, Array]:
    """Poses ``q`` and efforts ``tau`` (K, n) from a sample file (format: module docstring).

    Raises :class:`ParseError` naming the file, the line and the column for a malformed
    file: a wrong number of columns, a header that does not name every joint's ``q_`` and
    ``tau_`` column once, a field that is not a finite number, or no data at all.
    """
    name = os.fspath(path)
    n = robot.n
    lines = _read_lines(name)
    rows: list[tuple[int, list[str]]] = []
    for number, line in enumerate(lines, start=1):
        text = line.strip()
        if text and not text.startswith("#"):
            rows.append((number, [field.strip() for field in text.split(",")]))
    if not rows:
        raise ParseError("no data rows (only blank or # comment lines)", path=name)
    expected = [f"q_{j}" for j in robot.joint_names] + [f"tau_{j}" for j in robot.joint_names]
    first_line, first = rows[0]
    # a header has no number at all; a row with some numbers is data, typos included
    if any(_is_number(field) for field in first):
        header = expected
        order = list(range(2 * n))
        if len(first) != 2 * n:
            raise ParseError(
                f"row has {len(first)} columns, expected {2 * n} (q then tau for the "
                f"{n} joints of model {robot.name!r}), or a header row naming q_<joint> "
                "and tau_<joint>",
                path=name,
                line=first_line,
            )
    else:
        header = first
        rows = rows[1:]
        position: dict[str, int] = {}
        for k, column in enumerate(header, start=1):
            if column not in expected:
                raise ParseError(
                    f"unknown column {column!r}; the columns must be q_<joint> and "
                    f"tau_<joint> for the joints {', '.join(robot.joint_names)}",
                    path=name,
                    line=first_line,
                    element=f"column {k}",
                )
            if column in position:
                raise ParseError(
                    f"column {column!r} appears twice (columns {position[column] + 1} and {k})",
                    path=name,
                    line=first_line,
                    element=f"column {k}",
                )
            position[column] = k - 1
        missing = [c for c in expected if c not in position]
        if missing:
            raise ParseError(
                f"the header has no column {', '.join(repr(c) for c in missing)}",
                path=name,
                line=first_line,
            )
        order = [position[c] for c in expected]
    if not rows:
        raise ParseError("a header but no data rows", path=name, line=first_line)
    data = np.empty((len(rows), 2 * n))
    for r, (number, fields) in enumerate(rows):
        if len(fields) != len(header):
            raise ParseError(
                f"row has {len(fields)} columns, expected {len(header)}", path=name, line=number
            )
        values = []
        for k, field in enumerate(fields, start=1):
            try:
                value = as_number(field, "field")
            except InputError:
                value = math.nan
            if not math.isfinite(value):
                raise ParseError(
                    f"{field!r} is not a finite number",
                    path=name,
                    line=number,
                    element=f"column {k} ({header[k - 1]})",
                )
            values.append(value)
        data[r] = [values[k] for k in order]
    return data[:, :n], data[:, n:]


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
        }
        print(json.dumps(doc))
        return 0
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
    return 0


def run_suggest(args: argparse.Namespace) -> int:
    robot = load(args.model, robot_root=args.root)
    poses = suggest_poses(
        robot,
        args.k,
        link=args.link,
        joint_limits=limits_from(robot, args.limit),
        seed=args.seed,
        gravity=tuple(args.gravity),
        base_orientation=tuple(args.base_quat),
    )
    if args.json:
        doc = {
            "model": robot.name,
            "link": args.link,
            "joint_names": list(robot.joint_names),
            "poses": poses.tolist(),
        }
        print(json.dumps(doc))
        return 0
    target = f"a payload on {args.link!r}" if args.link else "all link centroids"
    print(f"# {len(poses)} poses of model {robot.name!r} for identifying {target}")
    print(",".join(f"q_{j}" for j in robot.joint_names))
    for pose in poses:
        print(",".join(repr(float(v)) for v in pose))
    return 0
