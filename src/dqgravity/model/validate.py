"""Checks at the public boundary: every bad argument raises :class:`InputError` naming it.

Kernels and the reference algorithm trust what these functions return.
"""

from __future__ import annotations

import math
import re
import warnings
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any, TypeAlias

import numpy as np
from numpy.typing import ArrayLike

from .._bounds import MAX_GRAVITY, MAX_RESULT_BYTES
from .._errors import DQGravityError, InputError, quoted, user_stacklevel
from .._typing import Array
from ..algebra.centroid import Centroid
from .configuration import ball_joint_names, check_quaternions, split_q
from .joint_types import JOINT_PRISMATIC
from .payload import Payload, payload_bodies, payload_centroids, payload_entries, payload_value

__all__ = [
    "UNIT_TOLERANCE",
    "JointLimitWarning",
    "Payload",
    "PayloadLike",
    "as_float_array",
    "check_base_orientation",
    "check_batch_size",
    "check_gravity",
    "check_motion",
    "check_q",
    "payload_bodies",
    "payload_centroids",
    "payload_entries",
    "payload_value",
    "quoted",
]

if TYPE_CHECKING:
    from .model import Model


#: A payload argument: ``{link_name: Centroid}`` or a list of centroids per link, or None.
PayloadLike: TypeAlias = (
    "Mapping[str, Centroid | list[Centroid] | tuple[Centroid, ...]] | Payload | None"
)

#: How far from 1 the norm of a base orientation quaternion may be (it is then normalised).
UNIT_TOLERANCE = 1e-6


#: Decimal notation in ASCII: what robot files, CSV files and the command line may use for a
#: number (``float()`` alone also takes full-width digits, no-break spaces and ``1_000``).
_ASCII_NUMBER = re.compile(
    r"[ \t\r\n]*[+-]?"
    r"(?:(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?|inf|infinity|nan)"
    r"[ \t\r\n]*",
    re.IGNORECASE,
)


def as_number(value: Any, what: str, error: type[DQGravityError] = InputError) -> float:
    """``value`` as a float, NaN refused, or ``error`` naming ``what``.

    Strings must be decimal notation in ASCII (``"1e-3"``, ``" 2.5 "``, ``"inf"``).
    """
    if isinstance(value, str) and not _ASCII_NUMBER.fullmatch(value):
        raise error(f"{what} must be a number in decimal notation, got {quoted(value)}")
    try:
        x = float(value)
    except (TypeError, ValueError, OverflowError):
        raise error(f"{what} must be a number, got {quoted(value)}") from None
    if math.isnan(x):
        raise error(f"{what} must be a number, got nan")
    return x


def as_float_array(value: ArrayLike, what: str) -> Array:
    """``value`` as a float64 array, or :class:`InputError` naming ``what``.

    Real numbers only: complex values (whose imaginary part a cast would drop), masked
    arrays (whose mask it would drop), strings and bytes are refused, not converted.
    """
    if type(value) is np.ndarray and value.dtype.kind in "fiub":
        return np.asarray(value, dtype=float)
    if isinstance(value, np.ma.MaskedArray):
        raise InputError(f"{what} is a masked array: pass the values to use (e.g. .filled())")
    if isinstance(value, (str, bytes)):
        raise InputError(f"{what} must be numbers, not the text {quoted(value)}")
    try:
        raw = np.asarray(value)
    except (TypeError, ValueError, OverflowError):
        raise InputError(f"{what} must be an array of numbers, got {quoted(value)}") from None
    kind = raw.dtype.kind
    if kind == "c":
        raise InputError(f"{what} is complex ({raw.dtype}); it must hold real numbers")
    if kind in "USV" or (kind == "O" and any(isinstance(x, (str, bytes)) for x in raw.flat)):
        raise InputError(f"{what} must be numbers, not text: {quoted(value)}")
    try:
        out: Array = np.asarray(raw, dtype=float)
    except (TypeError, ValueError, OverflowError):
        raise InputError(f"{what} must be an array of numbers, got {quoted(value)}") from None
    return out


def _check_finite(arr: Array, what: str) -> None:
    if not np.all(np.isfinite(arr)):
        bad = np.argwhere(~np.isfinite(arr))[0]
        where = f"[{', '.join(str(int(i)) for i in bad)}]" if arr.ndim else ""
        raise InputError(f"{what}{where} is {float(arr[tuple(bad)])!r}; all values must be finite")


def check_batch_size(shape: tuple[int, ...], per_config: int, what: str = "q") -> None:
    """Refuse (:class:`InputError`, with the sizes) a batch of configurations of ``shape``
    (..., n) whose arrays, ``per_config`` float64 values for each configuration, would need
    more than :data:`dqgravity._bounds.MAX_RESULT_BYTES`: before any memory is spent."""
    rows = math.prod(shape[:-1])  # Python integers: no overflow
    need = rows * max(per_config, 1) * 8
    if need > MAX_RESULT_BYTES:
        raise InputError(
            f"{what} of shape {shape} holds {rows:,} configurations, whose arrays would need "
            f"{need:,} bytes ({need / 2**30:,.4g} GiB), more than this machine's memory "
            f"({MAX_RESULT_BYTES:,} bytes): pass fewer configurations at a time"
        )


def check_q(
    model: Model,
    q: ArrayLike,
    *,
    limits: bool = False,
    per_config: int | None = None,
    what: str = "q",
    rates: bool = False,
) -> Array:
    """q as a float array of shape (..., nq), finite, each ball joint's quaternion unit
    (normalised; :mod:`dqgravity.model.configuration`); with ``limits``, warn
    (:class:`JointLimitWarning`) when it leaves the model's joint limits. With ``rates``,
    velocities or accelerations: shape (..., n), one entry a row, no quaternion.

    A batch whose arrays (``per_config`` float64 values a configuration, by default ``n``:
    the efforts) would not fit in memory is refused first (:func:`check_batch_size`), for
    an array before it is converted or read. ``what`` names the argument in errors (``qd``
    and ``qdd`` are checked the same way, with ``rates``).
    """
    n = model.n
    size = n if rates else n + len(model.ball_rows)
    per_config = n if per_config is None else per_config
    shape = getattr(q, "shape", None)
    if isinstance(q, np.ndarray) and q.ndim > 0:  # a view may be far bigger than its memory
        check_batch_size(q.shape, max(per_config, q.shape[-1]), what)
    arr = as_float_array(q, what)
    if arr.ndim > 0 and arr.shape != shape:
        check_batch_size(arr.shape, max(per_config, arr.shape[-1]), what)
    if arr.ndim == 0 or arr.shape[-1] != size:
        raise InputError(_shape_message(model, arr.shape, size, what))
    _check_finite(arr, what)
    if size != n:
        arr = check_quaternions(model, arr, what)
        if limits:
            warn_outside_limits(model, split_q(model, arr)[0])
    elif limits:
        warn_outside_limits(model, arr)
    return arr


def _shape_message(model: Model, shape: tuple[int, ...], size: int, what: str) -> str:
    """Why ``what`` of ``shape`` does not fit ``model``, with the layout it wants."""
    n = model.n
    if size == n:
        names = ", ".join(model.joint_names[:8]) + (", ..." if n > 8 else "")
        return (
            f"{what} has shape {shape}, expected (..., {n}) for model {model.name!r} "
            f"with {n} joints ({names})"
        )
    balls = ", ".join(quoted(b) for b in ball_joint_names(model)[:4])
    return (
        f"{what} has shape {shape}, expected (..., {size}) for model {model.name!r}: "
        f"{n} degrees of freedom, with a unit quaternion (w, x, y, z) in q for each ball "
        f"joint ({balls}) in the place of its three rows"
    )


class JointLimitWarning(UserWarning):
    """Joint positions outside the model's limits (a unit mistake, degrees for radians?)."""


def outside_limits(model: Model, q: Array) -> str:
    """A one-line description of the joints whose positions ``q`` (..., n) leave their
    limits, or ``""``."""
    n = model.n
    if n == 0 or q.size == 0:
        return ""
    flat = q.reshape(-1, n)
    low = flat < model.joint_lower
    high = flat > model.joint_upper
    bad = np.flatnonzero(np.any(low | high, axis=0))
    if len(bad) == 0:
        return ""
    parts = []
    for i in bad[:6]:
        column = flat[:, i]
        worst = column[
            np.argmax(np.maximum(model.joint_lower[i] - column, column - model.joint_upper[i]))
        ]
        parts.append(
            f"{quoted(model.joint_names[i], 40)} at {float(worst):.6g} outside "
            f"[{float(model.joint_lower[i]):.6g}, {float(model.joint_upper[i]):.6g}]"
        )
    more = f" and {len(bad) - 6} more" if len(bad) > 6 else ""
    degrees = float(np.max(np.abs(flat[:, bad]))) > 2 * math.pi and bool(
        np.all(model.joint_type[bad] != JOINT_PRISMATIC)
    )
    hint = "; degrees given for radians?" if degrees else ""
    return (
        f"q outside the joint limits of model {quoted(model.name, 40)}: "
        + "; ".join(parts)
        + more
        + hint
    )


def warn_outside_limits(model: Model, q: Array) -> None:
    """Warn (:class:`JointLimitWarning`) when ``q`` leaves the model's joint limits."""
    text = outside_limits(model, q)
    if text:
        warnings.warn(text, JointLimitWarning, stacklevel=user_stacklevel())


def check_gravity(gravity: ArrayLike) -> Array:
    """Gravity as a finite float array of shape (3,)."""
    arr = as_float_array(gravity, "gravity")
    if arr.shape != (3,):
        raise InputError(f"gravity must have shape (3,), got shape {arr.shape}: {gravity!r}")
    values = arr.tolist()  # three floats: cheaper than NumPy's reductions on a (3,) array
    if not all(map(math.isfinite, values)):
        _check_finite(arr, "gravity")
    if max(map(abs, values)) > MAX_GRAVITY:
        raise InputError(f"gravity {arr.tolist()} is beyond {MAX_GRAVITY:g} m/s^2")
    return arr


def check_base_orientation(base_orientation: ArrayLike) -> Array:
    """A unit quaternion (w, x, y, z); norms within ``UNIT_TOLERANCE`` of 1 are normalised."""
    arr = as_float_array(base_orientation, "base_orientation")
    if arr.shape != (4,):
        raise InputError(
            f"base_orientation must be a quaternion (w, x, y, z) of shape (4,), "
            f"got shape {arr.shape}: {base_orientation!r}"
        )
    norm = math.hypot(*arr.tolist())  # four floats: cheaper than NumPy's norm on a (4,) array
    if math.isnan(norm) or math.isinf(norm):
        _check_finite(arr, "base_orientation")  # raises for NaN or infinity, naming it
    if abs(norm - 1.0) > UNIT_TOLERANCE:
        raise InputError(
            f"base_orientation {arr.tolist()} is not a unit quaternion: its norm is {norm!r}, "
            f"and it must be within {UNIT_TOLERANCE:g} of 1"
        )
    return arr / norm


def check_motion(
    model: Model, q: ArrayLike, qd: ArrayLike, qdd: ArrayLike | None, *, per_config: int
) -> tuple[Array, Array, Array]:
    """Positions, velocities and accelerations checked as :func:`check_q` checks ``q``
    (each error names its argument) and broadcast to one batch: ``q`` (..., nq), ``qd`` and
    ``qdd`` (..., n) (a ball joint's velocity is its angular velocity in the child frame).

    ``qdd=None`` stands for zero accelerations. Shapes that do not broadcast are an
    :class:`InputError` naming all three; so is a broadcast batch beyond memory
    (``per_config`` float64 values a configuration).
    """
    arrays = [check_q(model, q, per_config=per_config)]
    arrays.append(check_q(model, qd, per_config=per_config, what="qd", rates=True))
    if qdd is not None:
        arrays.append(check_q(model, qdd, per_config=per_config, what="qdd", rates=True))
    try:
        batch = np.broadcast_shapes(*(a.shape[:-1] for a in arrays))
    except ValueError:
        given = ", ".join(
            f"{name} {a.shape}" for name, a in zip(("q", "qd", "qdd"), arrays, strict=False)
        )
        raise InputError(f"the shapes of {given} do not broadcast to one batch") from None
    shape = batch + (model.n,)
    check_batch_size(shape, per_config)
    if qdd is None:
        arrays.append(np.zeros(shape))
    qa, qda, qdda = (np.broadcast_to(a, batch + a.shape[-1:]) for a in arrays)
    return qa, qda, qdda
