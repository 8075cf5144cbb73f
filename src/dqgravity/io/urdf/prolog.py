"""What may stand before a URDF's root element: a BOM, and (as Pinocchio allows) blank
lines before the XML declaration."""

from __future__ import annotations

import re

__all__ = ["late_declaration"]

_LATE_DECLARATION = re.compile(rb"\A(\xef\xbb\xbf)?([ \t\r\n]+)(<\?xml[^>]*\?>)")


def late_declaration(chunk: bytes) -> bytes:
    """The first chunk of a file with an XML declaration after blank lines (which XML
    forbids and Pinocchio accepts): the declaration blanked out, line numbers kept. Only a
    UTF-8 (or ASCII) declaration: another encoding would then be read wrongly."""
    m = _LATE_DECLARATION.match(chunk)
    if m is None:
        return chunk
    declaration = m.group(3)
    encoding = re.search(rb"encoding\s*=\s*[\"']([A-Za-z0-9._-]+)", declaration)
    if encoding and encoding.group(1).lower() not in (b"utf-8", b"utf8", b"us-ascii", b"ascii"):
        return chunk
    return chunk[: m.start(3)] + b" " * len(declaration) + chunk[m.end(3) :]
