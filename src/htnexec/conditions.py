"""Evaluating conditions against a world, without ``eval``.

A condition is compiled once per schema into a closure over the schema's
parameter positions; a grounded node then evaluates it by passing the tuple of
its argument values. That keeps each live node down to two tuples instead of a
grounded copy of every condition, and evaluation to a few Python calls.

Closed world: a reference to a value the world does not hold (or holds as JSON
``null``) is false, and so is any comparison with it (``!=`` included). Values of
kinds that do not order (``"3" < 2``, ``true < 1``, objects) make ``<``-like
comparisons false; a boolean never equals a number.
"""

from __future__ import annotations

import math
import operator
from collections.abc import Callable, Mapping
from typing import Any

from .language import (
    And,
    Arith,
    BoolLit,
    Compare,
    Condition,
    Const,
    Not,
    Operand,
    Or,
    Ref,
    Var,
    format_condition,
    format_expr,
    format_value,
    ground,
)

__all__ = [
    "MISSING",
    "CompiledCondition",
    "CompiledEmphasis",
    "binding",
    "compile_condition",
    "entity_name",
    "evaluate",
]

WorldData = Mapping[str, Mapping[str, Any]]
Args = tuple[Any, ...]
Fn = Callable[[WorldData, Args, Args], bool]
Getter = Callable[[WorldData, Args, Args], Any]


class _Missing:
    __slots__ = ()

    def __repr__(self) -> str:
        return "MISSING"

    def __bool__(self) -> bool:
        return False


MISSING: Any = _Missing()
_EMPTY: Mapping[str, Any] = {}

_OPS: dict[str, Callable[[Any, Any], Any]] = {
    "==": operator.eq,
    "!=": operator.ne,
    "<": operator.lt,
    "<=": operator.le,
    ">": operator.gt,
    ">=": operator.ge,
}


def entity_name(value: Any) -> str:
    """The world key of an argument: names as they are, numbers as the language prints them."""
    return value if isinstance(value, str) else format_value(value)


def _lookup(value: Any, rest: tuple[str, ...]) -> Any:
    for key in rest:
        if not isinstance(value, Mapping):
            return MISSING
        value = value.get(key, MISSING)
    return value


class CompiledCondition:
    """A schema-level condition, evaluated for any binding of its parameters.

    ``reads(ents)`` lists the (entity, attribute) keys it depends on for a binding,
    which is what the executive indexes to re-evaluate only what a change touches.
    """

    __slots__ = ("_reads", "constant", "fn", "source")

    def __init__(self, source: Condition, params: tuple[str, ...]) -> None:
        self.source = source
        index = {p: i for i, p in enumerate(params)}
        self.fn: Fn = _compile(source, index)
        reads: list[tuple[int | str, str]] = []
        _collect_reads(source, index, reads)
        # Positions are parameter indices (ints) or fixed entity names (strs).
        self._reads = tuple(dict.fromkeys(reads))
        self.constant: bool | None = source.value if isinstance(source, BoolLit) else None

    def reads(self, ents: Args) -> list[tuple[str, str]]:
        return [(ents[e] if isinstance(e, int) else e, a) for e, a in self._reads]

    def text(self, params: tuple[str, ...], vals: Args) -> str:
        return format_condition(ground(self.source, binding(params, vals)))

    def __call__(self, data: WorldData, ents: Args, vals: Args) -> bool:
        return bool(self.fn(data, ents, vals))


def binding(params: tuple[str, ...], vals: Args) -> dict[str, Const]:
    """Parameter → constant, for grounding a schema's condition with a node's arguments.

    A string the language cannot write bare (``"x y"``) is marked quoted.
    """
    return {
        p: Const(v, isinstance(v, str) and format_value(v) != v)
        for p, v in zip(params, vals, strict=False)
    }


def _collect_reads(c: Any, index: dict[str, int], out: list[tuple[int | str, str]]) -> None:
    if isinstance(c, Ref):
        base = c.base
        key: int | str = index[base.name] if isinstance(base, Var) else entity_name(base.value)
        out.append((key, c.path[0]))
    elif isinstance(c, Compare | Arith):
        _collect_reads(c.left, index, out)
        _collect_reads(c.right, index, out)
    elif isinstance(c, Not):
        _collect_reads(c.operand, index, out)
    elif isinstance(c, And | Or):
        for i in c.items:
            _collect_reads(i, index, out)


def _getter(o: Operand, index: dict[str, int]) -> Getter:
    if isinstance(o, Const):
        value = o.value
        return lambda d, e, v: value
    if isinstance(o, Var):
        i = index[o.name]
        return lambda d, e, v: v[i]
    base = o.base
    attr, rest = o.path[0], o.path[1:]
    if isinstance(base, Var):
        i = index[base.name]
        if rest:
            return lambda d, e, v: _lookup(d.get(e[i], _EMPTY).get(attr, MISSING), rest)
        return lambda d, e, v: d.get(e[i], _EMPTY).get(attr, MISSING)
    name = entity_name(base.value)
    if rest:
        return lambda d, e, v: _lookup(d.get(name, _EMPTY).get(attr, MISSING), rest)
    return lambda d, e, v: d.get(name, _EMPTY).get(attr, MISSING)


def _compile(c: Condition, index: dict[str, int]) -> Fn:
    if isinstance(c, BoolLit):
        value = c.value
        return lambda d, e, v: value
    if isinstance(c, Ref):
        base = c.base
        attr, rest = c.path[0], c.path[1:]
        if not rest and isinstance(base, Var):
            i = index[base.name]
            # The hot path: ``Box.taken``. A missing value reads as None → false.
            # Compiled functions return *truthy* values; __call__ makes them bool.
            return lambda d, e, v: d.get(e[i], _EMPTY).get(attr)
        get = _getter(c, index)
        return lambda d, e, v: bool(get(d, e, v))
    if isinstance(c, Compare):
        left, right, op = _getter(c.left, index), _getter(c.right, index), _OPS[c.op]

        ne = op is operator.ne
        equality = ne or op is operator.eq

        def compare(d: WorldData, e: Args, v: Args) -> bool:
            a = left(d, e, v)
            b = right(d, e, v)
            if a is MISSING or b is MISSING or a is None or b is None:
                return False
            if (a.__class__ is bool) is not (b.__class__ is bool):
                # JSON's true is not Python's 1: not equal, and not ordered either.
                return ne
            try:
                result = bool(op(a, b))
            except TypeError:  # "3" < 2: incomparable values make the comparison false
                return False
            if result and not equality and isinstance(a, bool):
                return False  # false < true is no order a task file should rely on
            return result

        return compare
    if isinstance(c, Not):
        inner = _compile(c.operand, index)
        return lambda d, e, v: not inner(d, e, v)
    if isinstance(c, And | Or):
        fns = tuple(_compile(i, index) for i in c.items)
        if len(fns) == 2:
            f, g = fns
            if isinstance(c, And):
                return lambda d, e, v: f(d, e, v) and g(d, e, v)
            return lambda d, e, v: f(d, e, v) or g(d, e, v)
        if isinstance(c, And):
            return lambda d, e, v: all(f(d, e, v) for f in fns)
        return lambda d, e, v: any(f(d, e, v) for f in fns)
    raise TypeError(f"not a condition: {c!r}")


class CompiledEmphasis:
    """An emphasis compiled like a condition: a number for any binding of the parameters.

    A reference the world does not hold, or holds as no finite number, counts 0; so
    does a division by zero. Booleans are not numbers here.
    """

    __slots__ = ("_reads", "fn", "source")

    def __init__(self, source: Arith | Const | Ref, params: tuple[str, ...]) -> None:
        self.source = source
        index = {p: i for i, p in enumerate(params)}
        self.fn = _compile_expr(source, index)
        reads: list[tuple[int | str, str]] = []
        _collect_reads(source, index, reads)
        self._reads = tuple(dict.fromkeys(reads))

    def reads(self, ents: Args) -> list[tuple[str, str]]:
        return [(ents[e] if isinstance(e, int) else e, a) for e, a in self._reads]

    def text(self, params: tuple[str, ...], vals: Args) -> str:
        return format_expr(ground(self.source, binding(params, vals)))


_ARITH: dict[str, Callable[[float, float], float]] = {
    "+": operator.add, "-": operator.sub, "*": operator.mul,
    "/": lambda a, b: a / b if b else 0.0,
}


def _number(x: Any) -> float:
    if x.__class__ is bool or not isinstance(x, int | float):
        return 0.0
    x = float(x)
    return x if math.isfinite(x) else 0.0


def _compile_expr(e: Any, index: dict[str, int]) -> Callable[[WorldData, Args, Args], float]:
    if isinstance(e, Arith):
        left, right, op = _compile_expr(e.left, index), _compile_expr(e.right, index), _ARITH[e.op]
        return lambda d, en, v: _number(op(left(d, en, v), right(d, en, v)))
    if isinstance(e, Const):
        value = _number(e.value)
        return lambda d, en, v: value
    get = _getter(e, index)
    return lambda d, en, v: _number(get(d, en, v))


def compile_condition(c: Condition, params: tuple[str, ...] = ()) -> CompiledCondition:
    """Compile a condition once; call the result with ``(world data, entities, values)``."""
    return CompiledCondition(c, params)


def evaluate(c: Condition, data: WorldData) -> bool:
    """Evaluate a grounded condition (no variables left) against world data."""
    return bool(_compile(c, {})(data, (), ()))
