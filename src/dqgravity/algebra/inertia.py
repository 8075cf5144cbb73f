"""Rotational inertia of rigid bodies: six numbers, their checks, and their moves.

A link's rotational inertia is stored as six numbers ``(ixx, ixy, ixz, iyy, iyz, izz)``
(URDF's order), the symmetric tensor

    I = [[ixx, ixy, ixz],
         [ixy, iyy, iyz],
         [ixz, iyz, izz]]

about the link's centre of mass, in the axes of the link frame. A link with mass and an
all-zero inertia is a point mass. Moving a body's inertia to another frame is the rotation
``R I R^T`` followed by the parallel-axis theorem ``I_o = I_c + m (|c|^2 E - c c^T)``;
:func:`inertia_about_origin` does both for every link of a model at once.

:class:`RigidBody` is a payload with an inertia: a point mass (:class:`Centroid`) for
gravity, a rigid body for the dynamics.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from .._errors import InputError
from .._typing import Array
from .centroid import Centroid
from .dual_quaternion import dqtranslation
from .quaternion import qto_matrix

__all__ = [
    "RigidBody",
    "inertia_about_origin",
    "inertia_matrix",
    "inertia_problem",
    "inertia_six",
    "inertia_turned",
]

#: Relative tolerance of the physical checks (round-off in files written to 6-9 digits).
INERTIA_TOLERANCE = 1e-6
#: Absolute tolerance [kg m^2]: a gram 30 micrometres off an axis; values below are noise.
INERTIA_NOISE = 1e-12

#: The order of the six numbers: the upper triangle row by row.
_ROWS = (0, 0, 0, 1, 1, 2)
_COLS = (0, 1, 2, 1, 2, 2)


def inertia_matrix(six: ArrayLike) -> Array:
    """The symmetric (..., 3, 3) tensor of ``(ixx, ixy, ixz, iyy, iyz, izz)`` (..., 6)."""
    s = np.asarray(six, dtype=float)
    out = np.empty(s.shape[:-1] + (3, 3))
    for k, (r, c) in enumerate(zip(_ROWS, _COLS, strict=True)):
        out[..., r, c] = s[..., k]
        out[..., c, r] = s[..., k]
    return out


def inertia_six(matrix: ArrayLike) -> Array:
    """The six numbers (..., 6) of a symmetric (..., 3, 3) tensor (its upper triangle)."""
    m = np.asarray(matrix, dtype=float)
    return np.stack([m[..., r, c] for r, c in zip(_ROWS, _COLS, strict=True)], axis=-1)


def inertia_turned(six: ArrayLike, r: ArrayLike) -> tuple[float, ...]:
    """The six numbers of ``R I R^T``: inertia ``six`` given in axes turned by the unit
    quaternion ``r`` (e.g. URDF's inertial ``rpy``), expressed in the unturned axes."""
    rot = qto_matrix(np.asarray(r, dtype=float))
    return tuple(float(x) for x in inertia_six(rot @ inertia_matrix(six) @ rot.T))


def inertia_problem(six: ArrayLike, mass: float = 0.0) -> str | None:
    """Why ``six`` is not the inertia of a physical body about its centre of mass, or None.

    A physical inertia is symmetric positive semi-definite, and its principal moments obey
    the triangle inequalities ``I1 + I2 >= I3`` (every body's mass lies at some distance
    from each axis). Both are tested to :data:`INERTIA_TOLERANCE` of the largest moment or
    :data:`INERTIA_NOISE`, whichever is larger.
    ``mass`` is the body's mass: a massless body must have no inertia.
    """
    s = np.asarray(six, dtype=float)
    if s.shape != (6,) or not np.all(np.isfinite(s)):
        return f"an inertia is six finite numbers (ixx, ixy, ixz, iyy, iyz, izz), got {six!r}"
    if not np.any(s):
        return None
    if mass == 0.0:
        return "a massless link has an inertia; give it a mass or drop the inertia"
    moments = np.linalg.eigvalsh(inertia_matrix(s))
    scale = float(np.max(np.abs(moments)))
    tol = max(INERTIA_TOLERANCE * scale, INERTIA_NOISE)
    if moments[0] < -tol:
        return (
            f"principal moments {_shown(moments)} include a negative one: not positive "
            "semi-definite"
        )
    if moments[0] + moments[1] < moments[2] - tol:
        return (
            f"principal moments {_shown(moments)} break the triangle inequality "
            f"I1 + I2 >= I3 ({moments[0] + moments[1]:.6g} < {moments[2]:.6g})"
        )
    return None


def _shown(moments: Any) -> str:
    return "(" + ", ".join(f"{float(x):.6g}" for x in moments) + ")"


def inertia_about_origin(placement: ArrayLike, centroid: ArrayLike, inertia: ArrayLike) -> Array:
    """Each link's inertia (..., 6) about the origin of the frame it is placed in.

    ``placement`` (..., 8) is ``frame_from_link`` (a unit dual quaternion), ``centroid``
    (..., 4) the compact centroid ``(m, m c)`` in the link frame and ``inertia`` (..., 6) the
    inertia about the centre of mass in link axes. Returns ``R I R^T + m (|c'|^2 E - c' c'^T)``
    with ``c'`` the centre of mass in the frame: the rotation, then the parallel-axis theorem.
    """
    b = np.asarray(placement, dtype=float)
    cen = np.asarray(centroid, dtype=float)
    rot = qto_matrix(b[..., :4])
    t = dqtranslation(b)
    m = cen[..., 0]
    first = np.einsum("...ij,...j->...i", rot, cen[..., 1:]) + m[..., None] * t  # m c'
    turned = rot @ inertia_matrix(inertia) @ np.swapaxes(rot, -1, -2)
    with np.errstate(divide="ignore", invalid="ignore"):
        c = np.where(m[..., None] > 0, first / np.where(m > 0, m, 1.0)[..., None], 0.0)
    shift = m[..., None, None] * (
        np.einsum("...i,...i->...", c, c)[..., None, None] * np.eye(3)
        - c[..., :, None] * c[..., None, :]
    )
    return inertia_six(turned + shift)


@dataclass(frozen=True, init=False)
class RigidBody:
    """A rigid body: ``mass`` [kg] at ``com`` [m] with ``inertia`` [kg m^2] about the com.

    ``com`` is in the frame of the link it is attached to; ``inertia`` is
    ``(ixx, ixy, ixz, iyy, iyz, izz)`` in that link's axes, about the centre of mass (all
    zero: a point mass). Gravity sees only its :attr:`centroid`; the dynamics see all of it.
    A value that is not a physical body raises :class:`~dqgravity.InputError`.

    >>> RigidBody(2.0, (0, 0, 0.1), (0.01, 0, 0, 0.01, 0, 0.02)).centroid
    Centroid(mass=2.0, com=(0.0, 0.0, 0.1))
    """

    mass: float
    com: tuple[float, float, float]
    inertia: tuple[float, float, float, float, float, float]

    def __init__(
        self,
        mass: float,
        com: Sequence[float] | ArrayLike = (0.0, 0.0, 0.0),
        inertia: Sequence[float] | ArrayLike = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
    ) -> None:
        point = Centroid(mass, com)  # the mass and com checks of a centroid
        if point.is_array:
            raise InputError("RigidBody takes numbers; for arrays use a Centroid")
        try:
            six = np.asarray(inertia, dtype=float)
        except (TypeError, ValueError):
            raise InputError(f"RigidBody inertia must be six numbers, got {inertia!r}") from None
        problem = inertia_problem(six.reshape(-1) if six.size == 6 else six, point.mass)
        if problem is not None:
            raise InputError(f"RigidBody inertia {inertia!r}: {problem}")
        set_ = object.__setattr__
        set_(self, "mass", point.mass)
        set_(self, "com", point.com)
        set_(self, "inertia", tuple(float(x) for x in six.reshape(-1)))

    @property
    def is_array(self) -> bool:
        """Always False: a rigid body holds numbers (see :attr:`Centroid.is_array`)."""
        return False

    @property
    def centroid(self) -> Centroid:
        """The body as a point mass (what gravity sees)."""
        return Centroid(self.mass, self.com)

    def as_compact(self) -> Array:
        """The centroid ``(m, m cx, m cy, m cz)``, as :meth:`Centroid.as_compact`."""
        return self.centroid.as_compact()

    def as_inertia(self) -> Array:
        """The six numbers of :attr:`inertia` as a float64 array."""
        return np.array(self.inertia, dtype=float)


def as_rigid_body(value: Any) -> RigidBody:
    """A :class:`RigidBody` of a :class:`Centroid` (a point mass) or of a rigid body."""
    if isinstance(value, RigidBody):
        return value
    return RigidBody(value.mass, value.com)
