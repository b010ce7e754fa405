"""What the live view shows of a node: its call, and its conditions cut into literals.

Each literal (a reference, a comparison, their negation) is drawn green or red by
its own truth in the world, so a condition is kept as segments, each with its
evaluator. Compiling them is the costly part: it is done once per schema, and per
node only when the node is first drawn.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

from .conditions import CompiledCondition, binding
from .frames import Line, clean
from .language import (
    And,
    BoolLit,
    Compare,
    Condition,
    Const,
    Not,
    Or,
    Ref,
    format_condition,
    ground,
    precedence,
)

__all__ = ["NodeInfo", "Seg", "condition_line", "node_info", "segments"]

Seg = tuple[str, "Callable[[Mapping[str, Any]], bool] | None"]


Fn3 = Callable[[Mapping[str, Any], tuple[Any, ...], tuple[Any, ...]], bool]
Part = tuple["Condition | str", "Fn3 | None"]
_TEMPLATES: dict[tuple[int, tuple[str, ...]], tuple[Condition, list[Part]]] = {}


def _template(c: Condition, params: tuple[str, ...]) -> list[Part]:
    """A schema-level condition cut into literals, each compiled once per schema.

    Literals (a reference, a comparison, their negation) are what a reader checks
    against the world, so each is coloured by its own truth; ``and``/``or`` stay dim.
    Compiling is the costly part, so it is shared by every node of the schema.
    """
    key = (id(c), params)
    hit = _TEMPLATES.get(key)
    if hit is not None and hit[0] is c:
        return hit[1]
    out: list[Part] = []

    def compiled(x: Condition) -> Fn3:
        return CompiledCondition(x, params).fn

    def walk(x: Condition) -> None:
        if isinstance(x, BoolLit | Ref | Compare):
            out.append((x, compiled(x)))
        elif isinstance(x, Not):
            if isinstance(x.operand, BoolLit | Ref | Compare):
                out.append((x, compiled(x)))
            else:
                fn = compiled(x)
                out.append(("not (", fn))
                walk(x.operand)
                out.append((")", fn))
        elif isinstance(x, And | Or):
            word = " and " if isinstance(x, And) else " or "
            mine = precedence(x)
            for i, item in enumerate(x.items):
                if i:
                    out.append((word, None))
                paren = precedence(item) <= mine
                if paren:
                    out.append(("(", None))
                walk(item)
                if paren:
                    out.append((")", None))
        else:  # pragma: no cover - the language has no other condition
            out.append((str(x), None))

    walk(c)
    if len(_TEMPLATES) > 4096:
        _TEMPLATES.clear()
    _TEMPLATES[key] = (c, out)
    return out


def _bind(parts: list[Part], env: dict[str, Const], ents: tuple[Any, ...],
          vals: tuple[Any, ...]) -> list[Seg]:
    """The template for one node: grounded text, evaluators bound to its arguments."""
    out: list[Seg] = []
    for x, fn in parts:
        text = x if isinstance(x, str) else format_condition(ground(x, env) if env else x)
        if fn is None:
            out.append((text, None))
        else:
            out.append((text, lambda d, fn=fn: bool(fn(d, ents, vals))))
    return out


def segments(c: Condition) -> list[Seg]:
    """A grounded condition cut into literals, each with its own evaluator."""
    return _bind(_template(c, ()), {}, (), ())


class NodeInfo:
    """What the view needs about a node that never changes, computed once and cached.

    Names come first and cheaply; the conditions (grounded, cut into literals, each
    compiled) only when the node is first drawn with them: most nodes of a big run
    are never on screen.
    """

    __slots__ = ("_conds", "_node", "call", "concrete", "loop", "path")

    def __init__(self, n: Any) -> None:
        self._node: Any = n
        self._conds: tuple[list[Seg] | None, str, list[Seg] | None, str,
                           list[tuple[str, str]]] | None = None
        if getattr(n, "plan", None) is not None:  # a live node
            self.concrete = bool(n.plan.schema.concrete)
            self.loop: str | None = n.loop.call if n.loop is not None else None
        else:  # a replayed node
            self.concrete = bool(n.concrete)
            self.loop = n.loop
        self.call: str = clean(n.call)
        self.path: str = n.path

    def _conditions(self) -> tuple[list[Seg] | None, str, list[Seg] | None, str,
                                   list[tuple[str, str]]]:
        c = self._conds
        if c is None:
            c = self._conds = _conditions(self._node)
            self._node = None  # nothing else needs it
        return c

    @property
    def pre(self) -> list[Seg] | None:
        """The precondition on the edge from the parent; None for ``true`` and the root."""
        return self._conditions()[0]

    @property
    def pre_text(self) -> str:
        return self._conditions()[1]

    @property
    def post(self) -> list[Seg] | None:
        return self._conditions()[2]

    @property
    def post_text(self) -> str:
        return self._conditions()[3]

    @property
    def reads(self) -> list[tuple[str, str]]:
        """World keys the node's conditions read."""
        return self._conditions()[4]


def _parse(text: str) -> Condition | None:
    from .parser import parse_condition

    try:
        c = parse_condition(text)
    except Exception:
        return None
    return c  # type: ignore[no-any-return]


def _conditions(n: Any) -> tuple[list[Seg] | None, str, list[Seg] | None, str,
                                 list[tuple[str, str]]]:
    plan = getattr(n, "plan", None)
    if plan is not None:  # a live node: the schema's conditions, bound to its arguments
        parent = n.parent
        pre: list[Seg] | None = None
        if n.pre is not None and parent is not None and n.pre.constant is not True:
            pparams = parent.plan.schema.params
            pre = _bind(_template(n.pre.source, pparams), binding(pparams, parent.vals),
                        parent.ents, parent.vals)
        params = plan.schema.params
        post = _bind(_template(plan.post.source, params), binding(params, n.vals), n.ents, n.vals)
        pre_text = "".join(t for t, _ in pre) if pre is not None else "true"
        return (pre, pre_text, post, "".join(t for t, _ in post),
                list(dict.fromkeys(n.reads())))
    # a replayed node: conditions come back as text, parsed again
    pre_t, post_t = getattr(n, "pre_text", None), getattr(n, "post_text", None)
    pre_c = _parse(pre_t) if pre_t and n.parent is not None else None
    post_c = _parse(post_t) if post_t else None
    if isinstance(pre_c, BoolLit) and pre_c.value:
        pre_c = None
    reads: list[tuple[str, str]] = []
    for c in (pre_c, post_c):
        if c is not None:  # grounded: every key names its entity, no parameter positions
            reads.extend(CompiledCondition(c, ()).reads(()))
    return (segments(pre_c) if pre_c is not None else None,
            format_condition(pre_c) if pre_c is not None else "true",
            segments(post_c) if post_c is not None else None,
            format_condition(post_c) if post_c is not None else (post_t or "?"),
            list(dict.fromkeys(reads)))


def node_info(n: Any) -> NodeInfo:
    """From a live :class:`~htnexec.tree.Node` or a replayed node alike."""
    return NodeInfo(n)


def condition_line(segs: list[Seg], data: Mapping[str, Any], line: Line | None = None) -> Line:
    """A condition with its true literals green and its false ones red."""
    t = line if line is not None else Line()
    for s, fn in segs:
        if fn is None:
            t.append(s, "dim")
            continue
        try:
            ok = fn(data)
        except Exception:  # a world mutated mid-read: draw it neutral this frame
            t.append(s)
            continue
        t.append(s, "green" if ok else "red")
    return t
