"""Sample files of measured efforts (CSV, comma-separated, UTF-8), for ``identify-payload``
and ``calibrate``.

* Blank lines and lines starting with ``#`` are ignored.
* Either the first row is a header (no field in it is a number) naming the columns
  ``q_<joint>`` and ``tau_<joint>`` once for every movable joint of the model, in any
  order, or there is no header and each row holds ``2 n`` numbers: ``q`` of the joints in
  the model's order, then ``tau`` in the same order.
* One pose a row: positions [rad or m] and the measured efforts [N m or N] (for
  ``calibrate``, the drive signals in their own units).
* ``calibrate`` also reads, when the header names them, ``qd_<joint>`` for every joint
  (velocities [rad/s or m/s]) and ``payload`` (1 on the rows recorded with the known
  payload mounted, 0 on the others); without a header it reads ``3 n`` numbers a row as
  ``q``, ``tau``, ``qd``.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass

import numpy as np

from .._errors import InputError, ParseError, check_data_file
from .._typing import Array
from ..model.model import Model
from ..model.validate import as_number

__all__ = ["MAX_SAMPLE_FILE", "MAX_SAMPLE_LINE", "Samples", "read_samples", "read_table"]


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
    check_data_file(name, MAX_SAMPLE_FILE, "a sample file")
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


@dataclass(frozen=True, eq=False)
class Samples:
    """The columns of a sample file: each (K, n), ``payload`` (K,); ``None`` when absent."""

    q: Array
    tau: Array
    qd: Array | None = None
    payload: Array | None = None


def read_samples(path: str | os.PathLike[str], robot: Model) -> tuple[Array, Array]:
    """Poses ``q`` and efforts ``tau`` (K, n) from a sample file (format: module docstring).

    Raises :class:`ParseError` naming the file, the line and the column for a malformed
    file: a wrong number of columns, a header that does not name every joint's ``q_`` and
    ``tau_`` column once, a field that is not a finite number, or no data at all.
    """
    table = read_table(path, robot, optional=False)
    return table.q, table.tau


def read_table(path: str | os.PathLike[str], robot: Model, *, optional: bool = True) -> Samples:
    """:func:`read_samples` with the optional ``qd_<joint>`` and ``payload`` columns.

    ``qd_`` columns must be there for every joint or for none; ``payload`` fields must be
    0 or 1.
    """
    name = os.fspath(path)
    n = robot.n
    extra_qd = [f"qd_{j}" for j in robot.joint_names]
    lines = _read_lines(name)
    rows: list[tuple[int, list[str]]] = []
    for number, line in enumerate(lines, start=1):
        text = line.strip()
        if text and not text.startswith("#"):
            rows.append((number, [field.strip() for field in text.split(",")]))
    if not rows:
        raise ParseError("no data rows (only blank or # comment lines)", path=name)
    required = [f"q_{j}" for j in robot.joint_names] + [f"tau_{j}" for j in robot.joint_names]
    known = required + (extra_qd + ["payload"] if optional else [])
    first_line, first = rows[0]
    # a header has no number at all; a row with some numbers is data, typos included
    if any(_is_number(field) for field in first):
        counts = (2 * n, 3 * n) if optional else (2 * n,)
        if len(first) not in counts:
            also = f" (or {3 * n} with qd)" if optional else ""
            raise ParseError(
                f"row has {len(first)} columns, expected {2 * n}{also} (q then tau for the "
                f"{n} joints of model {robot.name!r}), or a header row naming q_<joint> "
                "and tau_<joint>",
                path=name,
                line=first_line,
            )
        header = known[: len(first)]
        columns = header
        order = list(range(len(first)))
    else:
        header = first
        rows = rows[1:]
        position: dict[str, int] = {}
        for k, column in enumerate(header, start=1):
            if column not in known:
                more = ", optional qd_<joint> and payload" if optional else ""
                raise ParseError(
                    f"unknown column {column!r}; the columns must be q_<joint> and "
                    f"tau_<joint>{more} for the joints {', '.join(robot.joint_names)}",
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
        missing = [c for c in required if c not in position]
        some_qd = [c for c in extra_qd if c in position]
        if some_qd and len(some_qd) < n:
            missing += [c for c in extra_qd if c not in position]
        if missing:
            raise ParseError(
                f"the header has no column {', '.join(repr(c) for c in missing)}",
                path=name,
                line=first_line,
            )
        columns = [c for c in known if c in position]
        order = [position[c] for c in columns]
    if not rows:
        raise ParseError("a header but no data rows", path=name, line=first_line)
    data = np.empty((len(rows), len(columns)))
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
            if not math.isfinite(value) or (header[k - 1] == "payload" and value not in (0, 1)):
                why = "0 or 1" if header[k - 1] == "payload" else "a finite number"
                raise ParseError(
                    f"{field!r} is not {why}",
                    path=name,
                    line=number,
                    element=f"column {k} ({header[k - 1]})",
                )
            values.append(value)
        data[r] = [values[k] for k in order]
    where = {c: i for i, c in enumerate(columns)}
    qd = data[:, [where[c] for c in extra_qd]] if extra_qd[0] in where or n == 0 else None
    if n == 0 or (qd is not None and qd.shape[1] == 0):
        qd = None
    payload = data[:, where["payload"]] if "payload" in where else None
    return Samples(q=data[:, :n], tau=data[:, n : 2 * n], qd=qd, payload=payload)
