"""Centroids as dual quaternions (paper section III-A, proposition 1).

A centroid of mass ``m`` at ``c`` is ``C = m + eps m c`` (eq. 15). As a full dual
quaternion it is the array ``(m, 0, 0, 0, 0, m cx, m cy, m cz)`` of shape (..., 8); the
library mostly stores the four numbers that are not always zero, ``(m, m cx, m cy, m cz)``
of shape (..., 4), called the *compact* form. Centroids in one frame add (eq. 19-21) and a
rigid transformation ``B`` moves them as ``B C B^{-*}`` (eq. 24), which leaves the mass
unchanged.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from .._bounds import MAX_LENGTH, MAX_MASS
from .._dispatch import check_centroid_arrays, is_foreign, namespace
from .._errors import InputError
from .._typing import Array
from .dual_quaternion import dqconj_neg_dual, dqmul

__all__ = [
    "Centroid",
    "centroid_compact",
    "centroid_dq",
    "centroid_location",
    "centroid_mass",
    "centroid_transform",
]


def centroid_dq(mass: ArrayLike, com: ArrayLike) -> Array:
    """Dual quaternion ``C = m + eps m c`` (..., 8) of masses (...) at points ``com`` (..., 3)."""
    m = np.asarray(mass, dtype=float)
    c = np.asarray(com, dtype=float)
    m, _ = np.broadcast_arrays(m[..., None], c)
    m = m[..., 0]
    zeros = np.zeros(m.shape + (3,))
    return np.concatenate([m[..., None], zeros, np.zeros(m.shape + (1,)), m[..., None] * c], -1)


def centroid_compact(c_dq: ArrayLike) -> Array:
    """Compact form ``(m, m cx, m cy, m cz)`` (..., 4) of a centroid dual quaternion (..., 8)."""
    c_dq = np.asarray(c_dq, dtype=float)
    return np.concatenate([c_dq[..., :1], c_dq[..., 5:]], axis=-1)


def _as_dq(compact: Array) -> Array:
    zeros = np.zeros(compact.shape[:-1] + (4,))
    out = np.concatenate([compact[..., :1], zeros, compact[..., 1:]], axis=-1)
    return out


def centroid_mass(c: ArrayLike) -> Array:
    """Mass ``m = direct(C)`` (eq. 16) of centroids in compact (..., 4) or full (..., 8) form."""
    out: Array = np.array(np.asarray(c, dtype=float)[..., 0])
    return out


def centroid_location(c: ArrayLike) -> Array:
    """Location ``c = dual(C) / direct(C)`` (eq. 17), shape (..., 3).

    Accepts the compact (..., 4) or full (..., 8) form. A centroid of zero mass has no
    location; the origin of its frame is returned for it instead of dividing by zero.
    """
    c = np.asarray(c, dtype=float)
    m = c[..., 0]
    moment = c[..., 1:] if c.shape[-1] == 4 else c[..., 5:]
    safe = np.where(m == 0.0, 1.0, m)
    return np.where((m == 0.0)[..., None], 0.0, moment / safe[..., None])


def centroid_transform(b: ArrayLike, c: ArrayLike) -> Array:
    """Centroid moved by the rigid transformation ``B``: ``B C B^{-*}`` (eq. 24).

    ``c`` may be compact (..., 4) or full (..., 8); the result has the same form. ``B``
    (..., 8) maps the centroid's frame into the target frame (``target_from_source``).
    """
    c = np.asarray(c, dtype=float)
    full = c if c.shape[-1] == 8 else _as_dq(c)
    out = dqmul(dqmul(b, full), dqconj_neg_dual(b))
    return out if c.shape[-1] == 8 else centroid_compact(out)


def _finite_float(value: Any, what: str) -> float:
    # float() would take "1" and True as 1.0: text and truth values are not masses or lengths
    if isinstance(value, (str, bytes, bool, np.bool_)) or (
        isinstance(value, np.ndarray) and value.dtype.kind in "bSU"
    ):
        raise InputError(
            f"{what} must be a number, got {value!r:.80} (a {type(value).__name__}; give an "
            "int, a float or a NumPy number)"
        )
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise InputError(f"{what} must be a number, got {value!r}") from None
    if not math.isfinite(x):
        raise InputError(f"{what} must be finite, got {x!r}")
    return x


@dataclass(frozen=True)
class Centroid:
    """A point mass: ``mass`` [kg] at ``com`` [m], ``C = m + eps m c`` (eq. 15).

    ``com`` is expressed in the frame of the link the centroid is attached to. The mass
    must be finite and non-negative and ``com`` a finite 3-vector; anything else raises
    :class:`~dqgravity.InputError`.

    Given as arrays of JAX, PyTorch or another array API library (``mass`` shape (),
    ``com`` shape (3,)), the fields stay arrays of that library (:attr:`is_array`), so
    that a payload is a differentiable input of the array-API calls; the value checks
    are then skipped while the arrays are traced (see :mod:`dqgravity.arrays.checks`).

    >>> Centroid(2.0, (0, 0, 0.1)).as_compact()
    array([2. , 0. , 0. , 0.2])
    """

    mass: float
    com: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __init__(self, mass: float, com: Sequence[float] | ArrayLike = (0.0, 0.0, 0.0)) -> None:
        if is_foreign(mass) or is_foreign(com):
            self._set_arrays(mass, com)
            return
        m = _finite_float(mass, "centroid mass")
        if m < 0:
            raise InputError(f"centroid mass must be >= 0, got {m!r}")
        if m > MAX_MASS:
            raise InputError(f"centroid mass {m!r} kg is beyond {MAX_MASS:g} kg")
        arr = np.asarray(com, dtype=object)
        if arr.shape != (3,):
            raise InputError(f"centroid com must have shape (3,), got shape {arr.shape}: {com!r}")
        c = tuple(_finite_float(v, f"centroid com[{i}]") for i, v in enumerate(arr))
        if max(abs(x) for x in c) > MAX_LENGTH:
            raise InputError(f"centroid com {list(c)} is beyond {MAX_LENGTH:g} m")
        object.__setattr__(self, "mass", m)
        object.__setattr__(self, "com", c)

    def _set_arrays(self, mass: Any, com: Any) -> None:
        """Keep ``mass`` () and ``com`` (3,) as arrays of their library, checked."""
        xp = namespace(mass, com)
        like = mass if is_foreign(mass) else com
        dtype = like.dtype if xp.isdtype(like.dtype, "real floating") else None
        device = getattr(like, "device", None)
        m = mass if is_foreign(mass) else xp.asarray(float(mass), dtype=dtype, device=device)
        if is_foreign(com):
            c = com
        else:
            c = xp.asarray(np.asarray(com, dtype=float), dtype=m.dtype, device=device)
        check_centroid_arrays(xp, m, c)
        object.__setattr__(self, "mass", m)
        object.__setattr__(self, "com", c)

    @property
    def is_array(self) -> bool:
        """True when ``mass`` and ``com`` are arrays of another library than NumPy."""
        return type(self.mass) is not float

    def as_compact(self) -> Array:
        """``(m, m cx, m cy, m cz)``, shape (4,) (an array of the fields' library when
        :attr:`is_array`)."""
        if self.is_array:
            xp = namespace(self.mass, self.com)
            mass: Any = self.mass
            out: Array = xp.concat([xp.reshape(mass, (1,)), mass * self.com])
            return out
        return np.array([self.mass, *(self.mass * np.asarray(self.com))])

    def as_dual_quaternion(self) -> Array:
        """``m + eps m c`` as a dual quaternion, shape (8,)."""
        if self.is_array:
            xp = namespace(self.mass, self.com)
            m = xp.reshape(self.mass, (1,))
            zeros = xp.zeros((4,), dtype=m.dtype, device=getattr(m, "device", None))
            out: Array = xp.concat([m, zeros, m * self.com])
            return out
        return centroid_dq(self.mass, self.com)

    @classmethod
    def from_compact(cls, c: ArrayLike) -> Centroid:
        """The centroid of a compact ``(m, m cx, m cy, m cz)`` array (zero mass: com at origin)."""
        c = np.asarray(c, dtype=float)
        return cls(float(c[0]), centroid_location(c))

    def __add__(self, other: object) -> Centroid:
        """Merge two centroids in the same frame (eq. 19-20)."""
        if not isinstance(other, Centroid):
            return NotImplemented
        if self.is_array or other.is_array:
            a, b = self.as_compact(), other.as_compact()
            xp = namespace(a, b)
            total = a + b
            m = total[0]
            safe = xp.where(m == 0.0, xp.ones_like(m), m)
            return Centroid(m, xp.where(m == 0.0, xp.zeros_like(total[1:]), total[1:] / safe))
        return Centroid.from_compact(self.as_compact() + other.as_compact())
