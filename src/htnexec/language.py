"""The schema language's syntax tree and its canonical printer.

Typed, frozen dataclasses; source spans ride along but take no part in
equality, so ``parse(print(parse(x))) == parse(x)`` is a meaningful test.
Grounding (variables replaced by constants) is a pure function over this tree.
"""

from __future__ import annotations

import json
import math
import re
from dataclasses import dataclass, field
from typing import NamedTuple

__all__ = [
    "And",
    "BoolLit",
    "Call",
    "Compare",
    "Condition",
    "Const",
    "Entry",
    "Not",
    "Operand",
    "Or",
    "Ref",
    "Schema",
    "Span",
    "Term",
    "Var",
    "format_call",
    "format_condition",
    "format_schema",
    "format_schemata",
    "format_term",
    "format_value",
    "ground",
    "precedence",
    "variables",
]

Scalar = str | int | float


class Span(NamedTuple):
    """Where a piece of syntax came from (1-based line and column; 0 when made by hand).

    A named tuple rather than a dataclass: the parser makes one per name and number
    of a file, and a tuple is five times cheaper to make.
    """

    file: str = "<string>"
    line: int = 0
    column: int = 0
    end_line: int = 0
    end_column: int = 0


NOSPAN = Span()


@dataclass(frozen=True, slots=True)
class Var:
    """A variable: an upper-case identifier bound by the schema's head."""

    name: str
    span: Span = field(default=NOSPAN, compare=False, repr=False)


@dataclass(frozen=True, slots=True)
class Const:
    """A constant: a lower-case name, a number or a (quoted) string."""

    value: Scalar
    quoted: bool = False
    span: Span = field(default=NOSPAN, compare=False, repr=False)


Term = Var | Const


@dataclass(frozen=True, slots=True)
class BoolLit:
    """``true`` or ``false``."""

    value: bool
    span: Span = field(default=NOSPAN, compare=False, repr=False)


@dataclass(frozen=True, slots=True)
class Ref:
    """``base.attr[.attr...]``: a value the world holds about an entity."""

    base: Term
    path: tuple[str, ...]
    span: Span = field(default=NOSPAN, compare=False, repr=False)

    @property
    def entity(self) -> str:
        """The grounded entity name (only meaningful once grounded)."""
        b = self.base
        return b.name if isinstance(b, Var) else _entity_name(b.value)


Operand = Ref | Var | Const


@dataclass(frozen=True, slots=True)
class Compare:
    """``left OP right`` with OP one of ``== != < <= > >=``."""

    op: str
    left: Operand
    right: Operand
    span: Span = field(default=NOSPAN, compare=False, repr=False)


@dataclass(frozen=True, slots=True)
class Not:
    operand: Condition
    span: Span = field(default=NOSPAN, compare=False, repr=False)


@dataclass(frozen=True, slots=True)
class And:
    items: tuple[Condition, ...]
    span: Span = field(default=NOSPAN, compare=False, repr=False)


@dataclass(frozen=True, slots=True)
class Or:
    items: tuple[Condition, ...]
    span: Span = field(default=NOSPAN, compare=False, repr=False)


Condition = BoolLit | Ref | Compare | Not | And | Or


@dataclass(frozen=True, slots=True)
class Arith:
    """``left OP right`` with OP one of ``+ - * /``, in an emphasis; ``-x`` is ``0 - x``."""

    op: str
    left: Expr
    right: Expr
    span: Span = field(default=NOSPAN, compare=False, repr=False)


Expr = Const | Ref | Arith
"""An emphasis: a number, a reference to a number in the world, or arithmetic on them."""


@dataclass(frozen=True, slots=True)
class Call:
    """A task named with its arguments: ``take(Box)``, ``tidy``."""

    name: str
    args: tuple[Term, ...] = ()
    span: Span = field(default=NOSPAN, compare=False, repr=False)

    @property
    def signature(self) -> tuple[str, int]:
        return (self.name, len(self.args))

    def __str__(self) -> str:
        return format_call(self)


@dataclass(frozen=True, slots=True)
class Entry:
    """One ``(subtask, precondition[, emphasis])`` of a schema's subtask list."""

    call: Call
    pre: Condition
    span: Span = field(default=NOSPAN, compare=False, repr=False)
    emphasis: Expr | None = None
    """How much this subtask wants contested resources (None: 0); see docs/executive.md."""


@dataclass(frozen=True, slots=True)
class Schema:
    """``schema(head, <entries>, post).``; concrete when it has no entries."""

    head: Call
    entries: tuple[Entry, ...]
    post: Condition
    span: Span = field(default=NOSPAN, compare=False, repr=False)

    @property
    def name(self) -> str:
        return self.head.name

    @property
    def params(self) -> tuple[str, ...]:
        return tuple(a.name for a in self.head.args if isinstance(a, Var))

    @property
    def signature(self) -> tuple[str, int]:
        return self.head.signature

    @property
    def concrete(self) -> bool:
        return not self.entries

    @property
    def kind(self) -> str:
        return "concrete" if self.concrete else "abstract"


# ---------------------------------------------------------------- printing

_PLAIN_NAME = re.compile(r"[a-z][A-Za-z0-9_]*\Z")
_KEYWORDS = frozenset({"and", "or", "not", "true", "false"})


def _entity_name(value: Scalar) -> str:
    return value if isinstance(value, str) else format_value(value)


def format_value(value: Scalar) -> str:
    """A constant as the language writes it: bare name, number or quoted string."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isfinite(value) and value == int(value) and abs(value) < 1e16:
            return f"{value:.1f}"
        return repr(value)
    if _PLAIN_NAME.match(value) and value not in _KEYWORDS:
        return value
    return json.dumps(value, ensure_ascii=False)


def format_term(t: Term) -> str:
    """A term as written: a variable, a bare name, a number, ``true``/``false`` or a string.

    A bare name prints bare even when it is a keyword: the parser only reads one where
    the keyword cannot stand (``take(and)``), so it reads it back the same.
    """
    if isinstance(t, Var):
        return t.name
    value = t.value
    if t.quoted:
        return json.dumps(value, ensure_ascii=False)
    if isinstance(value, str) and _PLAIN_NAME.match(value):
        return value
    return format_value(value)


def format_call(c: Call) -> str:
    if not c.args:
        return c.name
    return f"{c.name}({', '.join(format_term(a) for a in c.args)})"


def _format_ref(r: Ref) -> str:
    base = r.base
    if isinstance(base, Var):
        head = base.name
    elif isinstance(base.value, str) and not base.quoted and _PLAIN_NAME.match(base.value):
        head = base.value
    else:  # grounded with a number or a string that is not a name: shown, not re-read
        head = _entity_name(base.value)
    return ".".join((head, *r.path))


def _format_operand(o: Operand) -> str:
    return _format_ref(o) if isinstance(o, Ref) else format_term(o)


def precedence(c: Condition) -> int:
    """Binding strength: or (1) < and (2) < not (3) < atoms (4)."""
    if isinstance(c, Or):
        return 1
    if isinstance(c, And):
        return 2
    if isinstance(c, Not):
        return 3
    return 4


def format_condition(c: Condition) -> str:
    """The canonical ASCII text of a condition (docs/language.md, "Canonical form")."""
    if isinstance(c, BoolLit):
        return "true" if c.value else "false"
    if isinstance(c, Ref):
        return _format_ref(c)
    if isinstance(c, Compare):
        return f"{_format_operand(c.left)} {c.op} {_format_operand(c.right)}"
    if isinstance(c, Not):
        inner = format_condition(c.operand)
        return f"not {inner}" if precedence(c.operand) >= 3 else f"not ({inner})"
    if isinstance(c, And | Or):
        if not c.items:  # only built by hand: the empty and/or are true/false
            return "true" if isinstance(c, And) else "false"
        word = " and " if isinstance(c, And) else " or "
        mine = precedence(c)
        parts = []
        for item in c.items:
            text = format_condition(item)
            # ``and`` inside ``and`` needs no brackets (the parser flattens it anyway);
            # only a looser operator does: ``(a or b) and c``.
            parts.append(f"({text})" if precedence(item) < mine else text)
        return word.join(parts)
    raise TypeError(f"not a condition: {c!r}")


_ARITH_LEVEL = {"+": 1, "-": 1, "*": 2, "/": 2}


def format_expr(e: Expr, level: int = 0) -> str:
    """An emphasis as text, with the parentheses its structure needs and no others."""
    if isinstance(e, Arith):
        mine = _ARITH_LEVEL[e.op]
        # the right operand of - and / binds tighter: a - (b - c) keeps its parentheses
        text = f"{format_expr(e.left, mine)} {e.op} {format_expr(e.right, mine + 1)}"
        return f"({text})" if mine < level else text
    if isinstance(e, Ref):
        return _format_ref(e)
    return format_value(e.value)


def format_schema(s: Schema) -> str:
    """One schema in canonical form, one entry per line."""
    head = format_call(s.head)
    post = format_condition(s.post)
    if not s.entries:
        return f"schema({head}, <>, {post})."
    rows = ",\n".join(
        f"    ({format_call(e.call)}, {format_condition(e.pre)}"
        + (f", {format_expr(e.emphasis)})" if e.emphasis is not None else ")")
        for e in s.entries
    )
    return f"schema({head}, <\n{rows}\n>, {post})."


def format_schemata(schemata: list[Schema] | tuple[Schema, ...]) -> str:
    return "\n\n".join(format_schema(s) for s in schemata) + "\n"


# ---------------------------------------------------------------- grounding


def variables(node: Condition | Operand | Call | Arith) -> list[Var]:
    """Every variable a condition, operand or call mentions, in text order."""
    out: list[Var] = []

    def walk(n: object) -> None:
        if isinstance(n, Var):
            out.append(n)
        elif isinstance(n, Ref):
            walk(n.base)
        elif isinstance(n, Compare):
            walk(n.left)
            walk(n.right)
        elif isinstance(n, Not):
            walk(n.operand)
        elif isinstance(n, Arith):
            walk(n.left)
            walk(n.right)
        elif isinstance(n, And | Or):
            for i in n.items:
                walk(i)
        elif isinstance(n, Call):
            for a in n.args:
                walk(a)

    walk(node)
    return out


def _ground_term(t: Term, env: dict[str, Const]) -> Term:
    if isinstance(t, Var):
        return env.get(t.name, t)
    return t


def ground(node, env: dict[str, Const]):  # type: ignore[no-untyped-def]
    """Replace variables by constants in a condition, operand or call."""
    if isinstance(node, Var | Const):
        return _ground_term(node, env)
    if isinstance(node, BoolLit):
        return node
    if isinstance(node, Ref):
        return Ref(_ground_term(node.base, env), node.path, node.span)
    if isinstance(node, Compare):
        return Compare(node.op, ground(node.left, env), ground(node.right, env), node.span)
    if isinstance(node, Not):
        return Not(ground(node.operand, env), node.span)
    if isinstance(node, Arith):
        return Arith(node.op, ground(node.left, env), ground(node.right, env), node.span)
    if isinstance(node, And):
        return And(tuple(ground(i, env) for i in node.items), node.span)
    if isinstance(node, Or):
        return Or(tuple(ground(i, env) for i in node.items), node.span)
    if isinstance(node, Call):
        return Call(node.name, tuple(_ground_term(a, env) for a in node.args), node.span)
    raise TypeError(f"cannot ground {node!r}")
