"""Write corrected link masses and centres of mass back into a copy of a URDF file.

Only two kinds of value change: the ``value`` of a link's ``<inertial><mass>`` and the
``xyz`` of its ``<inertial><origin>``; every other byte (comments, formatting, attribute
order, the inertia tensor, meshes) is copied as it is. The positions of those attributes
come from expat's byte offsets over the original bytes, so the edit is made on the bytes
themselves and nothing is re-serialised. An inertial without ``<origin>`` gets one (just
after ``<inertial>``) only when its centre of mass moved; an ``<origin>`` without ``xyz``
gets the attribute.
"""

from __future__ import annotations

import math
import os
import re
from dataclasses import dataclass
from typing import TYPE_CHECKING, NoReturn
from xml.parsers import expat

import numpy as np

from ..._errors import ParseError, check_data_file
from ..._typing import Array
from .prolog import late_declaration

if TYPE_CHECKING:
    from ...model.model import Model

__all__ = ["format_number", "write_link_centroids"]

#: Largest URDF file rewritten [bytes]; the reader accepts the same files.
MAX_URDF_BYTES = 1 << 30

_NEVER = 0  # expat.XML_PARAM_ENTITY_PARSING_NEVER


def format_number(x: float) -> str:
    """A float in the shortest text that reads back to the same value (``repr``), with
    ``-0`` written as ``0``."""
    if x == 0.0:
        return "0"
    text = repr(float(x))
    return text[:-2] if text.endswith(".0") else text


@dataclass
class _Inertial:
    """Byte offsets (of the ``<``) of a link's first inertial and its first children."""

    inertial: int
    mass: int | None = None
    origin: int | None = None


def _tag_end(data: bytes, start: int) -> int:
    """Offset of the ``>`` that closes the start tag at ``start`` (quotes respected)."""
    quote = 0
    for k in range(start + 1, len(data)):
        c = data[k]
        if quote:
            if c == quote:
                quote = 0
        elif c in (0x22, 0x27):
            quote = c
        elif c == 0x3E:
            return k
    raise ValueError("unterminated tag")  # pragma: no cover - expat parsed the file


def _locate(data: bytes, path: str) -> dict[str, _Inertial]:
    """The inertial elements of every ``<robot><link>``, by link name."""
    found: dict[str, _Inertial] = {}
    depth = 0
    link: str | None = None
    inertial: _Inertial | None = None
    parser = expat.ParserCreate()

    def refuse(*_: object) -> NoReturn:
        raise ParseError("entity or DTD declarations are refused", path=path)

    def start(tag: str, attrs: dict[str, str]) -> None:
        nonlocal depth, link, inertial
        depth += 1
        at = parser.CurrentByteIndex
        if depth == 2:
            link = attrs.get("name") if tag == "link" else None
        elif depth == 3 and link is not None and tag == "inertial" and link not in found:
            inertial = found[link] = _Inertial(at)
        elif depth == 4 and inertial is not None:
            if tag == "mass" and inertial.mass is None:
                inertial.mass = at
            elif tag == "origin" and inertial.origin is None:
                inertial.origin = at

    def end(tag: str) -> None:
        nonlocal depth, link, inertial
        depth -= 1
        if depth == 2:
            inertial = None
        elif depth == 1:
            link = None

    parser.StartElementHandler = start
    parser.EndElementHandler = end
    parser.EntityDeclHandler = refuse
    parser.UnparsedEntityDeclHandler = refuse
    parser.StartDoctypeDeclHandler = refuse
    parser.SetParamEntityParsing(_NEVER)
    try:
        parser.Parse(late_declaration(data), True)
    except expat.ExpatError as exc:
        raise ParseError(f"not well-formed XML: {exc}", path=path) from None
    return found


def _set_attribute(tag: bytes, name: str, value: str) -> bytes:
    """The start tag ``tag`` with attribute ``name`` set to ``value`` (added if absent)."""
    pattern = re.compile(rb"(\s" + name.encode() + rb"\s*=\s*)([\"'])(.*?)\2", re.DOTALL)
    m = pattern.search(tag)
    if m:
        return tag[: m.start(3)] + _same_spacing(m.group(3), value) + tag[m.end(3) :]
    close = len(tag) - (2 if tag.endswith(b"/>") else 1)
    while close > 0 and tag[close - 1 : close].isspace():
        close -= 1
    return tag[:close] + f' {name}="{value}"'.encode() + tag[close:]


def _same_spacing(old: bytes, value: str) -> bytes:
    """``value``'s numbers in place of ``old``'s, keeping the white space between them."""
    numbers = value.split()
    tokens = list(re.finditer(rb"\S+", old))
    if len(tokens) != len(numbers):
        return value.encode()
    out, last = [], 0
    for token, number in zip(tokens, numbers, strict=True):
        out += [old[last : token.start()], number.encode()]
        last = token.end()
    return b"".join([*out, old[last:]])


def write_link_centroids(
    model: Model,
    source: str | os.PathLike[str],
    destination: str | os.PathLike[str],
    *,
    prior: Array | None = None,
    rtol: float = 1e-12,
) -> tuple[str, ...]:
    """Copy the URDF ``source`` to ``destination`` with ``model``'s link masses and centres.

    Parameters
    ----------
    model : Model
        The corrected model; its ``link_centroid`` ``(m, m c)`` (L, 4) in each link's
        frame, which is the frame of the URDF link, so ``<origin xyz>`` is ``c``.
    source, destination : path
        The URDF the model's structure came from, and the file to write (may be the same).
    prior : array (L, 4), optional
        The centroids of ``source``; only links whose centroid differs from it (relative
        tolerance ``rtol``) are edited. Default: every link with a mass is written.

    Returns
    -------
    tuple of str
        The names of the links whose values were written.

    Raises
    ------
    ParseError
        Naming the file, when it is not XML, or a link of the model has mass but the file
        has no ``<inertial>`` (or ``<mass>``) for it to hold it.
    """
    src = os.fspath(source)
    check_data_file(src, MAX_URDF_BYTES, "a URDF file to rewrite")
    try:
        with open(src, "rb") as f:
            data = f.read()
    except OSError as exc:
        raise ParseError(f"cannot read it: {exc.strerror}", path=src) from None
    where = _locate(data, src)
    edits: list[tuple[int, int, bytes]] = []  # (start, end, replacement), disjoint
    written: list[str] = []
    for index, name in enumerate(model.link_names):
        m, hx, hy, hz = (float(v) for v in model.link_centroid[index])
        if prior is not None:
            old = np.asarray(prior[index], dtype=float)
            biggest = max(float(np.max(np.abs(old))), 1e-300)
            if float(np.max(np.abs(model.link_centroid[index] - old))) <= rtol * biggest:
                continue
        elif m == 0.0:
            continue
        spot = where.get(name)
        if spot is None or spot.mass is None:
            raise ParseError(
                f"link {name!r} has mass {m:.6g} kg in the corrected model, but the file gives "
                "it no <inertial><mass> to hold it",
                path=src,
                element=f"<link name={name!r}>",
            )
        com = (hx / m, hy / m, hz / m) if m > 0.0 else (0.0, 0.0, 0.0)
        if not all(math.isfinite(c) for c in com):  # pragma: no cover - the model is checked
            raise ParseError(f"link {name!r}: non-finite centre of mass", path=src)
        end = _tag_end(data, spot.mass)
        tag = data[spot.mass : end + 1]
        edits.append((spot.mass, end + 1, _set_attribute(tag, "value", format_number(m))))
        xyz = " ".join(format_number(c) for c in com)
        if spot.origin is not None:
            end = _tag_end(data, spot.origin)
            tag = data[spot.origin : end + 1]
            edits.append((spot.origin, end + 1, _set_attribute(tag, "xyz", xyz)))
        elif any(c != 0.0 for c in com):
            end = _tag_end(data, spot.inertial)
            edits.append((end + 1, end + 1, f'<origin xyz="{xyz}"/>'.encode()))
        written.append(name)
    out = bytearray(data)
    for start, stop, text in sorted(edits, reverse=True):
        out[start:stop] = text
    with open(os.fspath(destination), "wb") as f:
        f.write(bytes(out))
    return tuple(written)
