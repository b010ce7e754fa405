"""Folding: which nodes of the live trees fit the screen, and their tree guides.

Running, waiting and failed nodes (and the branches down to them) always stay in
view; the rest folds by levels until the picture fits the height.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any

from .tree import NodeState
from .viewsource import TreeRef

__all__ = ["ACTIVE", "Row", "Walk", "fold_rows"]

ACTIVE = frozenset({NodeState.RUNNING, NodeState.WAITING, NodeState.FAILED})
_NEVER = 99  # a fold level past every real one: "always shown"


@dataclass(slots=True)
class Row:
    """One line of the tree panel."""

    tree: TreeRef
    node: Any
    state: NodeState | None
    prefix: str
    hidden: int  # descendants folded under this line


class Walk:
    """One pass over a tree: states, what must stay in view, and fold levels.

    Fold levels, tried from 0 up until the picture fits the height: 0 shows
    everything; 1 folds accomplished subtrees; 2 folds disabled ones and shows
    finished trees as their root line; 3 shows idle trees as their root line and
    folds idle subtrees; 4 hides idle and finished trees behind one summary line;
    5 keeps only the branches down to running, waiting, failed or focused nodes.
    A node is drawn at level L when L <= vis[node].
    """

    __slots__ = ("active", "hist", "kids", "matched", "nodes", "parents", "size", "states", "vis",
                 "waiting")

    def __init__(self, ref: TreeRef, focus: Callable[[Any], bool] | None) -> None:
        # One preorder pass collects nodes, parents, children and states; two more
        # (bottom-up, top-down) decide what stays in view. Plain lists, no objects.
        nodes: list[Any] = []
        parents: list[int] = []
        states: list[NodeState | None] = []
        kids: list[list[int]] = []
        stack: list[tuple[Any, int]] = [(ref.root, -1)]
        pop, push = stack.pop, stack.append
        state_type = NodeState
        while stack:
            n, p = pop()
            i = len(nodes)
            nodes.append(n)
            parents.append(p)
            kids.append([])
            if p >= 0:
                kids[p].append(i)
            s = n.state
            states.append(s if type(s) is state_type else None)
            ch = n.children
            if ch:
                for c in reversed(ch):
                    push((c, i))
        count = len(nodes)
        kept = [False] * count
        size = [1] * count
        waiting: list[Any] = []
        finished = ref.finished
        matched = False
        for i in range(count):
            s = states[i]
            if s in ACTIVE and (not finished or s is NodeState.FAILED):
                kept[i] = True
                if s is NodeState.WAITING:
                    waiting.append(nodes[i])
            if focus is not None and focus(nodes[i]):
                kept[i] = matched = True
        for i in range(count - 1, 0, -1):  # children come after parents: sizes bottom-up
            p = parents[i]
            size[p] += size[i]
            if kept[i]:
                kept[p] = True
        vis = [0] * count
        active = kept[0]
        vis[0] = _NEVER if active else 3
        accomplished, disabled = NodeState.ACCOMPLISHED, NodeState.DISABLED
        for i in range(1, count):
            p = parents[i]
            if kept[i]:
                vis[i] = vis[p]
                continue
            sp = states[p]
            if kept[p]:
                fold = 5
            elif sp is accomplished:
                fold = 1
            elif sp is disabled or sp is None or finished:
                fold = 2
            else:
                fold = 3
            v = vis[p]
            vis[i] = v if v < fold else fold - 1
        hist = [0] * 7  # hist[L]: nodes drawn at level L and not at L + 1
        for v in vis:
            hist[v if v < 6 else 6] += 1
        self.nodes, self.parents, self.kids, self.states = nodes, parents, kids, states
        self.size, self.vis, self.waiting, self.active = size, vis, waiting, active
        self.hist = hist
        self.matched = matched

    def lines_at(self, level: int) -> int:
        return sum(self.hist[level:])


def fold_rows(ref: TreeRef, w: Walk, level: int) -> Iterator[Row]:
    """The rows of one tree at a fold level, with tree guides like ``├─``."""
    nodes, vis, size, states, kids = w.nodes, w.vis, w.size, w.states, w.kids

    def visit(i: int, prefix: str, conn: str) -> Iterator[Row]:
        shown = [c for c in kids[i] if vis[c] >= level]
        hidden = size[i] - 1 - sum(size[c] for c in shown)
        yield Row(ref, nodes[i], states[i], prefix + conn, hidden)
        below = prefix + ("" if not conn else ("   " if conn == "└─ " else "│  "))
        for j, c in enumerate(shown):
            yield from visit(c, below, "└─ " if j == len(shown) - 1 else "├─ ")

    if vis[0] >= level:
        yield from visit(0, "", "")
