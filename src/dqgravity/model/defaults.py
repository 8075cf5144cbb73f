"""Default pose arguments, one constant each (SI units; see ``docs/conventions.md``)."""

from __future__ import annotations

from typing import Any, Protocol

__all__ = ["DEFAULT_BASE_ORIENTATION", "DEFAULT_GRAVITY", "model_gravity"]

#: Standard gravity in the world frame [m/s^2], pointing down the world z axis.
DEFAULT_GRAVITY: tuple[float, float, float] = (0.0, 0.0, -9.81)
#: ``world_from_base`` as a unit quaternion ``(w, x, y, z)``: the base upright.
DEFAULT_BASE_ORIENTATION: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)


class _HasGravity(Protocol):
    @property
    def default_gravity(self) -> Any: ...


def model_gravity(model: _HasGravity, gravity: Any) -> Any:
    """``gravity`` as a call gave it, or the model's ``default_gravity`` when the call left
    the default: a robot file's own gravity (MJCF) is honoured unless overridden."""
    return model.default_gravity if gravity is DEFAULT_GRAVITY else gravity
