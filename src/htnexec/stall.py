"""Why a tree cannot progress: the deepest enabled nodes and the conditions that hold them.

When a run stalls (nothing running, nothing scheduled, nothing that could change the
world) "nothing can run" is true but useless. What a task author needs is where the
tree stopped and which world values keep it there: for each enabled node that is not
accomplished and has no enabled child, the preconditions of its pending children that
are false, and the world keys those read, with their values.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Any

from .tree import ACCOMPLISHED, ENABLED, FAILED, RUNNING, WAITING, Node, Tree, split_path
from .world import World

__all__ = ["Blocker", "Pending", "blockers"]

_MISSING = "missing"


@dataclass(slots=True)
class Pending:
    """A child that cannot start: its precondition is false."""

    node: str
    """The child's path."""
    precondition: str
    reads: dict[str, Any] = field(default_factory=dict)
    """``entity.attr`` → the value the world holds (``"missing"`` when it holds none)."""

    def text(self) -> str:
        values = ", ".join(f"{k} = {_show(v)}" for k, v in self.reads.items())
        call = split_path(self.node)[-1]
        return f"{call}: precondition {self.precondition} is false" + (
            f" ({values})" if values else ""
        )


@dataclass(slots=True)
class Blocker:
    """An enabled node, not accomplished, none of whose children can run."""

    task: str
    node: str
    postcondition: str
    pending: list[Pending] = field(default_factory=list)
    failed: list[str] = field(default_factory=list)
    """Children that failed, each with its reason."""

    def lines(self) -> list[str]:
        """The blocker as lines a person reads: the node, then one line per child."""
        head = f"{self.node}: enabled, {self.postcondition} false, and no subtask can start"
        return [head] + [f"  {p.text()}" for p in self.pending] + [
            f"  {f}" for f in self.failed
        ]

    def to_dict(self) -> dict[str, Any]:
        return {"task": self.task, "node": self.node, "postcondition": self.postcondition,
                "pending": [{"node": p.node, "precondition": p.precondition,
                             "reads": dict(p.reads)} for p in self.pending],
                "failed": list(self.failed)}


def _show(v: Any) -> str:
    if v is _MISSING:
        return "missing"
    if isinstance(v, bool):
        return "true" if v else "false"
    text = repr(v)
    return text if len(text) <= 60 else text[:57] + "..."


def _frontier(tree: Tree) -> Iterator[Node]:
    """Enabled, unaccomplished nodes with no child enabled, running or waiting."""
    stack = [tree.root]
    while stack:
        n = stack.pop()
        if n.state is not ENABLED or n.concrete:
            continue
        kids = n.children or []
        active = [c for c in kids if c.state in (ENABLED, RUNNING, WAITING)]
        if active:
            stack.extend(reversed(active))
        else:
            yield n


def blockers(tree: Tree, world: World) -> list[Blocker]:
    """Where ``tree`` stopped, and the world values that keep it there."""
    out: list[Blocker] = []
    data = world.data
    for n in _frontier(tree):
        b = Blocker(tree.task, n.path, n.post_text)
        for c in n.children or []:
            if c.state is ACCOMPLISHED:
                continue
            if c.state is FAILED:
                b.failed.append(f"{c.call}: failed ({c.reason or 'no reason given'})")
                continue
            if c.pre is None or c.pre_ok:
                continue
            reads = {
                f"{e}.{a}": data.get(e, {}).get(a, _MISSING)
                for e, a in dict.fromkeys(c.pre.reads(n.ents))
            }
            b.pending.append(Pending(c.path, c.pre_text, reads))
        out.append(b)
    return out
