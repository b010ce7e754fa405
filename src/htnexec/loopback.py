"""A backend that runs any task file dry: each primitive makes its own postcondition true.

Registered as the ``loopback`` plugin of the ``htnexec.backends`` entry-point group,
so ``htnexec run tasks/ --task "store(b1)" --backend loopback`` works with no code,
and CI exercises the plugin path without robotics. Each primitive takes one tick.
"""

from __future__ import annotations

from typing import Any

from .backends import Context, PrimitiveSpec
from .language import And, BoolLit, Compare, Condition, Const, Not, Or, Ref, Var

__all__ = ["Loopback", "primitives"]


def _ref_key(
    r: Ref, params: tuple[str, ...], vals: tuple[Any, ...]
) -> tuple[str, str, tuple[str, ...]]:
    base = r.base
    if isinstance(base, Var):
        v = vals[params.index(base.name)]
        entity = v if isinstance(v, str) else str(v)
    else:
        entity = str(base.value)
    return entity, r.path[0], r.path[1:]


def _write(ctx: Context, r: Ref, value: Any) -> None:
    schema = ctx.node.plan.schema
    entity, attr, rest = _ref_key(r, schema.params, ctx.node.vals)
    if rest:  # nested: write into the object held at entity.attr
        obj = dict(ctx.world.get(entity, attr) or {})
        cur = obj
        for k in rest[:-1]:
            cur = cur.setdefault(k, {})
        cur[rest[-1]] = value
        ctx.world.set(entity, attr, obj)
    else:
        ctx.world.set(entity, attr, value)


def _satisfy(ctx: Context, c: Condition, want: bool = True) -> None:
    if isinstance(c, BoolLit):
        return
    if isinstance(c, Ref):
        _write(ctx, c, want)
    elif isinstance(c, Not):
        _satisfy(ctx, c.operand, not want)
    elif (isinstance(c, And) and want) or (isinstance(c, Or) and not want):
        for item in c.items:
            _satisfy(ctx, item, want)
    elif isinstance(c, And | Or):
        _satisfy(ctx, c.items[0], want)
    elif (
        isinstance(c, Compare) and isinstance(c.left, Ref) and isinstance(c.right, Const)
        and (c.op == "==") == want
    ):
        _write(ctx, c.left, c.right.value)


def _make(name: str) -> PrimitiveSpec:
    def run(ctx: Context) -> Any:
        yield
        _satisfy(ctx, ctx.node.plan.schema.post)

    run.__name__ = name
    return PrimitiveSpec(name, run, kind="generator")


class Loopback:
    """Provides every primitive name it is asked for."""

    def provide(self, name: str) -> PrimitiveSpec:
        return _make(name)


primitives = Loopback()
