"""Generated C: the gravity algorithm unrolled for one model, with no library but <math.h>.

The generated file computes with the C core's own steps: it holds the text of
``dqgravity/fast/joint_steps.h`` (the pure functions of one joint's arithmetic that
``csrc/steps.h`` wraps for the compiled passes), written for ``double`` or ``float``, and a
function that calls them joint after joint, in the order of the core's passes (section IV),
with the model's plan (:func:`dqgravity.fast.plan.make_plan`: the neutral transforms
``N_i`` of eq. 35, the axes, the body centroids ``C_i`` with any payload, and the joint
rule as the weights ``turn`` and ``slide``) as literal operands:

* root to leaves, per joint: the motion ``c, s = cos, sin(turn q_i / 2)``,
  ``d = slide q_i``; ``r_i``, ``t_i`` of ``B_i = N_i J_i`` (eq. 35-36); gravity in the
  joint frame ``g_i = r_i^* g_parent r_i`` (eq. 34);
* leaves to root: the effort ``turn torque + slide force`` (eq. 28-29), then the centroid
  moved into the parent's, ``A_parent += B_i A_i B_i^{-*}`` (eq. 32-33).

The functions are ``static inline`` and their operands constants where the model fixes
them, so that the compiler folds what it can (the subtree masses, every product of two
constants, the terms of a zero weight, which the steps' flags leave out); a joint that
does not turn gets ``c, s = 1, 0``, their values at ``0 q_i``. The steps cannot drift
from the core's: they are the same text.

With motors (:class:`dqgravity.model.motors.Motor`, one per joint), the file also has
``<prefix>motor_currents`` and ``<prefix>motor_commands``, which call the torque function
and apply, per joint, equations (M1) and (M3) of :mod:`dqgravity.model.motors` with their
constants as literals: ``current = k tau + i_0`` with ``k = d / (N k_t eta)`` and
``command = s (k tau + i_0)``; ``NAN`` for a joint without a motor.
"""

from __future__ import annotations

import re
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import cache
from importlib import resources
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from .._errors import InputError, quoted
from ..model.joint_types import effort_units
from ..model.motors import Motor, check_motors
from ..model.validate import PayloadLike, check_base_orientation, payload_bodies, payload_entries
from .plan import PLAN_LAYOUT, make_plan

if TYPE_CHECKING:
    from ..model.model import Model

__all__ = ["generate_c"]

#: A C literal of a float in the file's real type.
_Literal = Callable[[float], str]


def _literal_of(suffix: str) -> _Literal:
    """Literals with 17 significant digits (they read back exactly) and ``suffix``."""

    def literal(x: float) -> str:
        text = f"{float(x):.17g}"
        if not any(ch in text for ch in ".en"):
            text += ".0"
        return text + suffix

    return literal


@cache
def steps_source() -> str:
    """The text of the steps in ``joint_steps.h`` (between its STEPS markers), as the C
    core compiles them, with the placeholders ``DQG_REAL`` and ``DQG_INLINE`` left in."""
    text = resources.files("dqgravity.fast").joinpath("joint_steps.h").read_text(encoding="ascii")
    begin, end = "/* STEPS BEGIN */\n", "/* STEPS END */"
    return text[text.index(begin) + len(begin) : text.index(end)]


def _steps(real: str) -> str:
    """The steps written for ``real`` (``double`` or ``float``), ``static inline``."""
    return steps_source().replace("DQG_INLINE", "static inline").replace("DQG_REAL", real)


@dataclass(frozen=True)
class _Joint:
    """What the generated code needs of joint ``i``: its plan row's columns (with the
    payload in ``body``) as C literals, and its parent."""

    index: int
    parent: int
    columns: dict[str, tuple[float, ...]]

    def braces(self, name: str, lit: _Literal) -> str:
        """Column ``name`` as an initializer ``{...}``."""
        return "{" + ", ".join(lit(x) for x in self.columns[name]) + "}"

    def v(self, name: str, lit: _Literal) -> str:
        """Column ``name`` as a compound literal ``(struct dqg_v3){...}`` (or ``v4``)."""
        return f"(struct dqg_v{len(self.columns[name])}){self.braces(name, lit)}"

    def weight(self, name: str) -> float:
        """The weight ``turn`` or ``slide``."""
        return self.columns[name][0]

    def flag(self, name: str) -> int:
        """``turns`` or ``slides`` of the steps: 1 unless the weight is 0."""
        return int(self.weight(name) != 0.0)


def _joints(model: Model, body: np.ndarray) -> list[_Joint]:
    """The joints of the plan of ``model`` with the body centroids ``body``: the values the
    C core computes with, read through :data:`~dqgravity.fast.plan.PLAN_LAYOUT`."""
    plan = make_plan(model, body=body)
    return [
        _Joint(
            i,
            int(plan[i, PLAN_LAYOUT["parent"]][0]),
            {name: tuple(plan[i, span].tolist()) for name, span in PLAN_LAYOUT.items()},
        )
        for i in range(model.n)
    ]


#: A line break inside a statement, before an argument.
_BREAK = "\n        "


def _times(weight: float, operand: str, lit: _Literal) -> str:
    """``weight * operand`` as C, the operand alone for a weight of 1."""
    return operand if weight == 1.0 else f"{lit(weight)}*{operand}"


#: What ``--prefix`` may be: the start of a C identifier, ASCII only.
_IDENTIFIER = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")


def _check_prefix(prefix: str) -> None:
    """:class:`~dqgravity.InputError` unless ``prefix`` is empty or starts C identifiers."""
    if prefix and not _IDENTIFIER.fullmatch(prefix):
        raise InputError(
            f"prefix {quoted(prefix)} is not a C identifier prefix: it must match "
            "[A-Za-z_][A-Za-z0-9_]*"
        )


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
    _check_prefix(prefix)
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
    motors: Sequence[Motor | None], lit: _Literal, prefix: str, real: str, n: int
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
            value = f"{lit(m.amps_per_effort)}*tau[{i}]"
            if m.offset != 0.0:
                value += f" {'-' if m.offset < 0 else '+'} {lit(abs(m.offset))}"
            if out == "commands" and m.units_per_amp != 1.0:
                value = f"{lit(m.units_per_amp)}*({value})"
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


def _file_comment(
    model: Model,
    joints: Sequence[_Joint],
    name: str,
    real: str,
    *,
    world: bool,
    payload: PayloadLike,
    motors: bool,
    prefix: str,
) -> str:
    """The comment that opens the file: what the function computes, its frame, what is
    folded in, and the joints in the order of ``q`` with their kind and effort unit."""
    units = effort_units(model.joint_type)
    listing = "\n".join(
        f" *   q[{j.index}]  {comment_text(model.joint_names[j.index])}  "
        f"({model.joint_kinds[j.index]}, {units[j.index]}; turn {j.weight('turn'):g}, "
        f"slide {j.weight('slide'):g})"
        for j in joints
    )
    frame = (
        "the world frame [m/s^2] (the base orientation is folded in)"
        if world
        else "the base frame [m/s^2], e.g. {0, 0, -9.81} on a floor"
    )
    loads = (
        ""
        if payload is None
        else "\n * The payload on "
        + ", ".join(comment_text(str(name)) for name in _payload_links(payload))
        + " is folded in."
    )
    if motors:
        loads += (
            f"\n * {prefix}motor_currents and {prefix}motor_commands (after it) convert the"
            "\n * efforts to motor currents [A] and to driver commands."
        )
    robot = comment_text(model.name)
    return f"""/* Gravity compensation for the robot "{robot}", generated by dqgravity.
 *
 * {name}(q, gravity, tau) writes to tau the joint torques [N m] and
 * forces [N] that hold the robot still against gravity: the dual-quaternion
 * centroid method, with the steps of dqgravity's C core (below, as the core
 * compiles them) called joint after joint with the model's constants: a forward
 * pass for each joint's motion m*, rotation r*, translation t* and gravity g*
 * in its frame, then a backward pass for the efforts and the accumulated
 * centroids a*. gravity is in {frame}.{loads}
 * {model.n} joints, in the order of q and tau (each turns by turn q and slides by slide q):
{listing}
 * C99; needs only <math.h>. {real} precision throughout.
 */
"""


def _down_pass(joints: Sequence[_Joint], lit: _Literal, real: str, base: str | None) -> list[str]:
    """The root-to-leaf pass as statements: gravity in the base frame (``g_0 = r^* g r``
    with the base orientation ``base``, a quaternion literal, if any), then per joint its
    motion, ``r_i``, ``t_i`` (for a joint with a parent, which alone reads it) and
    ``g_i``."""
    sin_f, cos_f = ("sinf", "cosf") if real == "float" else ("sin", "cos")
    gravity = "{gravity[0], gravity[1], gravity[2]}"
    lines = [
        "/* gravity in the base frame */",
        f"const struct dqg_v3 g_base = {gravity};"
        if base is None
        else f"const struct dqg_v3 g_base = dqg_gravity_in({base}, (struct dqg_v3){gravity});",
    ]
    for j in joints:
        i = j.index
        angle = _times(0.5 * j.weight("turn"), f"q[{i}]", lit)
        c, s = (f"{cos_f}({angle})", f"{sin_f}({angle})") if j.flag("turn") else (lit(1), lit(0))
        slide = f"{j.flag('slide')}, {c}, {s}, {lit(j.weight('slide'))}"
        above = "g_base" if j.parent < 0 else f"g{j.parent}"
        lines += [
            f"/* joint {i} */",
            f"const struct dqg_motion m{i} = dqg_motion_at({slide}, q[{i}]);",
            f"const struct dqg_v4 r{i} = dqg_rotation_at({_BREAK}{j.v('rn', lit)},"
            f"{_BREAK}{j.v('rnu', lit)}, m{i});",
        ]
        if j.parent >= 0:
            lines.append(
                f"const struct dqg_v3 t{i} = dqg_translation_at({_BREAK}{j.v('tn', lit)},"
                f"{_BREAK}{j.v('ru', lit)}, m{i});"
            )
        lines.append(f"const struct dqg_v3 g{i} = dqg_gravity_in(r{i}, {above});")
    return lines


def _up_pass(joints: Sequence[_Joint], lit: _Literal) -> list[str]:
    """The leaf-to-root pass as statements: every ``A_i`` starts as the body ``C_i``; per
    joint, last first, its effort into ``tau[i]`` (the weights turn and slide and their
    flags as literals), then ``A_i`` moved into its parent's."""
    lines = ["/* the bodies' centroids (m, m c), to which the children add */"]
    lines += [f"struct dqg_v4 a{j.index} = {j.braces('body', lit)};" for j in joints]
    for j in reversed(joints):
        i = j.index
        flags = f"{j.flag('turn')}, {j.flag('slide')}"
        weights = f"{lit(j.weight('turn'))}, {lit(j.weight('slide'))}"
        axis = j.v("u", lit)
        lines.append(f"tau[{i}] = dqg_effort({flags}, {weights},{_BREAK}{axis}, a{i}, g{i});")
        if j.parent >= 0:
            lines.append(f"a{j.parent} = dqg_moved_into(r{i}, t{i}, a{i}, a{j.parent});")
    return lines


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
    _check_prefix(prefix)
    joints = _joints(model, payload_bodies(model, payload))
    real = "float" if float32 else "double"
    lit = _literal_of("f" if float32 else "")
    base = (
        None
        if base_orientation is None
        else "(struct dqg_v4){"
        + ", ".join(lit(x) for x in check_base_orientation(base_orientation).tolist())
        + "}"
    )
    name = f"{prefix}gravity_torques"
    signature = f"void {name}(const {real} *q, const {real} *gravity, {real} *tau)"
    body = [] if joints else ["(void)q;", "(void)gravity;", "(void)tau;"]
    if joints:
        body += _down_pass(joints, lit, real, base) + _up_pass(joints, lit)
    source = (
        _file_comment(
            model,
            joints,
            name,
            real,
            world=base is not None,
            payload=payload,
            motors=motors is not None,
            prefix=prefix,
        )
        + "#include <math.h>\n\n"
        + _steps(real)
        + f"\n{signature};\n\n{signature}\n{{\n"
        + "".join(f"    {line}\n" for line in body)
        + "}\n"
    )
    if motors is not None:
        source += _motor_functions(motors, lit, prefix, real, model.n)
    return source
