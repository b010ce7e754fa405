"""Live annotated trees: grounded schemata, each node with its state.

A tree is grown from a task call by the repository's compiled plans. Nodes are
lean (``__slots__``, two argument tuples, shared compiled conditions) so that
thousands can be live at once. Two rules keep recursive tasks finite:

- a subtask whose *schema* already appears among its ancestors is expanded
  lazily, only once it is enabled;
- a subtask whose *grounded call* equals an ancestor's is a loop back to that
  ancestor, never expanded: when it turns enabled it re-arms the ancestor
  ("a loop written as a task that re-enables itself", docs/executive.md).

Since arguments are constants with no arithmetic, there are finitely many
groundings, so every tree is finite.
"""

from __future__ import annotations

import enum
import itertools
from collections.abc import Iterator
from typing import TYPE_CHECKING, Any

from .conditions import CompiledCondition, CompiledEmphasis, entity_name
from .language import Call, Const, Schema, format_call

if TYPE_CHECKING:
    from .repository import Repository, SchemaPlan

__all__ = ["Node", "NodeState", "Tree", "split_path"]


class NodeState(enum.StrEnum):
    """The vocabulary of the whole library: what a node is doing now."""

    ENABLED = "enabled"
    """Every precondition on the branch from the root holds (and it is not accomplished)."""
    DISABLED = "disabled"
    """Some precondition on the branch does not hold."""
    ACCOMPLISHED = "accomplished"
    """Its postcondition holds; this takes precedence over everything else."""
    RUNNING = "running"
    """A concrete node whose primitive is executing."""
    WAITING = "waiting"
    """A concrete node that is enabled but needs a resource another node holds."""
    FAILED = "failed"
    """A concrete node whose primitive ran out of retries or raised."""


ENABLED = NodeState.ENABLED
DISABLED = NodeState.DISABLED
ACCOMPLISHED = NodeState.ACCOMPLISHED
RUNNING = NodeState.RUNNING
WAITING = NodeState.WAITING
FAILED = NodeState.FAILED

_TRUE_PRE: CompiledCondition | None = None


class Node:
    """One grounded schema in a tree."""

    __slots__ = (
        "_path",
        "alive",
        "attempts",
        "children",
        "emph",
        "emph_own",
        "ents",
        "failed",
        "index",
        "job",
        "lazy",
        "loop",
        "order",
        "parent",
        "plan",
        "post_fn",
        "post_ok",
        "pre",
        "pre_fn",
        "pre_ok",
        "prim",
        "reason",
        "state",
        "tree",
        "vals",
        "waiting_for",
    )

    def __init__(
        self,
        tree: Tree,
        parent: Node | None,
        index: int,
        plan: SchemaPlan,
        vals: tuple[Any, ...],
        pre: CompiledCondition | None,
        emph: CompiledEmphasis | None = None,
    ) -> None:
        self.tree = tree
        self.parent = parent
        self.index = index
        self.plan = plan
        self.vals = vals
        # Entity names equal the values when every argument is a name: share the tuple.
        if all(type(v) is str for v in vals):
            self.ents = vals
        else:
            self.ents = tuple(v if isinstance(v, str) else entity_name(v) for v in vals)
        self.pre = pre
        # The compiled closures themselves, one attribute away for the hot loops.
        self.pre_fn = pre.fn if pre is not None else None
        self.post_fn = plan.post.fn
        self.emph = emph  # the edge's emphasis (None: 0), and its value at the last evaluation
        self.emph_own = 0.0
        self.order: tuple[int, ...] = (*parent.order, index) if parent is not None else ()
        self.children: list[Node] | None = None
        self.loop: Node | None = None
        self.lazy = False
        self._path: str | None = None
        self.alive = True  # false once the executive forgot it (pruned or deallocated)
        self.state = DISABLED
        self.pre_ok = True
        self.post_ok = False
        # Runtime, used by the executive for concrete nodes.
        self.prim: Any = None
        self.job: Any = None
        self.attempts = 0
        self.failed = False
        self.reason: str | None = None
        self.waiting_for: str | None = None

    # ------------------------------------------------------------ naming

    @property
    def schema(self) -> Schema:
        return self.plan.schema

    @property
    def name(self) -> str:
        return self.plan.schema.name

    @property
    def args(self) -> tuple[Any, ...]:
        return self.vals

    @property
    def concrete(self) -> bool:
        return self.plan.schema.concrete

    @property
    def kind(self) -> str:
        return "loop" if self.loop is not None else self.plan.schema.kind

    @property
    def call(self) -> str:
        """The grounded call as text: ``take(b1)``."""
        return format_call(Call(self.name, tuple(Const(v) for v in self.vals)))

    @property
    def path(self) -> str:
        """``store(b1)/take(b1)/kr60_pick(b1)``: how events and logs name a node.

        Cached: every event names its node, and the name never changes.
        :func:`split_path` takes it apart again.
        """
        path = self._path
        if path is None:
            parent = self.parent
            path = self.call if parent is None else f"{parent.path}/{self.call}"
            self._path = path
        return path

    @property
    def pre_text(self) -> str:
        if self.pre is None or self.parent is None:
            return "true"
        return self.pre.text(self.parent.plan.schema.params, self.parent.vals)

    @property
    def post_text(self) -> str:
        return self.plan.post.text(self.plan.schema.params, self.vals)

    @property
    def expanded(self) -> bool:
        return self.children is not None

    def __repr__(self) -> str:
        return f"<Node {self.call} {self.state.value}>"

    def walk(self) -> Iterator[Node]:
        """This node and its expanded descendants, depth first in subtask order."""
        stack = [self]
        while stack:
            n = stack.pop()
            yield n
            if n.children:
                stack.extend(reversed(n.children))

    def ancestors(self) -> Iterator[Node]:
        n = self.parent
        while n is not None:
            yield n
            n = n.parent

    # ------------------------------------------------------------ conditions

    def eval_pre(self, data: Any) -> bool:
        """The edge's precondition in ``data``; one that cannot be evaluated is false."""
        pre = self.pre
        if pre is None:
            return True
        p = self.parent
        assert p is not None
        try:
            return bool(pre.fn(data, p.ents, p.vals))
        except Exception:
            return False

    def eval_post(self, data: Any) -> bool:
        """The postcondition in ``data``; one that cannot be evaluated is false."""
        try:
            return bool(self.plan.post.fn(data, self.ents, self.vals))
        except Exception:
            return False

    def reads(self) -> list[tuple[str, str]]:
        """The world keys this node's own conditions read (pre and emphasis on its edge,
        and post)."""
        keys = self.plan.post.reads(self.ents)
        if self.parent is not None:
            if self.pre is not None:
                keys = self.pre.reads(self.parent.ents) + keys
            if self.emph is not None:
                keys = self.emph.reads(self.parent.ents) + keys
        return keys

    @property
    def emphasis(self) -> float:
        """Its edge's emphasis plus its parent's (the whole path from the root)."""
        total, n = 0.0, self
        while n is not None:
            total += n.emph_own
            n = n.parent
        return total

    @property
    def emphasis_text(self) -> str | None:
        """The edge's emphasis, grounded, as written (None when it has none)."""
        if self.emph is None or self.parent is None:
            return None
        return self.emph.text(self.parent.plan.schema.params, self.parent.vals)

    def eval_emphasis(self, data: Any) -> float:
        """The edge's own emphasis in ``data`` (0 without one, or when it cannot be computed)."""
        emph = self.emph
        if emph is None:
            return 0.0
        p = self.parent
        try:
            return emph.fn(data, p.ents, p.vals)  # type: ignore[union-attr]
        except Exception:
            return 0.0

    def static_state(self) -> NodeState:
        """The state rule of docs/executive.md, from pre_ok/post_ok and the parent's state."""
        if self.post_ok:
            return ACCOMPLISHED
        if self.failed:
            return FAILED
        parent = self.parent
        if (parent is None or parent.state is ENABLED) and self.pre_ok:
            return ENABLED
        return DISABLED


class Tree:
    """One allocated task: a root node and how to grow it."""

    _serials = itertools.count(1)

    __slots__ = ("_order", "id", "repo", "root", "size", "status", "task")

    def __init__(self, repo: Repository, task: str, tree_id: int | None = None) -> None:
        schema, vals = repo.resolve(task)
        self.repo = repo
        self.id = tree_id if tree_id is not None else next(Tree._serials)
        self.status = "active"
        self.size = 0
        self.root = Node(self, None, 0, repo.plan(schema), vals, None)
        self.task = self.root.call
        self.size = 1
        self._order: list[Node] | None = None

    def grow(self, node: Node) -> list[Node]:
        """Create a node's children (not theirs); returns them. Idempotent."""
        if node.children is not None or node.loop is not None:
            return node.children or []
        plan = node.plan
        kids: list[Node] = []
        for k, child_schema in enumerate(plan.children):
            assert child_schema is not None, "repository checks guarantee subtasks exist"
            vals = tuple(
                node.vals[a] if isinstance(a, int) else a.value for a in plan.child_args[k]
            )
            pre = plan.pres[k]
            # An edge that is always true needs no evaluation: store it as "no condition".
            child = Node(self, node, k, self.repo.plan(child_schema), vals,
                         None if pre.constant is True else pre, plan.emphases[k])
            sig = child_schema.signature
            for anc in child.ancestors():
                if anc.plan.schema.signature == sig:
                    if anc.vals == vals:
                        child.loop = anc
                        break
                    child.lazy = True
            kids.append(child)
        node.children = kids
        self._order = None
        self.size += len(kids)
        return kids

    def recursive(self, node: Node) -> bool:
        """Whether a node's schema already appears above it (so it grows lazily)."""
        sig = node.plan.schema.signature
        return any(a.plan.schema.signature == sig for a in node.ancestors())

    def prune(self, node: Node) -> None:
        """Forget a lazily grown subtree (it grows again when needed)."""
        if node.children:
            self.size -= sum(1 for _ in node.walk()) - 1
        node.children = None
        self._order = None

    def grow_eager(self, node: Node | None = None) -> None:
        """Grow everything that is not recursive (done at allocation)."""
        stack = [node or self.root]
        while stack:
            n = stack.pop()
            if n.loop is None and n.children is None and not n.lazy:
                stack.extend(self.grow(n))

    def nodes(self) -> Iterator[Node]:
        return self.root.walk()

    def preorder(self) -> list[Node]:
        """Every grown node in tree order, as a list cached until the tree grows or shrinks."""
        order = self._order
        if order is None:
            order = self._order = list(self.root.walk())
        return order

    def find(self, call: str) -> Node:
        """The first node (tree order) whose grounded call is ``call``, e.g. ``take(b1)``."""
        for n in self.nodes():
            if n.call == call or n.path == call:
                return n
        raise KeyError(call)

    def __getitem__(self, call: str) -> Node:
        return self.find(call)

    def evaluate(self, data: Any) -> None:
        """Compute every state from scratch against world data (no side effects).

        Enabled lazy nodes are grown, as the executive would grow them.
        """
        stack = [self.root]
        while stack:
            n = stack.pop()
            n.pre_ok = n.eval_pre(data)
            n.post_ok = n.eval_post(data)
            n.emph_own = n.eval_emphasis(data)
            n.state = n.static_state()
            if n.children is None and n.loop is None and n.state is ENABLED:
                self.grow(n)
            if n.children:
                stack.extend(reversed(n.children))


def split_path(path: str) -> list[str]:
    """Split ``store(b1)/take(b1)`` at the slashes between calls, not inside quotes.

    >>> split_path('store("a/b")/take("a/b")')
    ['store("a/b")', 'take("a/b")']
    """
    parts: list[str] = []
    depth = 0
    quoted = escaped = False
    start = 0
    for i, ch in enumerate(path):
        if quoted:
            if escaped:
                escaped = False
            elif ch == "\\":
                escaped = True
            elif ch == '"':
                quoted = False
        elif ch == '"':
            quoted = True
        elif ch == "(":
            depth += 1
        elif ch == ")":
            depth -= 1
        elif ch == "/" and depth == 0:
            parts.append(path[start:i])
            start = i + 1
    parts.append(path[start:])
    return parts
