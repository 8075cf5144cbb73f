"""Where the test suite finds the robots of example-robot-data (a test dependency)."""

from __future__ import annotations

import sysconfig
from pathlib import Path

__all__ = ["ROBOTS", "URDFS"]


def _robots_dir() -> Path | None:
    for key in ("purelib", "platlib"):
        d = Path(sysconfig.get_paths()[key]) / "cmeel.prefix/share/example-robot-data/robots"
        if d.is_dir():
            return d
    return None


#: ``.../cmeel.prefix/share/example-robot-data/robots``, or None when it is not installed.
ROBOTS = _robots_dir()

#: Every URDF file there, relative to ``ROBOTS``, sorted.
URDFS = sorted(p.relative_to(ROBOTS).as_posix() for p in ROBOTS.glob("**/*.urdf")) if ROBOTS else []
