"""The C core's steps read as data: ``joint_steps.h`` parsed once and evaluated in Python.

:func:`dqgravity.fast.codegen.generate_c` does not copy the steps into the file it writes:
it runs them here, with the model's constants as numbers and the joint angles and the
gravity vector as symbols, on polynomials (:class:`Poly`), and writes the polynomials that
come out. Products with an exact zero vanish, products with one are not written, and the
squares of ``c, s = cos, sin(turn q / 2)`` become the cosine and sine of ``turn q``
itself (``c^2 = (1 + cos) / 2``, ``s^2 = (1 - cos) / 2``, ``c s = sin / 2``), so a joint
about a coordinate axis costs a handful of multiplications, as a hand expansion would. The
arithmetic is still that of the core: it is the same text, evaluated, so the two cannot
drift (a change to a step changes the generated C with it; a construct this reader does
not know is a :class:`SyntaxError`, not a silent difference).

The text between the STEPS markers keeps to a small part of C, which is all it needs:
``struct`` definitions of ``DQG_REAL`` fields; ``DQG_INLINE`` functions of ``int``,
``DQG_REAL`` and those structs; in their bodies declarations (``const`` or not, with or
without initialisers), assignments ``=``, ``+=``, ``-=`` to a variable or a field, and
``return``; expressions of ``+ - *``, unary ``-``, ``?:`` and ``&&`` on ``int`` flags,
integer literals, fields, parentheses and calls of other steps.
"""

from __future__ import annotations

import re
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass
from typing import Any, NoReturn, TypeAlias

__all__ = ["Poly", "Steps", "full_angle", "half_angle", "read_steps"]

Monomial: TypeAlias = tuple[str, ...]  # sorted C variable names; () is the constant 1


def half_angle(i: int) -> tuple[str, str]:
    """The symbols of ``c, s = cos, sin(turn q_i / 2)`` of joint ``i``."""
    return f"hc{i}", f"hs{i}"


def full_angle(i: int) -> tuple[str, str]:
    """The C variables of ``cos, sin(turn q_i)`` of joint ``i``."""
    return f"cq{i}", f"sq{i}"


_HALF = re.compile(r"h([cs])(\d+)\Z")


def _reduce(m: Monomial) -> list[tuple[Monomial, float]]:
    """``m`` without a product of two half-angle symbols of one joint: ``c^2``, ``s^2``
    and ``c s`` replaced by their values in ``cos, sin(turn q)``, as monomials with
    coefficients."""
    seen: dict[str, int] = {}
    for k, name in enumerate(m):
        half = _HALF.match(name)
        if half is None:
            continue
        if half[2] not in seen:
            seen[half[2]] = k
            continue
        first = seen[half[2]]
        cos, sin = full_angle(int(half[2]))
        rest = m[:first] + m[first + 1 : k] + m[k + 1 :]
        pair = {m[first][1], half[1]}
        parts = (
            [((sin,), 0.5)]
            if pair == {"c", "s"}
            else [((), 0.5), ((cos,), 0.5 if pair == {"c"} else -0.5)]
        )
        return [(r, c * f) for extra, c in parts for r, f in _reduce(tuple(sorted(rest + extra)))]
    return [(m, 1.0)]


class Poly:
    """A polynomial ``sum coef * monomial`` in C variables with float coefficients; terms
    with a zero coefficient are not kept."""

    __slots__ = ("terms",)

    def __init__(self, terms: Mapping[Monomial, float] | None = None) -> None:
        self.terms = {m: c for m, c in (terms or {}).items() if c != 0.0}

    @staticmethod
    def var(name: str) -> Poly:
        return Poly({(name,): 1.0})

    @staticmethod
    def of(x: Poly | float) -> Poly:
        """``x`` as a polynomial (a number as a constant)."""
        return x if isinstance(x, Poly) else Poly({(): float(x)})

    def __add__(self, other: Poly | float) -> Poly:
        out = dict(self.terms)
        for m, c in Poly.of(other).terms.items():
            out[m] = out.get(m, 0.0) + c
        return Poly(out)

    __radd__ = __add__

    def __neg__(self) -> Poly:
        return Poly({m: -c for m, c in self.terms.items()})

    def __sub__(self, other: Poly | float) -> Poly:
        return self + -Poly.of(other)

    def __rsub__(self, other: Poly | float) -> Poly:
        return Poly.of(other) - self

    def __mul__(self, other: Poly | float) -> Poly:
        out: dict[Monomial, float] = {}
        for ma, ca in self.terms.items():
            for mb, cb in Poly.of(other).terms.items():
                for m, f in _reduce(tuple(sorted(ma + mb))):
                    out[m] = out.get(m, 0.0) + ca * cb * f
        return Poly(out)

    __rmul__ = __mul__

    def constant(self) -> float | None:
        """The value of a polynomial without variables, else None."""
        if not self.terms:
            return 0.0
        return self.terms.get(()) if len(self.terms) == 1 and () in self.terms else None

    def names(self) -> set[str]:
        return {v for m in self.terms for v in m}


# --- reading the text --------------------------------------------------------------------

_TOKEN = re.compile(r"\s*(?:([A-Za-z_]\w*)|(\d+)(?![\w.])|(\+=|-=|&&|[-+*?:;,.(){}=]))")


@dataclass(frozen=True)
class _Function:
    params: tuple[tuple[str, str], ...]  # (type, name): "int", "real" or a struct's name
    body: tuple[Any, ...]


class _Reader:
    """A recursive-descent reader of the steps' part of C (see the module docstring)."""

    def __init__(self, text: str) -> None:
        self.text = re.sub(r"/\*.*?\*/", lambda m: re.sub(r"[^\n]", " ", m[0]), text, flags=re.S)
        self.tokens = list(self._tokens())
        self.k = 0

    def _tokens(self) -> Iterator[tuple[str, int]]:
        pos = 0
        while self.text[pos:].strip():
            m = _TOKEN.match(self.text, pos)
            if m is None:
                blank = re.compile(r"\s*").match(self.text, pos)
                self._fail(blank.end() if blank else pos, "a character the steps' C does not use")
            yield m[m.lastindex or 0], m.start(m.lastindex or 0)
            pos = m.end()

    def _fail(self, pos: int, what: str) -> NoReturn:
        line = self.text.count("\n", 0, pos) + 1
        near = self.text[pos : pos + 30].split("\n")[0]
        raise SyntaxError(f"joint_steps.h, line {line} of the steps: {what} at {near!r}")

    def peek(self, ahead: int = 0) -> str:
        k = self.k + ahead
        return self.tokens[k][0] if k < len(self.tokens) else ""

    def take(self, *expected: str) -> str:
        token = self.peek()
        if (expected and token not in expected) or not token:
            pos = self.tokens[self.k][1] if self.k < len(self.tokens) else len(self.text)
            self._fail(pos, f"expected {' or '.join(expected) or 'more'}, found {token!r}")
        self.k += 1
        return token

    def name(self) -> str:
        if not re.fullmatch(r"[A-Za-z_]\w*", self.peek() or "0"):
            self.take("a name")  # fails, naming what it found
        return self.take()

    def type(self) -> str:
        if self.peek() == "const":
            self.take()
        token = self.take("struct", "DQG_REAL", "int")
        return self.name() if token == "struct" else "real" if token == "DQG_REAL" else "int"

    def program(self) -> tuple[dict[str, tuple[str, ...]], dict[str, _Function]]:
        structs: dict[str, tuple[str, ...]] = {}
        functions: dict[str, _Function] = {}
        while self.peek():
            if self.peek() == "struct":
                self.take()
                name = self.name()
                self.take("{")
                fields: list[str] = []
                while self.peek() != "}":
                    self.take("DQG_REAL")
                    fields.append(self.name())
                    while self.peek() == ",":
                        self.take()
                        fields.append(self.name())
                    self.take(";")
                self.take("}")
                self.take(";")
                structs[name] = tuple(fields)
                continue
            self.take("DQG_INLINE")
            self.type()
            name = self.name()
            self.take("(")
            params = [(self.type(), self.name())]
            while self.peek() == ",":
                self.take()
                params.append((self.type(), self.name()))
            self.take(")")
            functions[name] = _Function(tuple(params), self.block())
        return structs, functions

    def block(self) -> tuple[Any, ...]:
        self.take("{")
        out: list[Any] = []
        while self.peek() != "}":
            out.append(self.statement())
        self.take("}")
        return tuple(out)

    def statement(self) -> Any:
        if self.peek() == "return":
            self.take()
            value = self.expr()
            self.take(";")
            return ("return", value)
        if self.peek() in ("const", "struct", "DQG_REAL", "int"):
            kind = self.type()
            names = []
            while True:
                name = self.name()
                names.append((name, self.expr() if self.peek() == "=" and self.take() else None))
                if self.take(",", ";") == ";":
                    return ("declare", kind, tuple(names))
        target = (self.name(), self.name() if self.peek() == "." and self.take() else None)
        op = self.take("=", "+=", "-=")
        value = self.expr()
        self.take(";")
        return ("assign", op, target, value)

    def expr(self) -> Any:
        test = self.conjunction()
        if self.peek() != "?":
            return test
        self.take()
        yes = self.expr()
        self.take(":")
        return ("if", test, yes, self.expr())

    def conjunction(self) -> Any:
        out = self.sum()
        while self.peek() == "&&":
            self.take()
            out = ("and", out, self.sum())
        return out

    def sum(self) -> Any:
        out = self.product()
        while self.peek() in ("+", "-"):
            out = (self.take(), out, self.product())
        return out

    def product(self) -> Any:
        out = self.unary()
        while self.peek() == "*":
            out = (self.take(), out, self.unary())
        return out

    def unary(self) -> Any:
        token = self.peek()
        if token == "-":
            self.take()
            return ("neg", self.unary())
        if token == "(":
            self.take()
            inner = self.expr()
            self.take(")")
            return inner
        if token.isdigit():
            return ("number", int(self.take()))
        name = self.name()
        if self.peek() == "(":
            self.take()
            args = [self.expr()]
            while self.peek() == ",":
                self.take()
                args.append(self.expr())
            self.take(")")
            return ("call", name, tuple(args))
        out: Any = ("name", name)
        while self.peek() == ".":
            self.take()
            out = ("field", out, self.name())
        return out


# --- running it ----------------------------------------------------------------------------

#: A value of the steps: a number or Poly (DQG_REAL), an int (a flag) or a struct's fields.
Value: TypeAlias = Any


class _Return(Exception):
    def __init__(self, value: Value) -> None:
        self.value = value


@dataclass(frozen=True)
class Steps:
    """The steps of ``joint_steps.h``: its structs (their fields in order) and functions,
    to be called on numbers (as C would compute them, for tests) or on :class:`Poly`."""

    structs: Mapping[str, tuple[str, ...]]
    functions: Mapping[str, _Function]

    def struct(self, name: str, values: Any) -> dict[str, Value]:
        """A value of ``struct dqg_<name>`` with the fields ``values``, in order."""
        fields = self.structs[f"dqg_{name}"]
        values = tuple(values)
        if len(values) != len(fields):
            raise ValueError(f"struct dqg_{name} has {len(fields)} fields, not {len(values)}")
        return dict(zip(fields, values, strict=True))

    def call(self, name: str, *args: Value, real: Callable[[Value], Value] = float) -> Value:
        """The value of step ``name`` at ``args`` (structs as dicts, copied as C copies
        them); ``real`` makes a ``DQG_REAL`` of a literal (``float``, or ``Poly.of``)."""
        function = self.functions[name]
        env = {
            p: dict(a) if isinstance(a, dict) else a
            for (_, p), a in zip(function.params, args, strict=True)
        }
        try:
            for statement in function.body:
                self._run(statement, env, real)
        except _Return as done:
            return done.value
        raise SyntaxError(f"joint_steps.h: {name} ends without a return")

    def _run(self, statement: Any, env: dict[str, Value], real: Callable[[Value], Value]) -> None:
        kind = statement[0]
        if kind == "return":
            raise _Return(self._eval(statement[1], env, real))
        if kind == "declare":
            _, type_, names = statement
            for name, init in names:
                if init is not None:
                    value = self._eval(init, env, real)
                    env[name] = real(value) if type_ == "real" else _copy(value)
                else:
                    env[name] = (
                        dict.fromkeys(self.structs[type_], real(0))
                        if type_ in self.structs
                        else real(0)
                    )
            return
        _, op, (name, field), expr = statement
        value = self._eval(expr, env, real)
        holder, key = (env, name) if field is None else (env[name], field)
        if op != "=":
            value = holder[key] + value if op == "+=" else holder[key] - value
        holder[key] = real(value) if field is not None else _copy(value)

    def _eval(self, e: Any, env: dict[str, Value], real: Callable[[Value], Value]) -> Value:
        kind = e[0]
        if kind == "number":
            return e[1]
        if kind == "name":
            return env[e[1]]
        if kind == "field":
            return self._eval(e[1], env, real)[e[2]]
        if kind == "neg":
            return -self._eval(e[1], env, real)
        if kind in ("if", "and"):
            test = self._eval(e[1], env, real)
            if not isinstance(test, int):
                raise SyntaxError(f"joint_steps.h: a condition on a real value, {e[1]!r}")
            if kind == "and":
                return int(bool(test) and bool(self._flag(e[2], env, real)))
            return self._eval(e[2] if test else e[3], env, real)
        if kind == "call":
            return self.call(e[1], *(self._eval(a, env, real) for a in e[2]), real=real)
        a, b = self._eval(e[1], env, real), self._eval(e[2], env, real)
        return a + b if kind == "+" else a - b if kind == "-" else a * b

    def _flag(self, e: Any, env: dict[str, Value], real: Callable[[Value], Value]) -> int:
        value = self._eval(e, env, real)
        if not isinstance(value, int):
            raise SyntaxError(f"joint_steps.h: a condition on a real value, {e!r}")
        return value


def _copy(value: Value) -> Value:
    """``value`` as C assigns it: a struct copied."""
    return dict(value) if isinstance(value, dict) else value


def _calls(node: Any) -> Iterator[str]:
    """The names of the functions ``node`` (a statement or an expression) calls."""
    if isinstance(node, tuple):
        if node and node[0] == "call":
            yield node[1]
        for part in node:
            yield from _calls(part)


def read_steps(text: str) -> Steps:
    """The steps of ``text``, the part of ``joint_steps.h`` between its STEPS markers;
    :class:`SyntaxError` for C outside the part the steps keep to, or a call of a function
    that is not a step (a library function has no value here)."""
    structs, functions = _Reader(text).program()
    for name, function in functions.items():
        for called in _calls(function.body):
            if called not in functions:
                raise SyntaxError(f"joint_steps.h: {name} calls {called}, which is not a step")
    return Steps(structs, functions)
