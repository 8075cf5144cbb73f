"""Bounds on physical values, checked where the values enter (files, builders, arguments).

Within them every product the algorithms form stays far from overflow (1e9 kg x 1e6 m x
1e6 m/s^2 x 1e5 joints is about 1e26), so that finite inputs give finite efforts; beyond
them a value is a mistake (a unit, a typo, an attack), and it is refused naming where it
came from instead of giving NaN torques.
"""

from __future__ import annotations

import os
from typing import Any

import numpy as np

__all__ = [
    "MAX_GRAVITY",
    "MAX_INERTIA",
    "MAX_LENGTH",
    "MAX_MASS",
    "MAX_RESULT_BYTES",
    "ROUND_OFF",
    "without_noise",
]

#: Largest coordinate of a placement, centre of mass or axis offset [m]: 1,000 km.
MAX_LENGTH = 1.0e6
#: Largest mass of a link or payload [kg].
MAX_MASS = 1.0e9
#: Largest moment or product of inertia of a link or payload [kg m^2]: MAX_MASS at 1 km.
MAX_INERTIA = 1.0e15
#: Largest gravity component [m/s^2]: 100,000 g.
MAX_GRAVITY = 1.0e6


def _physical_memory() -> int:
    """This machine's physical memory [bytes], or 1 TiB where the platform does not say."""
    try:
        pages, size = os.sysconf("SC_PHYS_PAGES"), os.sysconf("SC_PAGE_SIZE")
    except (AttributeError, ValueError, OSError):  # not POSIX, or the name is unknown
        return 1 << 40
    return pages * size if pages > 0 and size > 0 else 1 << 40


#: The most memory the arrays of one call may need [bytes]: this machine's physical memory
#: (1 TiB where the platform does not say). A batch beyond it cannot be computed (a
#: broadcast view, ``np.broadcast_to(q, (2**31, 2**31, 6))``, costs nothing to make and
#: would need exabytes) and is refused, with its size, before any memory is spent.
MAX_RESULT_BYTES = _physical_memory()
#: Efforts below this fraction of the largest (or of 1) are round-off: shown as 0.
ROUND_OFF = 1.0e-12


def without_noise(values: Any) -> Any:
    """``values`` with round-off (below ``ROUND_OFF`` of the largest magnitude, or of 1) set
    to 0, and -0.0 made 0.0, for tables and plots: a joint gravity cannot load shows 0,
    not 8.2e-16."""
    arr = np.asarray(values, dtype=float)
    floor = ROUND_OFF * max(1.0, float(np.max(np.abs(arr), initial=0.0)))
    return np.where(np.abs(arr) <= floor, 0.0, arr) + 0.0
