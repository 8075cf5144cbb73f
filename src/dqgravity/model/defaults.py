"""Default pose arguments, one constant each (SI units; see ``docs/conventions.md``)."""

from __future__ import annotations

__all__ = ["DEFAULT_BASE_ORIENTATION", "DEFAULT_GRAVITY"]

#: Standard gravity in the world frame [m/s^2], pointing down the world z axis.
DEFAULT_GRAVITY: tuple[float, float, float] = (0.0, 0.0, -9.81)
#: ``world_from_base`` as a unit quaternion ``(w, x, y, z)``: the base upright.
DEFAULT_BASE_ORIENTATION: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)
