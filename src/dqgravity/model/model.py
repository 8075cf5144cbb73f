"""The immutable robot model: a kinematic tree stored as flat arrays.

Joints are numbered ``0 .. n-1`` in topological order (``joint_parent[i] < i``; ``-1`` is
the base). Only movable joints are numbered: links joined by fixed joints are folded into
the body of the nearest movable joint above them (centroid addition, eq. 19-21), yet stay
addressable by name through ``link_joint`` and ``link_placement``.

Frames: joint ``i``'s frame ``O_i`` is the frame of the link it moves, at the joint. The
neutral transform ``N_i = joint_neutral[i]`` maps ``O_i`` into the frame of the parent
joint (or the base frame ``O_0``) when ``q_i = 0``; the joint transform ``J_i(q_i)`` moves
along ``joint_axis[i]`` (a unit vector in ``O_i``), and ``B_i = N_i J_i`` (eq. 35).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

if TYPE_CHECKING:
    from ..algebra.centroid import Centroid
    from ..fast.compiled import CompiledGravity

__all__ = ["JOINT_HELICAL", "JOINT_PRISMATIC", "JOINT_REVOLUTE", "JOINT_TYPE_NAMES", "Model"]

Array = NDArray[np.float64]
IntArray = NDArray[np.int64]

#: ``joint_type`` codes.
JOINT_REVOLUTE = 0
JOINT_PRISMATIC = 1
JOINT_HELICAL = 2
JOINT_TYPE_NAMES = ("revolute", "prismatic", "helical")

PayloadLike = Mapping[str, "Centroid | list[Centroid] | tuple[Centroid, ...]"] | None


def _frozen(a: ArrayLike, dtype: Any) -> NDArray[Any]:
    out = np.array(a, dtype=dtype)  # always a private copy
    out.setflags(write=False)
    return out


@dataclass(frozen=True, eq=False)
class Model:
    """A robot: an immutable kinematic tree in topological order.

    Build one with :func:`dqgravity.load`, :class:`dqgravity.Builder` or
    :func:`dqgravity.from_dh`. All arrays are read-only; ``n`` is the number of movable
    joints (the length of ``q``) and ``L`` the number of links.

    Attributes
    ----------
    name : str
    joint_names : tuple[str, ...]
        Movable joints, shape (n,): the order of ``q`` and of every result.
    joint_kinds : tuple[str, ...]
        ``"revolute"``, ``"continuous"``, ``"prismatic"`` or ``"helical"`` per joint.
    joint_type : int64 (n,)
        ``JOINT_REVOLUTE`` (continuous included), ``JOINT_PRISMATIC`` or ``JOINT_HELICAL``.
    joint_parent : int64 (n,)
        Index of the parent joint, ``-1`` for the base; ``joint_parent[i] < i``.
    joint_axis : float64 (n, 3)
        Unit joint axis ``u_i`` in ``O_i``.
    joint_pitch : float64 (n,)
        Helical pitch [m/rad]: ``J_i`` rotates by ``q_i`` and translates ``pitch * q_i``.
    joint_neutral : float64 (n, 8)
        ``N_i``, ``parent_from_joint`` at ``q_i = 0`` as a dual quaternion (eq. 35).
    joint_lower, joint_upper : float64 (n,)
        Position limits [rad or m]; ``-inf``/``inf`` when unlimited.
    link_names : tuple[str, ...]
        Links in topological order, shape (L,); ``link_names[0]`` is the base link.
    link_parent : int64 (L,)
        Index of the parent link, ``-1`` for the base link.
    link_joint : int64 (L,)
        The movable joint whose body the link belongs to, ``-1`` for the base body.
    link_placement : float64 (L, 8)
        ``joint_from_link``: the link frame in the frame of ``link_joint`` (or the base).
    link_centroid : float64 (L, 4)
        Each link's own centroid ``(m, m cx, m cy, m cz)`` in the link frame.
    body_centroid : float64 (n, 4)
        ``C_i``: the centroid of every link rigidly moved by joint ``i``, in ``O_i``.
    base_centroid : float64 (4,)
        The centroid of the links fixed to the base, in the base frame ``O_0``.
    """

    name: str
    joint_names: tuple[str, ...]
    joint_kinds: tuple[str, ...]
    joint_type: IntArray
    joint_parent: IntArray
    joint_axis: Array
    joint_pitch: Array
    joint_neutral: Array
    joint_lower: Array
    joint_upper: Array
    link_names: tuple[str, ...]
    link_parent: IntArray
    link_joint: IntArray
    link_placement: Array
    link_centroid: Array
    body_centroid: Array = field(init=False)
    base_centroid: Array = field(init=False)
    _link_index: dict[str, int] = field(init=False, repr=False)
    _joint_index: dict[str, int] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        n = len(self.joint_names)
        n_links = len(self.link_names)
        set_ = object.__setattr__
        set_(self, "joint_type", _frozen(self.joint_type, np.int64).reshape(n))
        set_(self, "joint_parent", _frozen(self.joint_parent, np.int64).reshape(n))
        set_(self, "joint_axis", _frozen(self.joint_axis, float).reshape(n, 3))
        set_(self, "joint_pitch", _frozen(self.joint_pitch, float).reshape(n))
        set_(self, "joint_neutral", _frozen(self.joint_neutral, float).reshape(n, 8))
        set_(self, "joint_lower", _frozen(self.joint_lower, float).reshape(n))
        set_(self, "joint_upper", _frozen(self.joint_upper, float).reshape(n))
        set_(self, "link_parent", _frozen(self.link_parent, np.int64).reshape(n_links))
        set_(self, "link_joint", _frozen(self.link_joint, np.int64).reshape(n_links))
        set_(self, "link_placement", _frozen(self.link_placement, float).reshape(n_links, 8))
        set_(self, "link_centroid", _frozen(self.link_centroid, float).reshape(n_links, 4))
        if np.any(self.joint_parent >= np.arange(n)):
            raise AssertionError("joints are not in topological order")
        from ..algebra.centroid import centroid_transform

        # C_i = sum over the links of body i of joint_from_link C_link joint_from_link^{-*}
        moved = centroid_transform(self.link_placement, self.link_centroid)
        body = np.zeros((n + 1, 4))
        np.add.at(body, self.link_joint + 1, moved)
        set_(self, "base_centroid", _frozen(body[0], float))
        set_(self, "body_centroid", _frozen(body[1:], float))
        set_(self, "_link_index", {name: i for i, name in enumerate(self.link_names)})
        set_(self, "_joint_index", {name: i for i, name in enumerate(self.joint_names)})

    # -- sizes and look-ups ---------------------------------------------------------
    @property
    def n(self) -> int:
        """Number of movable joints: the length of ``q``."""
        return len(self.joint_names)

    @property
    def total_mass(self) -> float:
        """Mass of the whole robot [kg], base included."""
        return float(self.link_centroid[:, 0].sum())

    def link_index(self, name: str) -> int:
        """Index of a link in ``link_names``; :class:`InputError` naming it if unknown."""
        try:
            return self._link_index[name]
        except KeyError:
            from .._errors import InputError

            raise InputError(
                f"unknown link {name!r} in model {self.name!r}; links: "
                + _short_list(self.link_names)
            ) from None

    def joint_index(self, name: str) -> int:
        """Index of a movable joint in ``joint_names``; :class:`InputError` if unknown."""
        try:
            return self._joint_index[name]
        except KeyError:
            from .._errors import InputError

            raise InputError(
                f"unknown joint {name!r} in model {self.name!r}; movable joints: "
                + _short_list(self.joint_names)
            ) from None

    def __repr__(self) -> str:
        return f"Model({self.name!r}, joints={self.n}, links={len(self.link_names)})"

    # -- algorithms -------------------------------------------------------------------
    def gravity_torques(
        self,
        q: ArrayLike,
        *,
        gravity: ArrayLike = (0.0, 0.0, -9.81),
        base_orientation: ArrayLike = (1.0, 0.0, 0.0, 0.0),
        payload: PayloadLike = None,
    ) -> Array:
        """Joint efforts that hold the robot still against gravity, shape (..., n).

        ``tau_i = -(dual(A_i) x g_i) . u_i`` for a revolute joint [N m] (eq. 28),
        ``f_i = -direct(A_i) g_i . u_i`` for a prismatic joint [N] (eq. 29), and
        ``tau_i + pitch_i f_i`` for a helical joint. This is ``dV/dq`` for the
        gravitational potential energy ``V`` and equals Pinocchio's
        ``computeGeneralizedGravity`` (``rnea(q, 0, 0)``).

        Parameters
        ----------
        q : array (..., n)
            Joint positions [rad or m] in the order of ``joint_names``; any batch shape.
        gravity : array (3,)
            Gravitational acceleration in the world frame [m/s^2].
        base_orientation : array (4,)
            Unit quaternion ``(w, x, y, z)`` of the base frame in the world frame
            (``world_from_base``); its norm must be within 1e-6 of 1.
        payload : mapping or None
            ``{link_name: Centroid}`` (or a list of centroids per link), each com in that
            link's frame, added to the robot for this call.
        """
        # the compiled kernel, bound at the end of this module: an import statement here
        # would cost about a microsecond, more than the kernel itself on a 6-joint arm
        return _compiled.gravity_torques(self, q, gravity, base_orientation, payload)

    def centroids(
        self,
        q: ArrayLike,
        *,
        gravity: ArrayLike = (0.0, 0.0, -9.81),
        base_orientation: ArrayLike = (1.0, 0.0, 0.0, 0.0),
        payload: PayloadLike = None,
    ) -> Array:
        """Accumulated centroids ``A_i`` (eq. 32-33) in ``O_i``, shape (..., n, 4).

        Each row is ``(m, m cx, m cy, m cz)`` of the subtree moved by joint ``i``, payload
        included. ``gravity`` and ``base_orientation`` do not change the result; they are
        accepted so the same keyword arguments work for every call.
        """
        return _compiled.centroids(self, q, gravity, base_orientation, payload)

    def local_gravity(
        self,
        q: ArrayLike,
        *,
        gravity: ArrayLike = (0.0, 0.0, -9.81),
        base_orientation: ArrayLike = (1.0, 0.0, 0.0, 0.0),
        payload: PayloadLike = None,
    ) -> Array:
        """Gravity ``g_i = r_i^* g_{i-1} r_i`` (eq. 34) in each ``O_i``, shape (..., n, 3)."""
        return _compiled.local_gravity(self, q, gravity, base_orientation, payload)

    # -- compiled fast path ------------------------------------------------------------
    def compile(
        self,
        *,
        gravity: ArrayLike = (0.0, 0.0, -9.81),
        base_orientation: ArrayLike = (1.0, 0.0, 0.0, 0.0),
        payload: PayloadLike = None,
    ) -> CompiledGravity:
        """A callable ``kernel(q, out=None)`` for control loops; see :class:`CompiledGravity`.

        ``kernel.gravity``, ``kernel.base_orientation`` and ``kernel.payload`` (or
        ``kernel.set(...)``) change the pose arguments without compiling again; they are
        validated when set, and the call itself skips validation to stay fast.
        """
        from ..fast.compiled import CompiledGravity

        return CompiledGravity(
            self, gravity=gravity, base_orientation=base_orientation, payload=payload
        )

    # -- identification ----------------------------------------------------------------
    def gravity_regressor(
        self,
        q: ArrayLike,
        *,
        gravity: ArrayLike = (0.0, 0.0, -9.81),
        base_orientation: ArrayLike = (1.0, 0.0, 0.0, 0.0),
    ) -> Array:
        """Gravity regressor ``Y`` (..., n, 4 L): the efforts as a linear map of the centroids.

        ``gravity_torques(q) == gravity_regressor(q) @ centroid_parameters()``.

        The efforts of eq. 28-29 are linear in every link's compact centroid
        ``(m, m cx, m cy, m cz)`` (in that link's frame): column ``4 l + k`` is the effort
        per unit of component ``k`` of link ``link_names[l]``. Links fixed to the base give
        zero columns. Derived from the backward pass (eq. 32-33) in
        :mod:`dqgravity._regressor`; ``gravity`` and ``base_orientation`` as in
        :meth:`gravity_torques`.
        """
        from ..reference.regressor import gravity_regressor

        return gravity_regressor(self, q, gravity=gravity, base_orientation=base_orientation)

    def centroid_parameters(self) -> Array:
        """Every link's compact centroid ``(m, m cx, m cy, m cz)`` concatenated, shape (4 L,).

        In the order of ``link_names``, each in its link's frame: ``link_centroid.reshape(-1)``.
        """
        return np.array(self.link_centroid.reshape(-1))

    # -- engineering tools: derivatives, energy, centre of mass, envelopes --------------
    def gravity_jacobian(
        self,
        q: ArrayLike,
        *,
        gravity: ArrayLike = (0.0, 0.0, -9.81),
        base_orientation: ArrayLike = (1.0, 0.0, 0.0, 0.0),
        payload: PayloadLike = None,
    ) -> Array:
        """``d tau_i / d q_j``, shape (..., n, n), analytically from the recursion.

        Row ``i`` is the gradient of :meth:`gravity_torques` ``[i]``. Derived from the
        accumulated centroids (eq. 32-33) and gravity (eq. 34) of the same pass, not by
        finite differences (see :mod:`dqgravity._derivatives`); equals Pinocchio's
        ``computeGeneralizedGravityDerivatives``. Arguments as for :meth:`gravity_torques`.
        """
        from ..reference.derivatives import gravity_jacobian

        return gravity_jacobian(
            self, q, gravity=gravity, base_orientation=base_orientation, payload=payload
        )

    def potential_energy(
        self,
        q: ArrayLike,
        *,
        gravity: ArrayLike = (0.0, 0.0, -9.81),
        base_orientation: ArrayLike = (1.0, 0.0, 0.0, 0.0),
        payload: PayloadLike = None,
    ) -> Array:
        """Gravitational potential energy ``V = -sum m g . c`` [J], shape (...).

        ``c`` is each mass's position in the world frame, which is the base frame turned by
        ``base_orientation`` with the same origin: ``V = 0`` when the centre of mass is at
        the base origin. ``gravity_torques == dV/dq`` (paper eq. 1). Equals Pinocchio's
        ``computePotentialEnergy`` (which omits bodies fixed to the base).
        """
        from ..reference.energy import potential_energy

        return potential_energy(
            self, q, gravity=gravity, base_orientation=base_orientation, payload=payload
        )

    def center_of_mass(
        self,
        q: ArrayLike,
        *,
        gravity: ArrayLike = (0.0, 0.0, -9.81),
        base_orientation: ArrayLike = (1.0, 0.0, 0.0, 0.0),
        payload: PayloadLike = None,
    ) -> Array:
        """Centre of mass of the whole robot in the base frame ``O_0`` [m], shape (..., 3).

        The location ``dual(A_0) / direct(A_0)`` (eq. 17) of the robot's centroid
        ``A_0 = C_0 + sum_roots B_i A_i B_i^{-*}`` (eq. 33 at the base), payload included;
        the base origin for a massless robot. ``gravity`` and ``base_orientation`` do not
        change it. Equals Pinocchio's ``centerOfMass``.
        """
        from ..reference.energy import center_of_mass

        return center_of_mass(
            self, q, gravity=gravity, base_orientation=base_orientation, payload=payload
        )

    def torque_envelope(
        self,
        *,
        payload: PayloadLike = None,
        joint_limits: Any = None,
        n_samples: int = 2000,
        seed: int | None = None,
        gravity: ArrayLike = (0.0, 0.0, -9.81),
        base_orientation: ArrayLike = (1.0, 0.0, 0.0, 0.0),
    ) -> Any:
        """Peak holding effort of every joint over the joint ranges, for motor sizing.

        Returns a :class:`dqgravity.TorqueEnvelope` with ``max_abs`` (n,), the largest
        ``|tau_i|`` found, and ``argmax_q`` (n, n), row ``i`` the pose where joint ``i``'s
        peak occurs. Found by ``n_samples`` uniform random poses, then bounded gradient
        ascent from the best of them with :meth:`gravity_jacobian`; never below the best
        sample. ``joint_limits`` ((n, 2) or ``{joint: (lower, upper)}``) overrides the
        model's limits; see :func:`dqgravity.torque_envelope` for unlimited joints.
        """
        from ..analysis.envelope import torque_envelope

        return torque_envelope(
            self,
            payload=payload,
            joint_limits=joint_limits,
            n_samples=n_samples,
            seed=seed,
            gravity=gravity,
            base_orientation=base_orientation,
        )

    def torque_sweep(
        self,
        joint: str | int,
        *,
        points: int = 181,
        q: ArrayLike | None = None,
        joint_limits: Any = None,
        gravity: ArrayLike = (0.0, 0.0, -9.81),
        base_orientation: ArrayLike = (1.0, 0.0, 0.0, 0.0),
        payload: PayloadLike = None,
    ) -> Any:
        """Every joint's effort while ``joint`` sweeps its range, the others held at ``q``.

        Returns a :class:`dqgravity.TorqueSweep`; see :func:`dqgravity.torque_sweep`.
        """
        from ..analysis.envelope import torque_sweep

        return torque_sweep(
            self,
            joint,
            points=points,
            q=q,
            joint_limits=joint_limits,
            gravity=gravity,
            base_orientation=base_orientation,
            payload=payload,
        )


def _short_list(names: tuple[str, ...], limit: int = 12) -> str:
    shown = ", ".join(names[:limit])
    return shown + (f", ... ({len(names)} in all)" if len(names) > limit else "")


# The fast path needs Model, so it is imported once Model exists.
from ..fast import compiled as _compiled  # noqa: E402
