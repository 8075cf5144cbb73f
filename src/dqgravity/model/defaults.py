"""Default pose arguments, one constant each (SI units; see ``docs/conventions.md``)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, Protocol

__all__ = [
    "DEFAULT_BASE_ORIENTATION",
    "DEFAULT_GRAVITY",
    "MODEL_POSE",
    "POSE_KEYWORDS",
    "STILL_POSE",
    "model_gravity",
    "pose_arguments",
]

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


#: The pose keyword arguments of a call, in this order (``payload`` where the call has one).
POSE_KEYWORDS = ("gravity", "base_orientation", "payload")
#: Their defaults in the gravity calls (``gravity_torques``, ``passes``, ...).
STILL_POSE: tuple[Any, Any, Any] = (DEFAULT_GRAVITY, DEFAULT_BASE_ORIENTATION, None)
#: Their defaults in the dynamics calls: None, the model's own gravity and an upright base.
MODEL_POSE: tuple[Any, Any, Any] = (None, None, None)


def pose_arguments(
    name: str,
    pose: Mapping[str, Any],
    defaults: tuple[Any, Any, Any] = STILL_POSE,
    *,
    payload: bool = True,
) -> tuple[Any, Any, Any]:
    """``(gravity, base_orientation, payload)`` of the keyword arguments ``pose`` of the
    call ``name``, each its default where absent (``payload``: whether the call takes one).

    The public signatures, with these keywords and their defaults, are the front door's
    (:mod:`dqgravity.calls`); the layers below it take them as ``**pose`` and read them
    here, so that a keyword Python would refuse is refused here alike (``TypeError``).
    """
    known = _KEYWORDS if payload else _NO_PAYLOAD
    if not pose.keys() <= known:
        bad = next(k for k in pose if k not in known)
        raise TypeError(f"{name}() got an unexpected keyword argument {bad!r}")
    get = pose.get
    return get("gravity", defaults[0]), get("base_orientation", defaults[1]), get("payload")


_KEYWORDS = frozenset(POSE_KEYWORDS)
_NO_PAYLOAD = frozenset(POSE_KEYWORDS[:2])
