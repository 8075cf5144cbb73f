"""Robots from Denavit-Hartenberg tables: :func:`from_dh`.

A row ``(d, theta, a, alpha)`` is one joint and the link it moves. Two conventions:

``"standard"`` (Denavit-Hartenberg as in Spong's and Corke's books)
    ``T_i = Rz(theta_i + q_i) Tz(d_i) Tx(a_i) Rx(alpha_i)`` maps frame ``i`` into frame
    ``i-1``. Joint ``i`` turns about (revolute) or slides along (prismatic, ``d_i + q_i``)
    the z axis of frame ``i-1``, at the start of the row, so the joint frame ``O_i`` is
    frame ``i-1`` moved by ``q_i``, and frame ``i`` sits at the far end of link ``i``.
    This is the paper's equation (37) read one row later: ``B_i = N_i J_i`` (eq. 35) with
    ``N_1 = 1`` and ``N_{i+1} = Rz(theta_i) Tz(d_i) Tx(a_i) Rx(alpha_i)``.

``"modified"`` (Craig's book)
    ``T_i = Rx(alpha_{i-1}) Tx(a_{i-1}) Rz(theta_i + q_i) Tz(d_i)``: row ``i`` holds
    ``a_{i-1}`` and ``alpha_{i-1}`` under the keys ``a`` and ``alpha``, as Craig's tables
    print them. Joint ``i`` acts about/along the z axis of frame ``i``, at the end of the
    row, so frame ``i`` is the joint frame ``O_i`` itself.

In both, ``com`` is the centre of mass of link ``i`` in frame ``i``, the frame the row
produces (the convention of Corke's ``link.r``), the optional inertia columns ``ixx``,
``ixy``, ``ixz``, ``iyy``, ``iyz``, ``izz`` are link ``i``'s rotational inertia about that
centre of mass in frame ``i``'s axes (Corke's ``link.I``), and the model has the links ``base``
(frame 0) and one link per row (frame ``i``, named ``link{i}`` unless the row says
otherwise). The standard convention needs one more, massless link per row for the joint
frame ``O_i``, named ``{joint}_frame``: it coincides with frame ``i-1`` at ``q_i = 0``
and moves with link ``i``. A tool frame beyond the last row is a ``Builder`` matter (or a
last row whose ``mass`` carries the tool in the standard convention).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from functools import partial
from typing import Any

from .._bounds import MAX_INERTIA
from .._errors import ModelError
from ..model.builder import Builder, transform_from_xyz_quat
from ..model.model import Model

__all__ = ["DH_CONVENTIONS", "DH_INERTIA_KEYS", "DH_KEYS", "from_dh"]

#: Accepted values of ``convention``.
DH_CONVENTIONS = ("standard", "modified")
_REQUIRED = ("d", "theta", "a", "alpha", "mass", "com")
#: The inertia columns, in the order of :meth:`dqgravity.Builder.add_link`'s ``inertia``.
DH_INERTIA_KEYS = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")
_OPTIONAL = ("joint", "name", "link", "lower", "upper", *DH_INERTIA_KEYS, "armature")
#: Keys a row may have: the required ones first.
DH_KEYS = _REQUIRED + _OPTIONAL
_DH_JOINTS = ("revolute", "prismatic")


def from_dh(
    rows: Sequence[Mapping[str, Any]],
    convention: str = "standard",
    *,
    name: str = "dh",
) -> Model:
    """A serial robot from a Denavit-Hartenberg table.

    Parameters
    ----------
    rows : sequence of mappings
        One mapping per joint, base to tip, with the keys

        - ``d`` [m], ``theta`` [rad], ``a`` [m], ``alpha`` [rad]: the row's parameters;
          the joint variable adds to ``theta`` (revolute) or to ``d`` (prismatic);
        - ``mass`` [kg] and ``com`` (3,) [m]: link ``i``'s centroid ``C_i = m + eps m c``
          (eq. 15), ``com`` in frame ``i``, the frame the row produces;
        - optional ``joint``: ``"revolute"`` (default) or ``"prismatic"``;
        - optional ``name`` (joint name, default ``joint{i}``) and ``link`` (link name,
          default ``link{i}``), ``i`` counted from 1;
        - optional ``lower`` and ``upper``: position limits [rad or m];
        - optional ``ixx``, ``ixy``, ``ixz``, ``iyy``, ``iyz``, ``izz`` [kg m^2]: link
          ``i``'s rotational inertia about its centre of mass, in frame ``i``'s axes; an
          absent column is 0 (the three moments alone give a diagonal inertia), a row
          without any is a point mass. Values no rigid body has (not positive
          semi-definite, breaking ``I1 + I2 >= I3``, on a massless link) are kept as
          given, as a robot file's are, and listed by ``dqgravity info``
          (:func:`dqgravity.analysis.diagnostics.unphysical_inertias`);
        - optional ``armature`` [kg m^2 or kg]: the rotor inertia reflected through the
          gear (``Jm G^2`` in Corke's terms), added as ``armature * qdd`` by the dynamics.
    convention : {"standard", "modified"}
        Which transform a row stands for; see the module documentation for the frames.
    name : str
        The model's name.

    Returns
    -------
    Model
        ``n = len(rows)`` joints; links ``base``, then per row (standard convention)
        ``{joint}_frame`` and ``{link}``, or (modified) ``{link}``.

    Raises
    ------
    ModelError
        For an unknown convention, an empty table, and a row with a missing or unknown
        key, a non-finite or non-numeric value, a negative mass or armature, an inertia
        beyond the library's bound, a bad joint type or limits; the message names the row
        (``DH row 3 (rows[2])``) and the key.
    """
    if convention not in DH_CONVENTIONS:
        raise ModelError(
            f"unknown DH convention {convention!r}; expected one of {', '.join(DH_CONVENTIONS)}"
        )
    if isinstance(rows, (str, bytes, Mapping)) or not isinstance(rows, Sequence):
        raise ModelError(f"DH rows must be a sequence of mappings, got {type(rows).__name__}")
    if len(rows) == 0:
        raise ModelError("the DH table has no rows")
    builder = Builder(name, source=f"DH table {name!r}")
    builder.add_link("base")
    parent = "base"
    joints: dict[str, int] = {}
    links: dict[str, int] = {"base": 0}
    for index, row in enumerate(rows):
        r = _Row(index, row)
        joint_name = r.text("name", f"joint{index + 1}")
        link_name = r.text("link", f"link{index + 1}")
        mass, com = r.mass_com()
        inertia = r.inertia()
        d, theta, a, alpha = (r.number(key) for key in ("d", "theta", "a", "alpha"))
        lower, upper = r.limit("lower", -math.inf), r.limit("upper", math.inf)
        kind = r.joint_kind()
        for key, value, seen in (("name", joint_name, joints), ("link", link_name, links)):
            if value in seen:
                first = "the base link" if seen[value] == 0 else f"DH row {seen[value]}"
                raise r.error(key, f"duplicate name {value!r}, already used by {first}")
            seen[value] = index + 1
        if lower > upper:
            raise r.error("lower", f"lower limit {lower!r} > upper limit {upper!r}")
        # the joint's own values, whichever link it moves
        add_joint = partial(builder.add_joint, lower=lower, upper=upper, armature=r.armature())
        # published tables (the toolbox's Puma 560 among them) break the physical rules;
        # their values are kept, as a file's are, and listed by dqgravity info
        builder.add_link(link_name, mass=mass, com=com, inertia=inertia, as_written=True)
        if convention == "standard":
            # q_i acts at the start of the row (z of frame i-1, eq. 35 with J before the
            # row's fixed part), so the joint frame is a massless link rigid with link i.
            frame = f"{joint_name}_frame"
            builder.add_link(frame)
            add_joint(joint_name, parent, frame, kind)
            origin = standard_dh(d, theta, a, alpha)
            builder.add_joint(f"{link_name}_fixed", frame, link_name, "fixed", origin=origin)
        else:
            # q_i acts at the end of the row (z of frame i): frame i is the joint frame.
            origin = modified_dh(d, theta, a, alpha)
            add_joint(joint_name, parent, link_name, kind, origin=origin)
        parent = link_name
    return builder.build()


def standard_dh(d: float, theta: float, a: float, alpha: float) -> tuple[float, ...]:
    """``Rz(theta) Tz(d) Tx(a) Rx(alpha)`` as a unit dual quaternion (8,), ``prev_from_row``.

    Rotation ``qz(theta) qx(alpha)``, translation ``(a cos theta, a sin theta, d)``.
    """
    ct, st = math.cos(0.5 * theta), math.sin(0.5 * theta)
    ca, sa = math.cos(0.5 * alpha), math.sin(0.5 * alpha)
    r = (ct * ca, ct * sa, st * sa, st * ca)
    t = (a * math.cos(theta), a * math.sin(theta), d)
    return transform_from_xyz_quat(t, r)


def modified_dh(d: float, theta: float, a: float, alpha: float) -> tuple[float, ...]:
    """``Rx(alpha) Tx(a) Rz(theta) Tz(d)`` as a unit dual quaternion (8,), ``prev_from_row``.

    Rotation ``qx(alpha) qz(theta)``, translation ``(a, -d sin alpha, d cos alpha)``.
    """
    ct, st = math.cos(0.5 * theta), math.sin(0.5 * theta)
    ca, sa = math.cos(0.5 * alpha), math.sin(0.5 * alpha)
    r = (ca * ct, sa * ct, -sa * st, ca * st)
    t = (a, -d * math.sin(alpha), d * math.cos(alpha))
    return transform_from_xyz_quat(t, r)


class _Row:
    """One row under validation; every error names the row and the key."""

    def __init__(self, index: int, row: Any) -> None:
        self.where = f"DH row {index + 1} (rows[{index}])"
        if not isinstance(row, Mapping):
            raise ModelError(f"{self.where} must be a mapping, got {type(row).__name__}")
        self.row = row
        unknown = [key for key in row if key not in DH_KEYS]
        if unknown:
            raise ModelError(
                f"{self.where} has unknown key {unknown[0]!r}; keys are {', '.join(DH_KEYS)}"
            )
        missing = [key for key in _REQUIRED if key not in row]
        if missing:
            raise ModelError(f"{self.where} is missing key {missing[0]!r}")

    def error(self, key: str, message: str) -> ModelError:
        return ModelError(f"{self.where}, key {key!r}: {message}")

    def _float(self, key: str, value: Any) -> float:
        # bool is an int to Python; a True in a DH table is a mistake, not a 1.
        if isinstance(value, (bool, str, bytes)):
            raise self.error(key, f"must be a number, got {value!r}")
        try:
            return float(value)
        except (TypeError, ValueError):
            raise self.error(key, f"must be a number, got {value!r}") from None

    def number(self, key: str) -> float:
        x = self._float(key, self.row[key])
        if not math.isfinite(x):
            raise self.error(key, f"must be finite, got {x!r}")
        return x

    def limit(self, key: str, default: float) -> float:
        if key not in self.row or self.row[key] is None:
            return default
        x = self._float(key, self.row[key])
        if math.isnan(x):
            raise self.error(key, "must be a number or +-inf, got nan")
        return x

    def mass_com(self) -> tuple[float, tuple[float, float, float]]:
        mass = self.number("mass")
        if mass < 0:
            raise self.error("mass", f"must be >= 0, got {mass!r}")
        com = self.row["com"]
        if isinstance(com, (str, bytes)):
            raise self.error("com", f"must be 3 numbers, got {com!r}")
        try:
            values = list(com)
        except TypeError:
            raise self.error("com", f"must be 3 numbers, got {com!r}") from None
        if len(values) != 3:
            raise self.error("com", f"must be 3 numbers, got {len(values)}: {com!r}")
        c = [self._float("com", v) for v in values]
        if not all(math.isfinite(v) for v in c):
            raise self.error("com", f"must be finite, got {c}")
        return mass, (c[0], c[1], c[2])

    def inertia(self) -> tuple[float, ...] | None:
        """The six inertia columns (absent ones 0), or None for a point mass."""
        if not any(key in self.row for key in DH_INERTIA_KEYS):
            return None
        six = tuple(self.number(key) if key in self.row else 0.0 for key in DH_INERTIA_KEYS)
        if max(abs(x) for x in six) > MAX_INERTIA:
            shown = ", ".join(f"{x:g}" for x in six)
            raise self.error("ixx..izz", f"({shown}) is beyond {MAX_INERTIA:g} kg m^2")
        return six

    def armature(self) -> float:
        if "armature" not in self.row:
            return 0.0
        rotor = self.number("armature")
        if rotor < 0:
            raise self.error("armature", f"must be >= 0, got {rotor!r}")
        return rotor

    def joint_kind(self) -> str:
        kind = self.row.get("joint", "revolute")
        if kind not in _DH_JOINTS:
            raise self.error("joint", f"unknown joint type {kind!r}; expected one of {_DH_JOINTS}")
        return str(kind)

    def text(self, key: str, default: str) -> str:
        value = self.row.get(key, default)
        if not isinstance(value, str) or not value:
            raise self.error(key, f"must be a non-empty string, got {value!r}")
        return value
