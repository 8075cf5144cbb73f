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

import difflib
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, ClassVar, NoReturn

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._bounds import MAX_GRAVITY
from .._errors import InputError, ModelError, quoted
from .._typing import Array, IntArray
from ..algebra.centroid import centroid_transform
from ..algebra.inertia import inertia_about_origin
from .actuators import check_actuators
from .configuration import ball_joint_names, ball_layout, q_names
from .couplings import check_couplings
from .defaults import DEFAULT_GRAVITY
from .joint_types import (
    JOINT_BALL,
    JOINT_HELICAL,
    JOINT_PRISMATIC,
    JOINT_REVOLUTE,
    JOINT_TYPE_NAMES,
)
from .loops import check_loops

__all__ = [
    "JOINT_BALL",
    "JOINT_HELICAL",
    "JOINT_PRISMATIC",
    "JOINT_REVOLUTE",
    "JOINT_TYPE_NAMES",
    "Model",
]


_IDENTITY = (1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)


def _frozen(a: ArrayLike, dtype: Any, shape: tuple[int, ...], what: str) -> NDArray[Any]:
    """A private read-only copy of field ``what`` with the given shape, or ModelError."""
    try:
        out = np.array(a, dtype=dtype)  # always a private copy
    except (TypeError, ValueError, OverflowError):
        raise ModelError(f"Model.{what} must be an array of numbers, got {a!r:.80}") from None
    if out.shape != shape:
        if out.size == int(np.prod(shape)) and out.ndim <= 1:
            out = out.reshape(shape)
        else:
            raise ModelError(f"Model.{what} has shape {out.shape}, expected {shape}")
    if out.dtype.kind == "f" and not np.all(np.isfinite(out)):
        if what not in ("joint_lower", "joint_upper") or np.any(np.isnan(out)):
            raise ModelError(f"Model.{what} holds non-finite values")
    out.setflags(write=False)
    return out


@dataclass(frozen=True, eq=False)
class Model:
    """A robot: an immutable kinematic tree in topological order.

    Build one with :func:`dqgravity.load`, :class:`dqgravity.Builder` or
    :func:`dqgravity.from_dh`. All arrays are read-only; ``n`` (also ``nv``) is the number
    of rows, the degrees of freedom: the length of every result and, without ball joints,
    of ``q``; ``nq`` is the length of ``q`` (a ball joint's three rows take one quaternion
    in it; see :mod:`dqgravity.model.configuration`), and ``L`` the number of links.
    """

    name: str
    """The robot's name."""
    joint_names: tuple[str, ...]
    """Movable joints, shape (n,): the order of every result (and of ``q`` without ball joints).
    A ball joint ``hip`` is the three rows ``hip:x``, ``hip:y``, ``hip:z``; a URDF planar joint
    ``base`` the rows ``base:t1``, ``base:t2``, ``base:theta``."""
    joint_kinds: tuple[str, ...]
    """``"revolute"``, ``"continuous"``, ``"prismatic"``, ``"helical"``, ``"ball"`` or
    ``"planar"`` per row."""
    joint_type: IntArray
    """int64 (n,): ``JOINT_REVOLUTE`` (continuous included), ``JOINT_PRISMATIC``,
    ``JOINT_HELICAL`` or ``JOINT_BALL`` (the three rows of a ball joint)."""
    joint_parent: IntArray
    """int64 (n,): index of the parent joint, ``-1`` for the base; ``joint_parent[i] < i``."""
    joint_axis: Array
    """float64 (n, 3): unit joint axis ``u_i`` in ``O_i``."""
    joint_pitch: Array
    """float64 (n,): helical pitch [m/rad]: ``J_i`` rotates by ``q_i`` and translates
    ``pitch * q_i``."""
    joint_neutral: Array
    """float64 (n, 8): ``N_i``, ``parent_from_joint`` at ``q_i = 0`` as a dual quaternion
    (eq. 35)."""
    joint_lower: Array
    """float64 (n,): lower position limits [rad or m]; ``-inf`` when unlimited."""
    joint_upper: Array
    """float64 (n,): upper position limits [rad or m]; ``inf`` when unlimited."""
    link_names: tuple[str, ...]
    """Links in topological order, shape (L,); ``link_names[0]`` is the base link."""
    link_parent: IntArray
    """int64 (L,): index of the parent link, ``-1`` for the base link."""
    link_joint: IntArray
    """int64 (L,): the movable joint whose body the link belongs to, ``-1`` for the base body."""
    link_placement: Array
    """float64 (L, 8): ``joint_from_link``: the link frame in the frame of ``link_joint`` (or
    the base)."""
    link_centroid: Array
    """float64 (L, 4): each link's own centroid ``(m, m cx, m cy, m cz)`` in the link frame."""
    default_gravity: Any = DEFAULT_GRAVITY
    """tuple (3,): gravity in the world frame [m/s^2] when a call passes none:
    ``(0, 0, -9.81)``, or what the robot file says (MJCF ``<option gravity>``; zero when gravity
    is disabled)."""
    source_file: str | None = None
    """The robot file the model was read from (URDF or MJCF), ``None`` for a model built in
    code; :meth:`dqgravity.Calibration.write_urdf` edits a copy of it."""
    floating_base: str | None = None
    """The joint that lets the base float, when the robot file has one: a URDF ``floating``
    joint at the root or an MJCF ``free`` joint. The loader drops it and makes its child link
    the base; gravity then reaches the robot through ``base_orientation``. ``None`` for a base
    fixed in the world."""
    link_inertia: Any = None
    """float64 (L, 6): each link's rotational inertia ``(ixx, ixy, ixz, iyy, iyz, izz)``
    [kg m^2] about its centre of mass, in the link frame's axes (what URDF's ``<inertia>``
    holds once its ``rpy`` is applied). All zero for a point mass, the default."""
    joint_armature: Any = None
    """float64 (n,): rotor inertia reflected through the gear [kg m^2 or kg]: the dynamics add
    ``joint_armature[i] * qdd[i]`` to joint ``i``'s effort (MJCF ``armature``; zero from URDF
    and the default)."""
    couplings: tuple[Any, ...] = ()
    """tuple of Coupling: joints whose position follows another's, as the robot file says (URDF
    ``<mimic>``, MJCF ``<equality joint>``; :mod:`dqgravity.model.couplings`). The model itself
    is the open tree, every joint its own coordinate; ``dqgravity.load(path, couplings=True)``
    gives the coupled mechanism."""
    actuators: tuple[Any, ...] = ()
    """tuple of Actuator: the motors and their transmissions to the joints, as the robot file
    says (MJCF ``<actuator>``; :mod:`dqgravity.model.actuators`); see
    :func:`dqgravity.actuator_efforts`."""
    loops: tuple[Any, ...] = ()
    """tuple of Loop: links the robot file joins outside the tree (MJCF ``<equality connect>``
    and ``weld``; :mod:`dqgravity.model.loops`). The model is their open tree;
    ``dqgravity.load(path, couplings=True)`` gives the closed mechanism."""
    body_centroid: Array = field(init=False)
    """float64 (n, 4): ``C_i``: the centroid of every link rigidly moved by joint ``i``, in
    ``O_i``."""
    base_centroid: Array = field(init=False)
    """float64 (4,): the centroid of the links fixed to the base, in the base frame ``O_0``."""
    body_inertia: Array = field(init=False)
    """float64 (n, 6): the rotational inertia of body ``i`` (the links of ``C_i``) about the
    origin of ``O_i``, in ``O_i`` axes: each link's turned into ``O_i`` and moved by the
    parallel-axis theorem (:func:`dqgravity.algebra.inertia.inertia_about_origin`)."""
    base_inertia: Array = field(init=False)
    """float64 (6,): the same for the links fixed to the base, about the origin of ``O_0``."""
    ball_rows: IntArray = field(init=False)
    """int64 (b,): the first row of each ball joint."""
    q_angle_columns: IntArray = field(init=False)
    """int64 (n,): the entry of ``q`` each row reads, ``-1`` for the rows of a ball joint."""
    q_quaternion_columns: IntArray = field(init=False)
    """int64 (b,): where each ball joint's quaternion ``(w, x, y, z)`` starts in ``q``."""
    _link_index: dict[str, int] = field(init=False, repr=False)
    _joint_index: dict[str, int] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        n = len(self.joint_names)
        n_links = len(self.link_names)
        set_ = object.__setattr__
        if n_links == 0:
            raise ModelError("Model.link_names is empty; a model has at least its base link")
        if self.link_inertia is None:
            set_(self, "link_inertia", np.zeros((n_links, 6)))
        if self.joint_armature is None:
            set_(self, "joint_armature", np.zeros(n))
        for name, dtype, shape in (
            ("joint_type", np.int64, (n,)),
            ("joint_parent", np.int64, (n,)),
            ("joint_axis", float, (n, 3)),
            ("joint_pitch", float, (n,)),
            ("joint_neutral", float, (n, 8)),
            ("joint_lower", float, (n,)),
            ("joint_upper", float, (n,)),
            ("link_parent", np.int64, (n_links,)),
            ("link_joint", np.int64, (n_links,)),
            ("link_placement", float, (n_links, 8)),
            ("link_centroid", float, (n_links, 4)),
            ("link_inertia", float, (n_links, 6)),
            ("joint_armature", float, (n,)),
        ):
            set_(self, name, _frozen(getattr(self, name), dtype, shape, name))
        self._check_topology(n, n_links)
        for name, value in zip(
            ("ball_rows", "q_angle_columns", "q_quaternion_columns"),
            ball_layout(self.joint_type, self.joint_parent, self.joint_axis, self.joint_neutral),
            strict=False,
        ):
            value.setflags(write=False)
            set_(self, name, value)
        if self.couplings:
            set_(self, "couplings", tuple(self.couplings))
            check_couplings(self.joint_names, self.couplings)
        if self.actuators:
            set_(self, "actuators", tuple(self.actuators))
            check_actuators(self.joint_names, self.actuators)
        if self.loops:
            set_(self, "loops", tuple(self.loops))
            check_loops(self.link_names, self.joint_names, self.loops)
        g = _frozen(self.default_gravity, float, (3,), "default_gravity")
        if float(np.max(np.abs(g))) > MAX_GRAVITY:
            raise ModelError(f"Model.default_gravity {g.tolist()} is beyond {MAX_GRAVITY:g} m/s^2")
        # the standard value stays the DEFAULT_GRAVITY object, which the fast paths know
        standard = g.tolist() == list(DEFAULT_GRAVITY)
        set_(self, "default_gravity", DEFAULT_GRAVITY if standard else tuple(g.tolist()))
        # C_i = sum over the links of body i of joint_from_link C_link joint_from_link^{-*}
        moved = centroid_transform(self.link_placement, self.link_centroid)
        body = np.zeros((n + 1, 4))
        np.add.at(body, self.link_joint + 1, moved)
        set_(self, "base_centroid", _frozen(body[0], float, (4,), "base_centroid"))
        set_(self, "body_centroid", _frozen(body[1:], float, (n, 4), "body_centroid"))
        inertia = np.zeros((n + 1, 6))
        turned = inertia_about_origin(self.link_placement, self.link_centroid, self.link_inertia)
        np.add.at(inertia, self.link_joint + 1, turned)
        set_(self, "base_inertia", _frozen(inertia[0], float, (6,), "base_inertia"))
        set_(self, "body_inertia", _frozen(inertia[1:], float, (n, 6), "body_inertia"))
        set_(self, "_link_index", {name: i for i, name in enumerate(self.link_names)})
        set_(self, "_joint_index", {name: i for i, name in enumerate(self.joint_names)})

    def _check_topology(self, n: int, n_links: int) -> None:
        """Names, codes and indices consistent with a tree in topological order."""
        if len(self.joint_kinds) != n:
            raise ModelError(f"Model.joint_kinds has {len(self.joint_kinds)} entries, expected {n}")
        for field_name, names in (
            ("joint_names", self.joint_names),
            ("link_names", self.link_names),
        ):
            if len(set(names)) != len(names):
                raise ModelError(f"Model.{field_name} holds a name twice")
        bad = np.flatnonzero(
            ~np.isin(self.joint_type, (JOINT_REVOLUTE, JOINT_PRISMATIC, JOINT_HELICAL, JOINT_BALL))
        )
        if len(bad):
            i = int(bad[0])
            raise ModelError(
                f"Model.joint_type[{i}] is {int(self.joint_type[i])}; expected one of "
                f"0, 1, 2, 3 ({', '.join(JOINT_TYPE_NAMES)})"
            )
        for field_name, parent in (
            ("joint_parent", self.joint_parent),
            ("link_parent", self.link_parent),
        ):
            bad = np.flatnonzero((parent >= np.arange(len(parent))) | (parent < -1))
            if len(bad):
                i = int(bad[0])
                raise ModelError(
                    f"Model.{field_name}[{i}] is {int(parent[i])}: not in topological order "
                    f"(every parent index must be -1 or below its own index {i})"
                )
        bad = np.flatnonzero((self.link_joint < -1) | (self.link_joint >= n))
        if len(bad):
            i = int(bad[0])
            raise ModelError(
                f"Model.link_joint[{i}] is {int(self.link_joint[i])}; expected -1 .. {n - 1}"
            )
        norms = np.linalg.norm(self.joint_axis, axis=1)
        bad = np.flatnonzero(np.abs(norms - 1.0) > 1e-9)
        if len(bad):
            i = int(bad[0])
            raise ModelError(
                f"Model.joint_axis[{i}] has norm {float(norms[i])!r}; it must be a unit vector"
            )

    # -- sizes and look-ups ---------------------------------------------------------
    @property
    def n(self) -> int:
        """Number of rows (degrees of freedom): the length of every result, and of ``q``
        unless the model has ball joints (then see :attr:`nq`)."""
        return len(self.joint_names)

    @property
    def nv(self) -> int:
        """Number of degrees of freedom, ``n``: the length of efforts (and ``qd``)."""
        return len(self.joint_names)

    @property
    def nq(self) -> int:
        """The length of ``q``: ``nv`` plus one for each ball joint (four entries, a unit
        quaternion, in the place of its three rows)."""
        return len(self.joint_names) + len(self.ball_rows)

    @property
    def q_names(self) -> tuple[str, ...]:
        """A name for each entry of ``q`` (nq,): the row's, or ``name:qw`` .. ``name:qz`` for
        a ball joint's quaternion (:mod:`dqgravity.model.configuration`)."""
        return q_names(self)

    @property
    def ball_joints(self) -> tuple[str, ...]:
        """The names of the ball joints, each three rows ``name:x``, ``name:y``, ``name:z``."""
        return ball_joint_names(self)

    @property
    def total_mass(self) -> float:
        """Mass of the whole robot [kg], base included."""
        return float(self.link_centroid[:, 0].sum())

    def link_index(self, name: str) -> int:
        """Index of a link in ``link_names``; :class:`InputError` naming it if unknown."""
        index = self._link_index.get(name)
        return _unknown(self, "link", name, self.link_names) if index is None else index

    def joint_index(self, name: str) -> int:
        """Index of a movable joint in ``joint_names``; :class:`InputError` if unknown."""
        index = self._joint_index.get(name)
        return _unknown(self, "joint", name, self.joint_names) if index is None else index

    def __repr__(self) -> str:
        if len(self.ball_rows):
            return (
                f"Model({self.name!r}, joints={self.n}, nq={self.nq}, links={len(self.link_names)})"
            )
        return f"Model({self.name!r}, joints={self.n}, links={len(self.link_names)})"

    def inertial_parameters(self) -> Array:
        """Every link's ten inertial parameters concatenated, shape (10 L,).

        Per link, in the order of ``link_names`` and in its link frame:
        ``(m, m cx, m cy, m cz, Ixx, Ixy, Iyy, Ixz, Iyz, Izz)``, the inertia taken about the
        link frame's origin (Pinocchio's ``dynamicParameters`` order). These are the columns
        of :func:`dqgravity.dynamics_regressor`; the first four of each link are
        :meth:`centroid_parameters`.
        """
        about = inertia_about_origin(
            np.tile(_IDENTITY, (len(self.link_names), 1)), self.link_centroid, self.link_inertia
        )
        # (ixx, ixy, ixz, iyy, iyz, izz) -> (Ixx, Ixy, Iyy, Ixz, Iyz, Izz)
        out = np.concatenate([self.link_centroid, about[:, [0, 1, 3, 2, 4, 5]]], axis=1)
        return out.reshape(-1)

    def centroid_parameters(self) -> Array:
        """Every link's compact centroid ``(m, m cx, m cy, m cz)`` concatenated, shape (4 L,).

        In the order of ``link_names``, each in its link's frame: ``link_centroid.reshape(-1)``.
        """
        return np.array(self.link_centroid.reshape(-1))

    # -- the calls: each is the free function of the same name in dqgravity.calls,
    #    ``f(model, ...)``, attached to the class there (as MuJoCo's mj_* calls take the
    #    model first). The implementation and its documentation live in that function; the
    #    model itself imports no algorithm.
    plan: ClassVar[NDArray[np.float64]]
    """The compiled kernels' plan, made on first use (:func:`dqgravity.fast.plan.make_plan`)."""
    levels: ClassVar[Any]
    """The depth levels of the array-API passes (:func:`dqgravity.arrays.levels.make_levels`)."""
    default_kernel: ClassVar[Any]
    """``compile()`` with the default pose arguments (:func:`dqgravity.calls.default_kernel`)."""
    gravity_torques: ClassVar[Callable[..., Array]]
    centroids: ClassVar[Callable[..., Array]]
    local_gravity: ClassVar[Callable[..., Array]]
    compile: ClassVar[Callable[..., Any]]
    gravity_regressor: ClassVar[Callable[..., Array]]
    gravity_jacobian: ClassVar[Callable[..., Array]]
    potential_energy: ClassVar[Callable[..., Array]]
    center_of_mass: ClassVar[Callable[..., Array]]
    torque_envelope: ClassVar[Callable[..., Any]]
    torque_sweep: ClassVar[Callable[..., Any]]
    inverse_dynamics: ClassVar[Callable[..., Array]]
    nonlinear_effects: ClassVar[Callable[..., Array]]
    mass_matrix: ClassVar[Callable[..., Array]]
    dynamics_regressor: ClassVar[Callable[..., Array]]


def _unknown(model: Model, kind: str, name: str, names: tuple[str, ...]) -> NoReturn:
    what = "links" if kind == "link" else "movable joints"
    close = difflib.get_close_matches(str(name), names, n=1)
    hint = f" (did you mean {close[0]!r}?)" if close else ""
    raise InputError(
        f"unknown {kind} {quoted(name)} in model {model.name!r}{hint}; {what}: "
        + _short_list(names)
    )


def _short_list(names: tuple[str, ...], limit: int = 12) -> str:
    shown = ", ".join(names[:limit])
    return shown + (f", ... ({len(names)} in all)" if len(names) > limit else "")
