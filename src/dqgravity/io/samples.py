"""Sample files of measured efforts (CSV, comma-separated, UTF-8), for ``identify-payload``
and ``calibrate``.

* Blank lines and lines starting with ``#`` are ignored.
* Either the first row is a header (no field in it is a number) naming the columns
  ``q_<joint>`` and ``tau_<joint>`` once for every movable joint of the model, in any
  order, or there is no header and each row holds ``2 n`` numbers: ``q`` of the joints in
  the model's order, then ``tau`` in the same order.
* One pose a row: positions [rad or m] and the measured efforts [N m or N] (for
  ``calibrate``, the drive signals in their own units).
* A header may also name these columns, which every command accepts (one that does not
  use a column ignores it and says so): ``qd_<joint>`` and ``qdd_<joint>`` for every joint
  (velocities [rad/s or m/s] and accelerations [rad/s^2 or m/s^2]), ``t`` (the sample time
  [s] of a log: ``calibrate`` then derives velocities and accelerations it is not given,
  :func:`dqgravity.differentiate_log`), ``payload`` (1 on the rows recorded with the known
  payload mounted, 0 on the others) and ``direction`` (what ``suggest-poses --calibration``
  writes: +1 or -1, the way the joints moved into the pose). Without a header a row of
  ``3 n`` numbers is read as ``q``, ``tau``, ``qd``.
* Files saved by a spreadsheet are read as they come: a UTF-8 byte order mark at the start,
  and fields in double quotes (``"q_joint1"``, ``"0.25"``).

The file is read in blocks straight into one float64 array (no list of lines or fields is
kept), so that a million poses take little more memory than their numbers: blocks of plain
numbers are converted at once; a block with comments, blank lines, quotes or spaces, and
any block that does not convert cleanly, is read line by line, which names the line and
the column of a bad field.
"""

from __future__ import annotations

import csv
import math
import os
import re
import warnings
from collections.abc import Iterator
from dataclasses import dataclass
from typing import BinaryIO

import numpy as np

from .._errors import InputError, ParseError, check_data_file
from .._typing import Array
from ..model.model import Model
from ..model.validate import as_number

__all__ = [
    "MAX_SAMPLE_FILE",
    "MAX_SAMPLE_LINE",
    "MAX_SAMPLE_VALUES",
    "SampleFileWarning",
    "Samples",
    "read_samples",
    "read_table",
]

#: Largest sample file read [bytes] and longest line [characters].
MAX_SAMPLE_FILE = 1 << 30
MAX_SAMPLE_LINE = 1 << 20
#: Most numbers a sample file may hold (rows times columns; 8 bytes each once read): ten
#: million poses of a 3-joint arm, or a million of a 33-joint robot with q, tau and qd.
MAX_SAMPLE_VALUES = 100_000_000

#: The optional columns of one value a row, and the values a field of each may hold.
_SINGLE = ("t", "payload", "direction")
_ALLOWED = {"payload": (0, 1), "direction": (-1, 1)}


class SampleFileWarning(UserWarning):
    """Something in a sample file worth a look that does not stop it being read."""


# Bytes read at a time; a block is cut after its last complete line.
_BLOCK = 1 << 20
_BOM = b"\xef\xbb\xbf"
# The bytes of a block of plain numbers (converted at once); anything else is read by line.
_PLAIN = bytes(range(256)).translate(None, b"0123456789+-.eE,\n")
# Line ends: "\n", "\r\n", and "\r" alone (as the text readers of Python take them).
_LINE_END = re.compile(r"\r\n|\r|\n")


def _count_lines(block: bytes) -> int:
    return block.count(b"\n") + block.count(b"\r") - block.count(b"\r\n")


def _field(text: str) -> str:
    """A field without surrounding spaces and without the double quotes a spreadsheet adds."""
    text = text.strip()
    if len(text) >= 2 and text[0] == text[-1] == '"':
        text = text[1:-1].strip()
    return text


def _fields(text: str) -> list[str]:
    if '"' not in text:
        return [_field(f) for f in text.split(",")]
    return [_field(f) for f in next(csv.reader([text]))]


def _is_number(text: str) -> bool:
    try:
        as_number(text, "field")
    except InputError:
        return text.strip().lower() == "nan"
    return True


def _blocks(f: BinaryIO, name: str) -> Iterator[tuple[int, int, bytes]]:
    """``(first line number, file offset, bytes)`` of complete lines, a block at a time.

    The last line need not end in a newline. Lines longer than :data:`MAX_SAMPLE_LINE`
    are refused before they are kept.
    """
    number, offset, tail = 1, 0, b""
    first = True
    while True:
        chunk = f.read(_BLOCK)
        if first:
            first = False
            if chunk.startswith(_BOM):  # spreadsheets write one; it is no part of the text
                chunk, offset = chunk[len(_BOM) :], len(_BOM)
        if not chunk:
            if tail:
                yield number, offset, tail
            return
        data = tail + chunk
        cut = max(data.rfind(b"\n"), data.rfind(b"\r", 0, len(data) - 1)) + 1
        if cut == 0:  # no newline yet: one line, still growing
            if len(data) > 4 * MAX_SAMPLE_LINE + 4:  # more characters than allowed anyway
                raise ParseError(
                    f"line longer than {MAX_SAMPLE_LINE:,} characters", path=name, line=number
                )
            tail = data
            continue
        block, tail = data[:cut], data[cut:]
        yield number, offset, block
        number += _count_lines(block)
        offset += cut


def _decode(block: bytes, offset: int, name: str) -> str:
    try:
        return block.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ParseError(
            f"not UTF-8 text (byte {block[exc.start]:#04x} at offset {offset + exc.start}): "
            "save it as UTF-8 (UTF-16 and latin-1 files are not read)",
            path=name,
        ) from None


class _Table:
    """The numbers of a sample file, in one float64 array grown as rows arrive."""

    def __init__(self, name: str, width: int, expected_rows: int) -> None:
        self.name, self.width, self.rows = name, width, 0
        self.data = self._allocate(max(expected_rows, 16))

    def _allocate(self, rows: int) -> Array:
        try:
            return np.empty((rows, self.width))
        except MemoryError:
            raise ParseError(
                f"out of memory for {rows:,} rows of {self.width} numbers "
                f"({rows * self.width * 8 / 1e6:,.0f} MB)",
                path=self.name,
            ) from None

    def room(self, rows: int, line: int) -> Array:
        """The next ``rows`` rows to fill (the array grown, within the cap, when needed)."""
        need = self.rows + rows
        if need * self.width > MAX_SAMPLE_VALUES:
            raise ParseError(
                f"more than {MAX_SAMPLE_VALUES:,} numbers ({need:,} rows of {self.width} "
                "columns): split the recording into several files",
                path=self.name,
                line=line,
            )
        if need > len(self.data):
            grown = min(max(need, len(self.data) + len(self.data) // 4 + 16), MAX_SAMPLE_VALUES)
            try:
                self.data.resize((grown, self.width), refcheck=False)
            except MemoryError:
                raise ParseError(
                    f"out of memory for {grown:,} rows of {self.width} numbers "
                    f"({grown * self.width * 8 / 1e6:,.0f} MB)",
                    path=self.name,
                ) from None
        out: Array = self.data[self.rows : need]
        self.rows = need
        return out

    def done(self) -> Array:
        self.data.resize((self.rows, self.width), refcheck=False)  # in place, no copy
        return self.data


@dataclass(frozen=True, eq=False)
class Samples:
    """The columns of a sample file: each (K, n), ``payload`` (K,); ``None`` when absent."""

    q: Array
    tau: Array
    qd: Array | None = None
    payload: Array | None = None
    qdd: Array | None = None
    t: Array | None = None
    direction: Array | None = None

    def present(self) -> tuple[str, ...]:
        """The optional columns the file has, by their names in a header (``qd_``, ...)."""
        return tuple(
            name
            for name, value in (
                ("qd_", self.qd),
                ("qdd_", self.qdd),
                ("t", self.t),
                ("payload", self.payload),
                ("direction", self.direction),
            )
            if value is not None
        )

    def ignored(self, used: tuple[str, ...]) -> str | None:
        """A note naming the optional columns present that a command does not ``use``."""
        unused = [name for name in self.present() if name not in used]
        if not unused:
            return None
        return "column(s) " + ", ".join(repr(c) for c in unused) + " read but not used here"


def read_samples(path: str | os.PathLike[str], robot: Model) -> tuple[Array, Array]:
    """Poses ``q`` and efforts ``tau`` (K, n) from a sample file (format: module docstring).

    Raises :class:`ParseError` naming the file, the line and the column for a malformed
    file: a wrong number of columns, a header that does not name every joint's ``q_`` and
    ``tau_`` column once, a field that is not a finite number, or no data at all.
    """
    table = read_table(path, robot, optional=False)
    return table.q, table.tau


class _Layout:
    """What the first row says: the file's columns and where each goes in the table."""

    def __init__(self, header: list[str], columns: list[str], order: list[int]) -> None:
        self.header = header  # the file's columns, in file order
        self.columns = columns  # the table's columns
        self.order = order  # table column c is file column order[c]
        self.payload = header.index("payload") if "payload" in header else -1
        self.direction = header.index("direction") if "direction" in header else -1


def _layout(
    name: str, robot: Model, optional: bool, first: list[str], line: int
) -> tuple[_Layout, bool]:
    """The layout from the first row, and whether that row is a header."""
    n = robot.n
    extra_qd = [f"qd_{j}" for j in robot.joint_names]
    extra_qdd = [f"qdd_{j}" for j in robot.joint_names]
    required = [f"q_{j}" for j in robot.joint_names] + [f"tau_{j}" for j in robot.joint_names]
    known = required + extra_qd + extra_qdd + list(_SINGLE)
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
                line=line,
            )
        header = known[: len(first)]
        return _Layout(header, header, list(range(len(first)))), False
    position: dict[str, int] = {}
    for k, column in enumerate(first, start=1):
        if column not in known:
            more = ", optional qd_<joint>, qdd_<joint>, t, payload and direction"
            raise ParseError(
                f"unknown column {column!r}; the columns must be q_<joint> and "
                f"tau_<joint>{more} for the joints {', '.join(robot.joint_names)}",
                path=name,
                line=line,
                element=f"column {k}",
            )
        if column in position:
            raise ParseError(
                f"column {column!r} appears twice (columns {position[column] + 1} and {k})",
                path=name,
                line=line,
                element=f"column {k}",
            )
        position[column] = k - 1
    missing = [c for c in required if c not in position]
    for extra in (extra_qd, extra_qdd):
        some = [c for c in extra if c in position]
        if some and len(some) < n:
            missing += [c for c in extra if c not in position]
    if missing:
        raise ParseError(
            f"the header has no column {', '.join(repr(c) for c in missing)}",
            path=name,
            line=line,
        )
    columns = [c for c in known if c in position]
    return _Layout(first, columns, [position[c] for c in columns]), True


def _row(name: str, layout: _Layout, fields: list[str], line: int) -> list[float]:
    """The numbers of one data row in table order, or ParseError naming line and column."""
    header = layout.header
    if len(fields) != len(header):
        raise ParseError(
            f"row has {len(fields)} columns, expected {len(header)}", path=name, line=line
        )
    values = []
    for k, field in enumerate(fields, start=1):
        try:
            value = as_number(field, "field")
        except InputError:
            value = math.nan
        allowed = _ALLOWED.get(header[k - 1])
        if not math.isfinite(value) or (allowed is not None and value not in allowed):
            why = "a finite number" if allowed is None else " or ".join(map(str, allowed))
            raise ParseError(
                f"{field!r} is not {why}",
                path=name,
                line=line,
                element=f"column {k} ({header[k - 1]})",
            )
        values.append(value)
    return [values[k] for k in layout.order]


def _plain_block(block: bytes, layout: _Layout) -> Array | None:
    """The rows (k, columns) of a block of plain numbers in table order, or ``None`` when
    the block needs reading line by line (anything but numbers, commas and newlines, a
    line with another number of fields, a value :func:`_row` would refuse)."""
    block = block.replace(b"\r\n", b"\n")
    if block.translate(None, _PLAIN) != block or not block.endswith(b"\n"):
        return None
    width = len(layout.header)
    raw = np.frombuffer(block, dtype=np.uint8)
    cuts = np.flatnonzero((raw == 44) | (raw == 10))  # every comma and line end
    if len(cuts) % width:
        return None
    ends = cuts[width - 1 :: width]  # the line ends, if every line has `width` fields
    if np.any(raw[ends] != 10) or np.count_nonzero(raw == 10) != len(ends):
        return None
    if np.any(np.diff(ends, prepend=-1) > MAX_SAMPLE_LINE + 1):
        return None
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        try:  # a field that is no number stops the conversion early
            values = np.fromstring(block.replace(b"\n", b",").decode("ascii"), sep=",")
        except (ValueError, DeprecationWarning):
            return None
    if values.size != len(ends) * width or not np.all(np.isfinite(values)):
        return None
    rows = values.reshape(len(ends), width)
    for column, allowed in ((layout.payload, (0.0, 1.0)), (layout.direction, (-1.0, 1.0))):
        if column >= 0 and not np.all(np.isin(rows[:, column], allowed)):
            return None
    out: Array = rows[:, layout.order]
    return out


def read_table(path: str | os.PathLike[str], robot: Model, *, optional: bool = True) -> Samples:
    """:func:`read_samples` with the optional columns (module docstring).

    ``qd_`` and ``qdd_`` columns must be there for every joint or for none; ``payload``
    fields must be 0 or 1, ``direction`` fields -1 or 1. ``optional=False`` (for a command
    that reads q and tau only) reads the same columns; the caller says which it ignores
    (:meth:`Samples.ignored`).
    """
    name = os.fspath(path)
    n = robot.n
    size = check_data_file(name, MAX_SAMPLE_FILE, "a sample file")
    layout: _Layout | None = None
    table: _Table | None = None
    header_line = 0
    with open(name, "rb") as f:
        for first_line, offset, block in _blocks(f, name):
            text = None
            if first_line == 1:
                text = _decode(block, offset, name)
                head = _LINE_END.split(text, maxsplit=1)[0]
                if ";" in head and "," not in head:
                    raise ParseError(
                        "fields are separated by ';': sample files use ',' (and '.' for decimals)",
                        path=name,
                        line=1,
                    )
            if layout is not None and table is not None:
                rows = _plain_block(block, layout)
                if rows is not None:
                    table.room(len(rows), first_line)[:] = rows
                    continue
            if text is None:
                text = _decode(block, offset, name)
            for number, line in enumerate(_LINE_END.split(text), start=first_line):
                if len(line) > MAX_SAMPLE_LINE:
                    raise ParseError(
                        f"line longer than {MAX_SAMPLE_LINE:,} characters", path=name, line=number
                    )
                stripped = line.strip()
                if not stripped or stripped.startswith("#"):
                    continue
                fields = _fields(stripped)
                if layout is None:
                    layout, is_header = _layout(name, robot, optional, fields, number)
                    header_line = number
                    # rows expected from the size, so that the array seldom grows
                    width = len(layout.columns)
                    line_size = len(block) / max(_count_lines(block), 1)
                    expected = min(int(size / line_size), MAX_SAMPLE_VALUES // max(width, 1))
                    table = _Table(name, width, expected)
                    if is_header:
                        continue
                assert table is not None
                table.room(1, number)[0] = _row(name, layout, fields, number)
    if layout is None or table is None:
        raise ParseError("no data rows (only blank or # comment lines)", path=name)
    if table.rows == 0:
        raise ParseError("a header but no data rows", path=name, line=header_line)
    data = table.done()
    columns = layout.columns
    where = {c: i for i, c in enumerate(columns)}
    # table columns: q, tau, then qd and qdd when there, then the single ones (views)
    start = 2 * n
    rates: list[Array | None] = []
    for prefix in ("qd_", "qdd_"):
        there = n > 0 and f"{prefix}{robot.joint_names[0]}" in where
        rates.append(data[:, start : start + n] if there else None)
        start += n if there else 0
    single = {c: (data[:, where[c]] if c in where else None) for c in _SINGLE}
    t = single["t"]
    if t is not None and len(t) > 1 and not np.all(np.diff(t) > 0):
        k = int(np.flatnonzero(np.diff(t) <= 0)[0])
        note = "; calibrate cuts the log there" if optional else ""
        warnings.warn(
            f"{name}: column 't' does not increase at data row {k + 2} "
            f"({t[k]!r} then {t[k + 1]!r}){note}",
            SampleFileWarning,
            stacklevel=2,
        )
    return Samples(
        q=data[:, :n],
        tau=data[:, n : 2 * n],
        qd=rates[0],
        payload=single["payload"],
        qdd=rates[1],
        t=t,
        direction=single["direction"],
    )
