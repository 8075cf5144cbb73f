"""Generated C: the gravity algorithm unrolled for one model, with no library but <math.h>.

The generated function runs the paper's two passes (section IV) with every constant folded
in: the neutral transforms ``N_i`` (eq. 35), the joint axes, the body centroids ``C_i``
and the subtree masses ``direct(A_i)`` become literals, and the dual-quaternion products
are written in their rotation form,

    B C B^{-*} = (m, R s + m t)      for a centroid (m, s = m c) and B = (R, t) (eq. 24),
    g_i = R_J^T (R_N^T g_parent)     with R_i = R_N R_J (eq. 34-35),
    R_J^T v = cos q v - sin q (u x v) + (1 - cos q)(u . v) u      (Rodrigues, eq. 36),

so that a joint about a coordinate axis with a Denavit-Hartenberg ``N_i`` costs a handful
of multiplications: products with exact zeros vanish, products with exact ones are not
written, and what cancels exactly (the ``cos q`` terms along the joint axis) is dropped
before any C is emitted. The arithmetic is a small symbolic layer: an expression is a sum
of monomials (products of at most two C variables) with constant coefficients.

With motors (:class:`dqgravity.model.motors.Motor`, one per joint), the file also has
``<prefix>motor_currents`` and ``<prefix>motor_commands``, which call the torque function
and apply, per joint, equations (M1) and (M3) of :mod:`dqgravity.model.motors` with their
constants as literals: ``current = k tau + i_0`` with ``k = d / (N k_t eta)`` and
``command = s (k tau + i_0)``; ``NAN`` for a joint without a motor.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from .._errors import InputError, quoted
from ..algebra.dual_quaternion import dqtranslation
from ..algebra.quaternion import qto_matrix
from ..model.joint_types import JOINT_PRISMATIC, JOINT_REVOLUTE
from ..model.motors import Motor, check_motors
from ..model.validate import PayloadLike, check_base_orientation, payload_bodies, payload_entries

if TYPE_CHECKING:
    from ..model.model import Model

__all__ = ["generate_c"]

Monomial = tuple[str, ...]  # sorted C variable names; () is the constant 1

#: Rotation entries this close to 0 or +-1 are round-off of the quaternion-to-matrix
#: conversion (a Denavit-Hartenberg alpha of pi/2 gives 2e-16, not 0) and are made exact.
SNAP = 1e-15


class Expr:
    """A polynomial ``sum coef * monomial`` in C variables, with float coefficients."""

    __slots__ = ("terms",)

    def __init__(self, terms: dict[Monomial, float] | None = None) -> None:
        self.terms = {m: c for m, c in (terms or {}).items() if c != 0.0}

    @staticmethod
    def const(value: float) -> Expr:
        return Expr({(): float(value)})

    @staticmethod
    def var(name: str) -> Expr:
        return Expr({(name,): 1.0})

    def __add__(self, other: Expr) -> Expr:
        out = dict(self.terms)
        for m, c in other.terms.items():
            out[m] = out.get(m, 0.0) + c
        return Expr(out)

    def __sub__(self, other: Expr) -> Expr:
        return self + other.scale(-1.0)

    def scale(self, k: float) -> Expr:
        return Expr({m: c * k for m, c in self.terms.items()})

    def __mul__(self, other: Expr) -> Expr:
        out: dict[Monomial, float] = {}
        for ma, ca in self.terms.items():
            for mb, cb in other.terms.items():
                m = tuple(sorted(ma + mb))
                out[m] = out.get(m, 0.0) + ca * cb
        return Expr(out)

    def is_zero(self) -> bool:
        return not self.terms

    def degree(self) -> int:
        return max((len(m) for m in self.terms), default=0)

    def names(self) -> set[str]:
        return {v for m in self.terms for v in m}


Vec = tuple[Expr, Expr, Expr]


def _matvec(m: np.ndarray, v: Vec) -> Vec:
    """A constant matrix times a vector of expressions; zero entries add nothing."""
    rows = []
    for r in range(3):
        acc = Expr()
        for c in range(3):
            if m[r, c] != 0.0:
                acc = acc + v[c].scale(float(m[r, c]))
        rows.append(acc)
    return rows[0], rows[1], rows[2]


def _add(a: Vec, b: Vec) -> Vec:
    return a[0] + b[0], a[1] + b[1], a[2] + b[2]


def _scale(v: Vec, k: Expr) -> Vec:
    return v[0] * k, v[1] * k, v[2] * k


def _cross_const(u: np.ndarray, v: Vec) -> Vec:
    """``u x v`` for a constant ``u``."""
    return (
        v[2].scale(u[1]) - v[1].scale(u[2]),
        v[0].scale(u[2]) - v[2].scale(u[0]),
        v[1].scale(u[0]) - v[0].scale(u[1]),
    )


def _dot_const(u: np.ndarray, v: Vec) -> Expr:
    acc = Expr()
    for k in range(3):
        if u[k] != 0.0:
            acc = acc + v[k].scale(float(u[k]))
    return acc


def _snap(a: np.ndarray) -> np.ndarray:
    out = np.array(a, dtype=float)
    for target in (0.0, 1.0, -1.0):
        out[np.abs(out - target) < SNAP] = target
    return out


@dataclass
class _Emitter:
    """C statements with the variables they read; unused ones are dropped at the end."""

    real: str
    suffix: str
    statements: list[tuple[str, str, set[str]]] = field(default_factory=list)
    counter: int = 0

    def literal(self, x: float) -> str:
        text = f"{x:.17g}"
        if not any(ch in text for ch in ".en"):
            text += ".0"
        return text + self.suffix

    def format(self, e: Expr) -> str:
        if e.is_zero():
            return self.literal(0.0)
        parts: list[str] = []
        for m, c in e.terms.items():
            factors = list(m)
            if not factors:
                body, k = self.literal(abs(c)), 1.0
            else:
                body, k = "*".join(factors), abs(c)
                if k != 1.0:
                    body = f"{self.literal(k)}*{body}"
            sign = "-" if c < 0 else "+"
            parts.append(f" {sign} {body}" if parts else ("-" if c < 0 else "") + body)
        return "".join(parts)

    def bind(self, prefix: str, e: Expr) -> Expr:
        """A new ``const`` variable holding ``e``, unless ``e`` is already that simple."""
        if e.degree() == 0 or (len(e.terms) == 1 and e.degree() == 1):
            return e
        self.counter += 1
        name = f"{prefix}{self.counter}"
        self.statements.append((name, f"const {self.real} {name} = {self.format(e)};", e.names()))
        return Expr.var(name)

    def bind_vec(self, prefix: str, v: Vec) -> Vec:
        return self.bind(prefix, v[0]), self.bind(prefix, v[1]), self.bind(prefix, v[2])

    def output(self, index: int, e: Expr) -> None:
        self.statements.append(("", f"tau[{index}] = {self.format(e)};", e.names()))

    def live(self) -> list[str]:
        """The statements the outputs need, in order (dead temporaries would warn)."""
        needed: set[str] = set()
        keep = []
        for name, text, reads in reversed(self.statements):
            if name == "" or name in needed:
                needed |= reads
                keep.append(text)
        return keep[::-1]


#: What ``--prefix`` may be: the start of a C identifier, ASCII only.
_IDENTIFIER = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")


def generate_header(
    model: Model,
    *,
    float32: bool = False,
    prefix: str = "",
    motors: Sequence[Motor | None] | None = None,
) -> str:
    """The C header of :func:`generate_c`'s file: the prototypes and the joint order (with
    ``motors``, those of the motor functions too)."""
    if motors is not None:
        check_motors(motors, model.n)
    if prefix and not _IDENTIFIER.fullmatch(prefix):
        raise InputError(
            f"prefix {quoted(prefix)} is not a C identifier prefix: it must match "
            "[A-Za-z_][A-Za-z0-9_]*"
        )
    real = "float" if float32 else "double"
    name = f"{prefix}gravity_torques"
    guard = f"{name.upper()}_H"
    joints = "\n".join(f" *   q[{i}]  {comment_text(model.joint_names[i])}" for i in range(model.n))
    return f"""/* {name}: gravity compensation for the robot "{comment_text(model.name)}",
 * generated by dqgravity. {model.n} joints, in the order of q and tau:
{joints}
 */
#ifndef {guard}
#define {guard}

#ifdef __cplusplus
extern "C" {{
#endif

void {name}(const {real} *q, const {real} *gravity, {real} *tau);
{_motor_prototypes(prefix, real) if motors is not None else ""}
#ifdef __cplusplus
}}
#endif

#endif /* {guard} */
"""


def _motor_prototypes(prefix: str, real: str) -> str:
    return "".join(
        f"void {prefix}motor_{out}(const {real} *q, const {real} *gravity, {real} *{out});\n"
        for out in ("currents", "commands")
    )


def _motor_functions(
    motors: Sequence[Motor | None], em: _Emitter, prefix: str, real: str, n: int
) -> str:
    """The C of ``motor_currents`` and ``motor_commands``: (M1) and (M3) per joint, after
    the torque function, with ``k = d / (N k_t eta)``, ``i_0`` and ``s`` as literals."""
    parts = []
    for out in ("currents", "commands"):
        lines = []
        for i, m in enumerate(motors):
            if m is None:
                lines.append(f"{out}[{i}] = NAN;")
                continue
            value = f"{em.literal(m.amps_per_effort)}*tau[{i}]"
            if m.offset != 0.0:
                value += f" {'-' if m.offset < 0 else '+'} {em.literal(abs(m.offset))}"
            if out == "commands" and m.units_per_amp != 1.0:
                value = f"{em.literal(m.units_per_amp)}*({value})"
            lines.append(f"{out}[{i}] = {value};")
        signature = (
            f"void {prefix}motor_{out}(const {real} *q, const {real} *gravity, {real} *{out})"
        )
        what = (
            " * per joint i = d tau / (N k_t eta) + i_0 [A] (equation M1 of dqgravity);"
            if out == "currents"
            else " * per joint u = s (d tau / (N k_t eta) + i_0) (equation M3 of dqgravity);"
        )
        body = [f"{real} tau[{max(n, 1)}];", f"{prefix}gravity_torques(q, gravity, tau);", *lines]
        parts.append(
            f"\n/* {prefix}motor_{out}(q, gravity, {out}): the "
            f"{'motor currents' if out == 'currents' else 'driver commands'} of the\n"
            f" * efforts of {prefix}gravity_torques,\n{what}\n"
            " * NAN for a joint without a motor.\n */\n"
            f"{signature};\n\n{signature}\n{{\n" + "".join(f"    {x}\n" for x in body) + "}\n"
        )
    return "".join(parts)


def _payload_links(payload: PayloadLike) -> list[str]:
    """The links a payload loads, each once, in the order given."""
    return list(dict.fromkeys(link for link, _ in payload_entries(payload)))


def comment_text(name: str) -> str:
    """``name`` as text a C comment can hold, whatever the robot file put in it.

    Names are data: anything but printable ASCII is written as a ``\\x``/``\\u`` escape
    (a newline cannot end a comment line, a control code cannot reach a terminal), and
    ``*/`` and ``/*`` are broken up so that a name can neither close the comment nor open
    a nested one.
    """
    text = "".join(
        c if " " <= c <= "~" and c != "\\" else c.encode("unicode_escape").decode("ascii")
        for c in name
    )
    return text.replace("*/", "*\\/").replace("/*", "/\\*")


def generate_c(
    model: Model,
    *,
    float32: bool = False,
    prefix: str = "",
    payload: PayloadLike = None,
    base_orientation: ArrayLike | None = None,
    motors: Sequence[Motor | None] | None = None,
) -> str:
    """C99 source of ``void <prefix>gravity_torques(const double *q, const double *gravity,
    double *tau)`` for ``model``.

    ``q`` (n,) are the joint positions in the order of ``model.joint_names``, ``tau`` (n,)
    receives what :meth:`dqgravity.Model.gravity_torques` returns. ``gravity`` (3,) is in
    the base frame ``O_0`` [m/s^2]; with ``base_orientation`` (a unit quaternion
    ``world_from_base``, a wall or ceiling mount) it is in the world frame and the
    rotation ``g_0 = r^* g r`` is folded into the code. ``payload``
    (``{link: Centroid}``) is folded in as constants. ``float32`` writes ``float``
    throughout with ``sinf``/``cosf``. Constants are literals with 17 significant digits.
    ``motors`` (one :class:`~dqgravity.model.motors.Motor` or None per joint) adds
    ``<prefix>motor_currents(q, gravity, currents)`` and ``<prefix>motor_commands(q,
    gravity, commands)``: what :func:`~dqgravity.model.motors.torques_to_currents` and
    :func:`~dqgravity.model.motors.torques_to_commands` give for the efforts, ``NAN`` for
    a joint without a motor. The file needs only ``<math.h>``; :func:`generate_header`
    writes its header.
    """
    if motors is not None:
        motors = check_motors(motors, model.n)
    if prefix and not _IDENTIFIER.fullmatch(prefix):
        raise InputError(
            f"prefix {quoted(prefix)} is not a C identifier prefix: it must match "
            "[A-Za-z_][A-Za-z0-9_]*"
        )
    body_centroid = payload_bodies(model, payload)
    world_to_base = (
        None
        if base_orientation is None
        else _snap(qto_matrix(check_base_orientation(base_orientation)).T)
    )
    real = "float" if float32 else "double"
    em = _Emitter(real, "f" if float32 else "")
    n = model.n
    kind = model.joint_type
    rot_n = [_snap(qto_matrix(model.joint_neutral[i, :4])) for i in range(n)]
    trans_n = [dqtranslation(model.joint_neutral[i]) for i in range(n)]
    for i in range(n):
        t = trans_n[i]
        t[np.abs(t) < SNAP * (1.0 + np.abs(t).max())] = 0.0
    axis = [_snap(model.joint_axis[i]) for i in range(n)]
    cos_q = [Expr.var(f"cq{i}") for i in range(n)]
    sin_q = [Expr.var(f"sq{i}") for i in range(n)]
    one = Expr.const(1.0)

    def unturn(i: int, v: Vec) -> Vec:
        """``R_J(q_i)^T v``: the inverse joint rotation (the identity if prismatic)."""
        if kind[i] == JOINT_PRISMATIC:
            return v
        u = axis[i]
        along = _scale((Expr.const(u[0]), Expr.const(u[1]), Expr.const(u[2])), _dot_const(u, v))
        return _add(
            _add(_scale(v, cos_q[i]), _scale(_cross_const(u, v), sin_q[i].scale(-1.0))),
            _scale(along, one - cos_q[i]),
        )

    def turn(i: int, v: Vec) -> Vec:
        """``R_J(q_i) v``: the joint rotation."""
        if kind[i] == JOINT_PRISMATIC:
            return v
        u = axis[i]
        along = _scale((Expr.const(u[0]), Expr.const(u[1]), Expr.const(u[2])), _dot_const(u, v))
        return _add(
            _add(_scale(v, cos_q[i]), _scale(_cross_const(u, v), sin_q[i])),
            _scale(along, one - cos_q[i]),
        )

    # backward pass, leaves to root: first moments s_i = dual(A_i) in O_i (eq. 32-33);
    # the subtree masses direct(A_i) do not depend on q and are folded as constants
    mass = body_centroid[:, 0].astype(float).copy()
    moment: list[Vec] = [
        (Expr.const(c[1]), Expr.const(c[2]), Expr.const(c[3])) for c in body_centroid
    ]
    for i in range(n - 1, -1, -1):
        moment[i] = em.bind_vec("a", moment[i])
        p = model.joint_parent[i]
        if p < 0:
            continue
        # B_i A_i B_i^{-*}: rotate the moment by R_N R_J, add m_i t_i with t_i = t_N + d R_N u
        moved = _matvec(rot_n[i], turn(i, moment[i]))
        shift = [Expr.const(mass[i] * trans_n[i][k]) for k in range(3)]
        if kind[i] != JOINT_REVOLUTE:
            pitch = 1.0 if kind[i] == JOINT_PRISMATIC else float(model.joint_pitch[i])
            r_u = rot_n[i] @ axis[i]
            shift = [
                shift[k] + Expr.var(f"q[{i}]").scale(mass[i] * pitch * r_u[k]) for k in range(3)
            ]
        moment[p] = _add(moment[p], _add(moved, (shift[0], shift[1], shift[2])))
        mass[p] += mass[i]

    # forward pass, root to leaves: gravity in each O_i (eq. 34), then eq. (28)-(29)
    g0: Vec = (Expr.var("gravity[0]"), Expr.var("gravity[1]"), Expr.var("gravity[2]"))
    if world_to_base is not None:  # g_0 = R_base^T g (eq. 34 at the base), constants folded
        g0 = em.bind_vec("g", _matvec(world_to_base, g0))
    local: list[Vec] = []
    for i in range(n):
        p = model.joint_parent[i]
        above = g0 if p < 0 else local[p]
        g = em.bind_vec("g", unturn(i, _matvec(rot_n[i].T, above)))
        local.append(g)
        s, u = moment[i], axis[i]
        torque = (
            (s[1] * g[2] - s[2] * g[1]).scale(-u[0])
            + (s[2] * g[0] - s[0] * g[2]).scale(-u[1])
            + (s[0] * g[1] - s[1] * g[0]).scale(-u[2])
        )
        force = _dot_const(u, g).scale(-mass[i])
        if kind[i] == JOINT_REVOLUTE:
            effort = torque
        elif kind[i] == JOINT_PRISMATIC:
            effort = force
        else:
            effort = torque + force.scale(float(model.joint_pitch[i]))
        em.output(i, effort)

    body = em.live()
    text_all = " ".join(body)
    names = _identifiers(text_all)
    trig = []
    sin_f, cos_f = ("sinf", "cosf") if float32 else ("sin", "cos")
    for i in range(n):
        if kind[i] == JOINT_PRISMATIC:
            continue
        if f"cq{i}" in names:
            trig.append(f"const {real} cq{i} = {cos_f}(q[{i}]);")
        if f"sq{i}" in names:
            trig.append(f"const {real} sq{i} = {sin_f}(q[{i}]);")
    name = f"{prefix}gravity_torques"
    joints = "\n".join(
        f" *   q[{i}]  {comment_text(model.joint_names[i])}  ({model.joint_kinds[i]}, "
        f"{'N' if kind[i] == JOINT_PRISMATIC else 'N m'})"
        for i in range(n)
    )
    uses_q = "q[" in text_all or bool(trig)
    uses_g = "gravity[" in text_all
    robot = comment_text(model.name)
    frame = (
        "the base frame [m/s^2], e.g. {0, 0, -9.81} on a floor"
        if base_orientation is None
        else "the world frame [m/s^2] (the base orientation is folded in)"
    )
    loads = (
        ""
        if payload is None
        else "\n * The payload on "
        + ", ".join(comment_text(str(name)) for name in _payload_links(payload))
        + " is folded in."
    )
    if motors is not None:
        loads += (
            f"\n * {prefix}motor_currents and {prefix}motor_commands (after it) convert the"
            "\n * efforts to motor currents [A] and to driver commands."
        )
    header = f"""/* Gravity compensation for the robot "{robot}", generated by dqgravity.
 *
 * {name}(q, gravity, tau) writes to tau the joint torques [N m] and
 * forces [N] that hold the robot still against gravity: the dual-quaternion
 * centroid method, a backward pass for the accumulated centroids (a*) and a
 * forward pass for gravity in each joint frame (g*), unrolled, with the constant
 * transforms folded in. gravity is in {frame};
 * cq*, sq* are the cosine and sine of a joint angle.{loads}
 * {n} joints, in the order of q and tau:
{joints}
 * C99; needs only <math.h>. {real} precision throughout.
 */
#include <math.h>

void {name}(const {real} *q, const {real} *gravity, {real} *tau);

void {name}(const {real} *q, const {real} *gravity, {real} *tau)
{{
"""
    lines = []
    if not uses_q:
        lines.append("(void)q;")
    if not uses_g:
        lines.append("(void)gravity;")
    lines += trig + body
    source = header + "".join(f"    {line}\n" for line in lines) + "}\n"
    if motors is not None:
        source += _motor_functions(motors, em, prefix, real, n)
    return source


def _identifiers(text: str) -> set[str]:
    out = set()
    word = []
    for ch in text + " ":
        if ch.isalnum() or ch == "_":
            word.append(ch)
        else:
            if word:
                out.add("".join(word))
            word = []
    return out
