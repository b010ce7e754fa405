"""The executive: live trees, kept up to date and driven to their postconditions.

One :meth:`Executive.tick` does, in order:

1. read the sensors (backends that write the world on their own; a sensor that
   raises is an event and is called again after a back-off);
2. evaluate: re-evaluate only the conditions that read a changed world key,
   propagate state changes down the affected subtrees, grow lazy nodes that
   turned enabled, pre-empt running primitives whose node is no longer enabled,
   judge primitives that ended (retry or fail), deallocate accomplished roots;
3. dispatch: start enabled concrete nodes, arbitrating shared resources in tree
   order (older tree first, then subtask order, depth first);
4. step running primitives (a generator one step, a coroutine one loop turn).

Nothing here scans every node: a tick with nothing changed and nothing running
does a handful of dictionary checks, whatever the number of live nodes.

Between ticks, :meth:`Executive.run` waits for the next thing that can change
anything: on a simulated clock it jumps there; on the wall clock it sleeps until a
world write (from any thread), a primitive's wake time, an async primitive's
completion or the run's timeout, whichever comes first.
"""

from __future__ import annotations

import asyncio
import contextlib
import inspect
import itertools
import logging
import math
import random
import threading
import time
import traceback
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from .backends import Backend, Context, PrimitiveSpec, resolve_backends, signature_problem
from .clock import Clock, WallClock
from .errors import BackendError
from .events import Event, EventKind
from .language import Call, Const, format_call
from .repository import Repository
from .stall import Blocker, blockers

if TYPE_CHECKING:
    from .reloading import ReloadResult
from .tree import ACCOMPLISHED, DISABLED, ENABLED, FAILED, RUNNING, WAITING, Node, NodeState, Tree
from .world import _UNSET, World

__all__ = ["Executive", "RunResult"]

Subscriber = Callable[[Event], Any]

log = logging.getLogger("htnexec")

SENSOR_BACKOFF = 0.05
"""Seconds before a sensor that raised is called again; doubled per failure in a row."""
SENSOR_BACKOFF_MAX = 5.0
ASYNC_HOLD_WARNING = 10.0
"""Wall seconds a simulated clock may wait for coroutines alone before it says so."""


def error_text(e: BaseException) -> str:
    """``Type: message``, even for an exception whose ``__str__`` raises."""
    try:
        return f"{type(e).__name__}: {e}"
    except Exception:
        return f"{type(e).__name__} (its message could not be shown)"


def safe_repr(value: object, limit: int = 200) -> str:
    """``repr(value)``, shortened, even for an object whose ``__repr__`` raises."""
    try:
        text = repr(value)
    except Exception:
        return f"<{type(value).__name__} object (its repr raised)>"
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _called_wrong(e: TypeError) -> bool:
    """Whether a TypeError came from the call itself (wrong signature), not from its body."""
    tb = e.__traceback__
    return tb is not None and tb.tb_next is None


class Job:
    """A primitive in execution."""

    __slots__ = (
        "ctx", "deadline", "gen", "node", "spec", "started", "task", "tick", "wake",
        "wall_deadline",
    )

    def __init__(self, node: Node, spec: PrimitiveSpec, ctx: Context, tick: int) -> None:
        self.node = node
        self.spec = spec
        self.ctx = ctx
        self.gen: Any = None
        self.task: asyncio.Task[Any] | None = None
        self.wake = 0.0
        self.tick = tick
        self.started = ctx.executive.clock.now()
        self.deadline: float | None = None  # clock time the attempt times out at
        self.wall_deadline: float | None = None  # the same for a coroutine under a sim clock


@dataclass
class RunResult:
    """How :meth:`Executive.run` ended."""

    ticks: int
    time: float
    accomplished: list[str] = field(default_factory=list)
    failed: list[str] = field(default_factory=list)
    remaining: list[str] = field(default_factory=list)
    stalled: bool = False
    """Nothing could run and nothing could change: ``blocked`` says what waits for what."""
    timed_out: bool = False
    """The run's ``timeout`` came first."""
    blocked: list[Blocker] = field(default_factory=list)
    """For a stalled run, per remaining tree: its deepest enabled nodes and what holds them."""

    @property
    def ok(self) -> bool:
        return not self.failed and not self.remaining

    @property
    def reason(self) -> str:
        """Why the run ended: ``done``, ``stalled``, ``timeout`` or ``stopped``.

        ``stopped`` covers ``max_ticks`` and ``until()``; ``done`` means no tree is
        left, accomplished or failed (``ok`` tells which).
        """
        if self.stalled:
            return "stalled"
        if self.timed_out:
            return "timeout"
        return "stopped" if self.remaining else "done"


def _key(n: Node) -> tuple[int, tuple[int, ...]]:
    return (n.tree.id, n.order)


class Executive:
    """Allocates tasks as live trees and executes them through backends.

    >>> repo = Repository.from_text("schema(hello(X), <>, X.greeted).")
    >>> greet = lambda ctx: ctx.world.set(ctx.args[0], "greeted", True)
    >>> ex = Executive(repo, backends=[{"hello": greet}])
    >>> tree = ex.allocate("hello(world)")
    >>> ex.run(max_ticks=10).ok, tree.root.state.value
    (True, 'accomplished')
    """

    # Slots: attribute reads on the tick's paths stay fast however many the class grows.
    __slots__ = (
        "__weakref__",
        "_checked",
        "_doomed",
        "_emphatic",
        "_ended",
        "_has_failures",
        "_held_noted",
        "_held_since",
        "_holders",
        "_ids",
        "_jobs",
        "_loop",
        "_marked",
        "_period",
        "_ready",
        "_released",
        "_reload_request",
        "_run_sink",
        "_sensor_fails",
        "_sensor_hold",
        "_sensor_labels",
        "_sensor_wake",
        "_subs",
        "_suspect",
        "_waiting",
        "_wakeup",
        "_watch",
        "backends",
        "clock",
        "default_retries",
        "emphasis_margin",
        "finished_trees",
        "keep_finished",
        "primitives",
        "random",
        "rate",
        "repo",
        "sensors",
        "ticks",
        "trees",
        "world",
    )

    def __init__(
        self,
        repo: Repository,
        backends: Iterable[Any] = (),
        world: World | None = None,
        clock: Clock | None = None,
        seed: int | None = 0,
        retries: int = 2,
        keep_finished: int | None = 1000,
        rate: float = 100.0,
        emphasis_margin: float | None = None,
    ) -> None:
        if not rate > 0:
            raise ValueError(f"rate must be a positive number of ticks per second, not {rate!r}")
        self.repo = repo
        self.world = world if world is not None else World()
        self.backends: list[Backend] = resolve_backends(backends)
        self.primitives: dict[str, PrimitiveSpec] = {}
        for b in self.backends:
            for name, spec in b.primitives.items():
                self.primitives.setdefault(name, spec)
        self.sensors = [b.sensor for b in self.backends if b.sensor is not None]
        self._sensor_labels = [b.label for b in self.backends if b.sensor is not None]
        self._sensor_fails: dict[int, int] = {}  # sensor index → failures in a row
        self._sensor_hold: dict[int, float] = {}  # sensor index → not called before
        if clock is None:
            clock = next((b.clock for b in self.backends if b.clock is not None), None)
        self.clock: Clock = clock if clock is not None else WallClock()
        self.random = random.Random(seed)
        self.emphasis_margin = emphasis_margin
        """Pre-empt a running holder for a waiter whose emphasis exceeds its own by more
        than this (None: never; arbitration alone still favours emphasis)."""
        self._emphatic = False  # whether any live node has an emphasis
        self.rate = float(rate)
        """Ticks per second on the wall clock when a primitive asks for "the next tick"."""
        self._period = 1.0 / self.rate
        self._wakeup = threading.Event()
        self._reload_request: tuple[list[str] | None, bool] | None = None
        self._held_since: float | None = None  # wall time coroutines alone began holding a sim
        self._held_noted = 0.0
        self.default_retries = retries
        self.ticks = 0
        self.trees: dict[int, Tree] = {}
        # The most recent deallocated trees, for inspection; bounded so that a task
        # allocating forever (Algorithm 1's loop) runs in bounded memory.
        self.finished_trees: list[Tree] = []
        self.keep_finished = keep_finished
        self._run_sink: list[Tree] | None = None
        self._ids = itertools.count(1)
        self._watch: dict[tuple[str, str], list[Node]] = {}
        self._marked: dict[Node, None] = {}
        self._ready: dict[Node, None] = {}
        self._jobs: dict[Node, Job] = {}
        self._ended: dict[Node, str] = {}
        self._holders: dict[str, Node] = {}
        self._waiting: dict[str, list[Node]] = {}
        self._released: dict[str, None] = {}
        self._doomed: dict[Tree, str] = {}
        self._suspect: dict[Tree, None] = {}
        self._has_failures: dict[Tree, None] = {}  # trees with a failed node, until they leave
        self._sensor_wake: float | None = None
        self._subs: list[Subscriber] = []
        self._loop: asyncio.AbstractEventLoop | None = None
        self._checked: set[tuple[str, int]] = set()

    # ------------------------------------------------------------ observers

    def subscribe(self, fn: Subscriber) -> Callable[[], None]:
        """Call ``fn(event)`` for every event; returns an unsubscribe function."""
        self._subs.append(fn)
        return lambda: self._subs.remove(fn)

    def _emit(self, kind: EventKind, node: Node | None = None, **kw: Any) -> None:
        ev = Event(
            kind, self.ticks, round(self.clock.now(), 6),
            node.tree.id if node is not None else kw.pop("tree", 0),
            node.path if node is not None else kw.pop("path", ""), **kw,
        )
        for fn in self._subs:
            fn(ev)

    # ------------------------------------------------------------ allocation

    def allocate(self, task: str, *args: object) -> Tree:
        """Ground ``task`` (like ``"store(b1)"``) into a live tree; usable at any time.

        With ``args``, ``task`` is the name and they are its arguments, as values:
        ``allocate("store", "b-1")`` grounds ``store("b-1")``, quoting what the
        language cannot write bare (an id with a dash, a space, a capital).
        """
        if args:
            task = format_call(Call(task, tuple(Const(a) for a in args)))
        return self._adopt(self._ground(task))

    def _ground(self, task: str) -> Tree:
        """A grown tree for ``task``, its primitives checked; not live yet."""
        tree = Tree(self.repo, task, next(self._ids))
        self._check_primitives(tree)
        tree.grow_eager()
        return tree

    def _adopt(self, tree: Tree) -> Tree:
        """Make a grounded tree live: listed, announced, its nodes watched."""
        self.trees[tree.id] = tree
        if self._subs:
            self._emit(EventKind.ALLOCATED, tree.root, data={"task": tree.task})
        for n in tree.nodes():
            self._register(n)
        return tree

    def _check_primitives(self, tree: Tree) -> None:
        sig = tree.root.plan.schema.signature
        if sig in self._checked:
            return
        stack, seen = [tree.root.plan.schema], {sig}
        while stack:
            s = stack.pop()
            if s.concrete and self.lookup_primitive(s.name) is None:
                searched = ", ".join(b.label for b in self.backends) or "none given"
                raise BackendError(
                    f"task {tree.task}: no backend provides primitive {s.name!r} "
                    f"(concrete schema at {s.span.file}:{s.span.line}); "
                    f"backends searched: {searched}"
                )
            for e in reversed(s.entries):  # depth first in subtask order: report the first
                child = self.repo.schemata.get(e.call.signature)
                if child is not None and child.signature not in seen:
                    seen.add(child.signature)
                    stack.append(child)
        self._checked.add(sig)

    def lookup_primitive(self, name: str) -> PrimitiveSpec | None:
        """The first backend's primitive of that name (backends are searched in order)."""
        spec = self.primitives.get(name)
        if spec is None:
            for b in self.backends:
                spec = b.lookup(name)
                if spec is not None:
                    self.primitives[name] = spec
                    break
        return spec

    def _register(self, n: Node) -> None:
        if n.plan.schema.concrete:
            n.prim = self.primitives[n.name]
        if n.emph is not None:
            self._emphatic = True
        watch = self._watch
        for key in n.reads():
            lst = watch.get(key)
            if lst is None:
                watch[key] = [n]
            else:
                lst.append(n)
        n.state = None  # type: ignore[assignment]  # the first evaluation reports "from nothing"
        self._marked[n] = None

    def _unregister(self, n: Node, reason: str) -> None:
        n.alive = False
        if n.job is not None:
            self._cancel(n, reason)
        for key in n.reads():
            lst = self._watch.get(key)
            if lst is not None:
                try:
                    lst.remove(n)
                except ValueError:
                    pass
                if not lst:
                    del self._watch[key]
        self._marked.pop(n, None)
        self._ready.pop(n, None)
        self._ended.pop(n, None)
        if n.waiting_for is not None:
            self._unwait(n)

    def deallocate(self, tree: Tree, reason: str = "removed") -> None:
        """Take a tree out of the executive, stopping whatever it runs."""
        if self.trees.pop(tree.id, None) is None:
            return
        self._has_failures.pop(tree, None)
        for n in list(tree.nodes()):
            self._unregister(n, f"deallocated: {reason}")
        if tree.status == "active":
            tree.status = reason
        done = self.finished_trees
        done.append(tree)
        keep = self.keep_finished
        if keep is not None and len(done) > keep:
            del done[: len(done) - keep]
        if self._run_sink is not None:
            self._run_sink.append(tree)
        if self._subs:
            self._emit(EventKind.DEALLOCATED, tree.root, reason=reason)

    # ------------------------------------------------------------ reloading

    def reload(self, paths: Iterable[str] | None = None, reground: bool = False) -> ReloadResult:
        """Re-read the task files (``paths``, or those the repository came from).

        With errors nothing changes and the result lists them. When clean, trees
        allocated from now on use the new schemata; with ``reground`` live trees are
        grounded again too, keeping the running primitives of nodes that still exist.
        Call it between ticks; from another thread, use :meth:`request_reload`.
        """
        from .reloading import reload

        return reload(self, paths, reground)

    def request_reload(self, paths: Iterable[str] | None = None, reground: bool = False) -> None:
        """Ask a running :meth:`run` for a reload before its next tick. Safe from any thread."""
        self._reload_request = (list(paths) if paths is not None else None, reground)
        wake = self.world._wake
        if wake is not None:
            wake()

    # ------------------------------------------------------------ the tick

    def tick(self) -> None:
        """Evaluate, dispatch and step once (see the module docstring)."""
        self.ticks += 1
        if self.sensors:
            self._sense()
        self._evaluate()
        if self._ready or self._released:
            self._dispatch()
        if self._jobs:
            self._step_jobs()
        if self._suspect:
            self._check_stuck()
        step = getattr(self.clock, "step", 0.0)
        if step:
            self.clock.advance(step)

    def _sense(self) -> None:
        wake: float | None = None
        hold = self._sensor_hold
        for i, sense in enumerate(self.sensors):
            if hold:
                until = hold.get(i)
                if until is not None:
                    if self.clock.now() < until:
                        wake = until if wake is None else min(wake, until)
                        continue
                    del hold[i]
            try:
                t = sense(self)
            except Exception as e:  # a sensor's fault is news, not the end of the run
                until = self._sensor_failed(i, e)
                wake = until if wake is None else min(wake, until)
                continue
            if self._sensor_fails:
                self._sensor_fails.pop(i, None)
            if isinstance(t, int | float) and not isinstance(t, bool):
                wake = t if wake is None else min(wake, t)
        self._sensor_wake = wake

    def _sensor_failed(self, i: int, e: Exception) -> float:
        fails = self._sensor_fails[i] = self._sensor_fails.get(i, 0) + 1
        delay = min(SENSOR_BACKOFF * 2 ** (fails - 1), SENSOR_BACKOFF_MAX)
        until = self._sensor_hold[i] = self.clock.now() + delay
        label = self._sensor_labels[i]
        text = error_text(e)
        log.warning("sensor %s failed (%s); called again in %.2f s", label, text, delay)
        if self._subs:
            tb = "".join(traceback.format_exception(type(e), e, e.__traceback__))
            self._emit(EventKind.SENSOR_FAILED, reason=text,
                       data={"sensor": label, "failures": fails, "retry_in": delay,
                             "traceback": tb})
        return until

    def reevaluate(self) -> None:
        """Re-evaluate every condition of every live node (normally never needed).

        One pass over each tree's cached tree order (parents before children) with
        states computed inline. At the first state that changes, the rest of that
        tree goes through the incremental path, which handles growth and pruning.
        """
        data = self.world.data
        marked = self._marked
        for tree in list(self.trees.values()):
            nodes = tree.preorder()
            for k, n in enumerate(nodes):
                pre_fn = n.pre_fn
                try:
                    if pre_fn is None:
                        pre_ok = True
                    else:
                        p = n.parent
                        pre_ok = bool(pre_fn(data, p.ents, p.vals))  # type: ignore[union-attr]
                    post_ok = bool(n.post_fn(data, n.ents, n.vals))
                except Exception:  # the incremental path reports it
                    for m in nodes[k:]:
                        marked[m] = None
                    break
                n.pre_ok = pre_ok
                n.post_ok = post_ok
                if n.emph is not None:
                    n.emph_own = n.eval_emphasis(data)
                if post_ok:
                    new = ACCOMPLISHED
                elif n.failed:
                    new = FAILED
                else:
                    p = n.parent
                    en = pre_ok and (p is None or p.state is ENABLED)
                    job = n.job
                    if job is not None and (en or not job.spec.preemptible):
                        new = RUNNING
                    elif en:
                        new = ENABLED if n.waiting_for is None else WAITING
                    else:
                        new = DISABLED
                if new is not n.state:
                    for m in nodes[k:]:
                        marked[m] = None
                    break
        self._evaluate()

    def _evaluate(self) -> None:
        changes = self.world.take_changes()
        if changes:
            watch = self._watch
            marked = self._marked
            for key in changes:
                lst = watch.get(key)
                if lst is not None:
                    for n in lst:
                        marked[n] = None
            if self._subs:
                data = self.world.data
                rows = [
                    [e, a, None if old is _UNSET else old, data.get(e, {}).get(a)]
                    for (e, a), old in changes.items()
                ]
                self._emit(EventKind.WORLD, data={"changes": rows})
        while self._marked:
            batch = sorted(self._marked, key=_key) if len(self._marked) > 1 else list(self._marked)
            self._marked = {}
            data = self.world.data
            for n in batch:
                pre = n.pre
                try:
                    if pre is None:
                        n.pre_ok = True
                    else:
                        p = n.parent
                        n.pre_ok = bool(pre.fn(data, p.ents, p.vals))  # type: ignore[union-attr]
                    n.post_ok = bool(n.post_fn(data, n.ents, n.vals))
                except Exception:  # a world value that cannot be tested: false, and said
                    self._condition_failed(n)
                if n.emph is not None:
                    n.emph_own = n.eval_emphasis(data)
            for n in batch:
                if n.alive and n.tree.status == "active":
                    self._refresh(n)
        if changes and self.emphasis_margin is not None and self._waiting and self._emphatic:
            self._check_emphasis()  # emphasis values may have moved
        if self._ended:
            ended, self._ended = self._ended, {}
            for n, outcome in ended.items():
                self._judge(n, outcome)
        if self._doomed:
            doomed, self._doomed = self._doomed, {}
            for tree, why in doomed.items():
                if why == "accomplished" and self._subs:
                    self._emit(EventKind.ACCOMPLISHED, tree.root)
                self.deallocate(tree, why)

    def _condition_failed(self, n: Node) -> None:
        """Evaluate each of a node's conditions apart; one that raises counts as false."""
        data = self.world.data
        p = n.parent
        try:
            n.pre_ok = n.pre is None or bool(n.pre.fn(data, p.ents, p.vals))  # type: ignore[union-attr]
        except Exception as e:
            n.pre_ok = False
            self._report_condition(n, "pre", n.pre_text, e)
        try:
            n.post_ok = bool(n.post_fn(data, n.ents, n.vals))
        except Exception as e:
            n.post_ok = False
            self._report_condition(n, "post", n.post_text, e)

    def _report_condition(self, n: Node, which: str, text: str, e: Exception) -> None:
        why = f"cannot evaluate {text} ({error_text(e)}); it counts as false"
        log.warning("%s: %s", n.path, why)
        if self._subs:
            self._emit(EventKind.CONDITION_FAILED, n, reason=why, data={"condition": which})

    def _state_of(self, n: Node) -> NodeState:
        if n.post_ok:
            return ACCOMPLISHED
        if n.failed:
            return FAILED
        p = n.parent
        enabled = n.pre_ok and (p is None or p.state is ENABLED)
        job = n.job
        if job is not None and (enabled or not job.spec.preemptible):
            return RUNNING
        if enabled:
            return WAITING if n.waiting_for is not None else ENABLED
        return DISABLED

    def _refresh(self, n: Node) -> None:
        old = n.state
        new = self._state_of(n)
        if new is old:
            return
        n.state = new
        if self._subs:
            data = None
            if new is WAITING:
                holder = self._holders.get(n.waiting_for)  # type: ignore[arg-type]
                data = {"resource": n.waiting_for, "holder": holder.path if holder else None}
            self._emit(EventKind.STATE, n, old=old.value if old else None, new=new.value,
                       data=data)
        if n.parent is None and new is ACCOMPLISHED:
            n.tree.status = "accomplished"
            self._doomed[n.tree] = "accomplished"
        if n.plan.schema.concrete:
            self._concrete_changed(n, new)
        else:
            self._abstract_changed(n, new)
        kids = n.children
        if kids and ((old is ENABLED) != (new is ENABLED)):
            for c in kids:
                self._refresh(c)

    def _concrete_changed(self, n: Node, new: NodeState) -> None:
        if new is ENABLED:
            if n.job is None:
                self._ready[n] = None
            return
        if new is RUNNING or new is WAITING:
            return
        # DISABLED, ACCOMPLISHED or FAILED: stop wanting, stop running.
        self._ready.pop(n, None)
        if n.waiting_for is not None:
            self._unwait(n)
        job = n.job
        if job is not None and job.spec.preemptible:
            self._cancel(n, self._why_not(n))
        if new is ACCOMPLISHED:
            n.attempts = 0

    def _abstract_changed(self, n: Node, new: NodeState) -> None:
        tree = n.tree
        if new is ENABLED:
            if n.loop is not None:
                self._rearm(n.loop, n)
            elif n.children is None:
                for c in tree.grow(n):
                    self._register(c)
        elif n.lazy and n.children:
            # A recursive subtree that is not wanted now is forgotten: memory stays bounded.
            gone = list(n.walk())[1:]
            for c in gone:
                self._unregister(c, "pruned")
            tree.prune(n)
            if self._subs:
                self._emit(EventKind.PRUNED, n, data={"nodes": len(gone)})

    def _rearm(self, target: Node, via: Node) -> None:
        for m in target.walk():
            if m.failed or m.attempts:
                m.failed = False
                m.attempts = 0
                m.reason = None
                self._marked[m] = None
        if self._subs:
            self._emit(EventKind.LOOP, via, data={"target": target.path})

    def _why_not(self, n: Node) -> str:
        if n.post_ok:
            return f"accomplished: {n.post_text} holds"
        m: Node | None = n
        while m is not None:
            if m.post_ok and m is not n:
                return f"{m.call} is accomplished"
            if not m.pre_ok:
                return f"disabled: precondition {m.pre_text} of {m.call} is false"
            m = m.parent
        return "disabled"

    # ------------------------------------------------------------ outcomes

    def _judge(self, n: Node, outcome: str) -> None:
        """A primitive ended: retry it, or fail the node, if its postcondition is still false."""
        if n.tree.status != "active" or n.post_ok or n.state is not ENABLED:
            return
        n.attempts += 1
        spec: PrimitiveSpec = n.prim
        limit = spec.retries if spec.retries is not None else self.default_retries
        if n.attempts > limit or outcome == "definition":
            n.failed = True
            n.reason = n.reason or f"{n.post_text} still false after {n.attempts} attempt(s)"
            self._ready.pop(n, None)
            self._refresh(n)
            if self._subs:
                self._emit(EventKind.FAILED, n, primitive=spec.name, reason=n.reason)
            self._suspect[n.tree] = None
            self._has_failures[n.tree] = None
        elif self._subs:
            self._emit(EventKind.RETRY, n, primitive=spec.name,
                       reason=n.reason or f"{n.post_text} still false",
                       data={"attempt": n.attempts})

    def _check_stuck(self) -> None:
        suspects, self._suspect = self._suspect, {}
        for tree in suspects:
            if tree.status != "active":
                continue
            busy = any(
                n.job is not None or n in self._ready or n.waiting_for is not None
                for n in tree.nodes()
            )
            if not busy and not self._marked and not self.world.dirty:
                tree.status = "failed"
                if self._subs:
                    failed = [n.path for n in tree.nodes() if n.failed]
                    self._emit(EventKind.TREE_FAILED, tree.root, reason="no node can progress",
                               data={"failed": failed})
                self.deallocate(tree, "failed")

    # ------------------------------------------------------------ dispatch

    def _unwait(self, n: Node) -> None:
        lst = self._waiting.get(n.waiting_for)  # type: ignore[arg-type]
        if lst is not None:
            try:
                lst.remove(n)
            except ValueError:
                pass
        n.waiting_for = None

    def _wait(self, n: Node, resource: str) -> None:
        lst = self._waiting.setdefault(resource, [])
        k = _key(n)
        lo, hi = 0, len(lst)
        while lo < hi:  # insort by tree order
            mid = (lo + hi) // 2
            if _key(lst[mid]) < k:
                lo = mid + 1
            else:
                hi = mid
        lst.insert(lo, n)
        n.waiting_for = resource
        self._refresh(n)
        if self.emphasis_margin is not None and self._emphatic:
            self._check_emphasis()  # a new waiter may outrank the holder

    def _dispatch(self) -> None:
        holders = self._holders
        while True:
            for r in list(self._released):
                del self._released[r]
                lst = self._waiting.get(r)
                if r not in holders and lst:
                    n = lst.pop(self._first_waiter(lst) if self._emphatic else 0)
                    n.waiting_for = None
                    self._ready[n] = None
            if not self._ready:
                return
            if len(self._ready) == 1:
                batch = list(self._ready)
            elif self._emphatic:  # the most emphasis first; ties in tree order
                batch = sorted(self._ready, key=lambda n: (-n.emphasis, _key(n)))
            else:
                batch = sorted(self._ready, key=_key)
            self._ready = {}
            woken: list[str] = []
            for n in batch:
                if n.job is not None or n.tree.status != "active":
                    continue
                if n.state is not ENABLED and n.state is not WAITING:
                    continue
                blocker = next((r for r in n.prim.resources if r in holders), None)
                if blocker is not None:
                    was = n.waiting_for
                    self._wait(n, blocker)
                    if was is None:
                        woken.extend(r for r in n.prim.resources if r not in holders)
                else:
                    self._start(n)
            # A free resource whose first waiter was blocked elsewhere goes to the next one.
            again = [r for r in woken if r not in holders and self._waiting.get(r)]
            if not again:
                return
            for r in again:
                self._released[r] = None

    @staticmethod
    def _first_waiter(waiters: list[Node]) -> int:
        """The waiter with the most emphasis (the first in tree order among equals)."""
        best, top = 0, waiters[0].emphasis
        for i in range(1, len(waiters)):
            e = waiters[i].emphasis
            if e > top:
                best, top = i, e
        return best

    def _check_emphasis(self) -> None:
        """Pre-empt holders that a waiter outranks by more than the margin (opt-in)."""
        margin = self.emphasis_margin
        for r, lst in list(self._waiting.items()):
            holder = self._holders.get(r)
            if not lst or holder is None or holder.job is None:
                continue
            if not holder.job.spec.preemptible:
                continue
            rival = lst[self._first_waiter(lst)]
            mine, theirs = holder.emphasis, rival.emphasis
            if theirs > mine + margin:  # type: ignore[operator]
                self._cancel(holder, f"pre-empted by {rival.path} for {r} (emphasis "
                                     f"{theirs:g} > {mine:g} + margin {margin:g})")

    def _start(self, n: Node) -> None:
        spec: PrimitiveSpec = n.prim
        ctx = Context(self, n, spec, n.attempts + 1)
        job = Job(n, spec, ctx, self.ticks)
        for r in spec.resources:
            self._holders[r] = n
        n.job = job
        n.waiting_for = None
        self._jobs[n] = job
        self._refresh(n)
        if self._subs:
            data = {"attempt": ctx.attempt, "resources": list(spec.resources)}
            if self._emphatic:
                data["emphasis"] = n.emphasis
            self._emit(EventKind.STARTED, n, primitive=spec.name, data=data)
        try:
            result = spec.fn(ctx)
        except TypeError as e:
            if _called_wrong(e):  # the code is wrong, not the world: no retry
                self._end(job, "definition", signature_problem(spec, e))
            else:
                self._end(job, "error", error_text(e))
            return
        except Exception as e:  # a primitive's exception fails its node, not the executive
            self._end(job, "error", error_text(e))
            return
        timeout = spec.timeout
        if inspect.isgenerator(result):
            job.gen = result
            if timeout is not None:
                job.deadline = job.started + timeout
            self._step(job)
        elif inspect.iscoroutine(result):
            loop = self._event_loop()
            job.task = loop.create_task(result)
            if timeout is not None:
                if self.clock.simulated:  # a coroutine's awaits take wall time
                    job.wall_deadline = time.monotonic() + timeout
                else:
                    job.deadline = job.started + timeout
        else:
            self._finish_value(job, result)

    def _finish_value(self, job: Job, value: Any) -> None:
        if value is None or value is True:
            self._end(job, "ok")
        elif value is False:
            self._end(job, "false", "primitive returned False")
        else:
            self._end(job, "error",
                      f"primitive returned {type(value).__name__} {safe_repr(value)}; "
                      "return None, True or False (or yield to take several ticks)")

    def _step(self, job: Job) -> None:
        try:
            y = job.gen.send(None)
        except StopIteration as stop:
            self._finish_value(job, stop.value)
            return
        except Exception as e:
            self._end(job, "error", error_text(e))
            return
        if y is None:  # the next tick: at once in a simulation, at `rate` on the wall
            job.wake = 0.0 if self.clock.simulated else self.clock.now() + self._period
        elif isinstance(y, int | float) and not isinstance(y, bool) and y >= 0:
            job.wake = self.clock.now() + y
        else:
            job.gen.close()
            self._end(job, "error",
                      f"primitive yielded {type(y).__name__} {safe_repr(y)}; yield nothing "
                      "(one tick) or a number of seconds to wait")

    def _step_jobs(self) -> None:
        now = self.clock.now()
        tick = self.ticks
        has_async = False
        for job in list(self._jobs.values()):
            if job.node.job is not job:
                continue
            if job.deadline is not None and now >= job.deadline:
                self._time_out(job)
            elif job.gen is not None:
                if job.tick != tick and job.wake <= now:
                    self._step(job)
            elif job.task is not None:
                if job.wall_deadline is not None and time.monotonic() >= job.wall_deadline:
                    self._time_out(job)
                else:
                    has_async = True
        if has_async:
            loop = self._event_loop()
            loop.call_soon(loop.stop)
            loop.run_forever()
            self._collect_async()

    def _collect_async(self) -> None:
        for job in list(self._jobs.values()):
            task = job.task
            if task is not None and task.done():
                if task.cancelled():
                    self._end(job, "error", "coroutine was cancelled")
                elif task.exception() is not None:
                    e = task.exception()
                    self._end(job, "error", error_text(e))
                else:
                    self._finish_value(job, task.result())

    def _end(self, job: Job, outcome: str, detail: str | None = None) -> None:
        n = job.node
        self._held_since = None
        if self._jobs.get(n) is job:
            del self._jobs[n]
        n.job = None
        for r in job.spec.resources:
            if self._holders.get(r) is n:
                del self._holders[r]
                self._released[r] = None
        n.reason = detail
        if self._subs:
            self._emit(EventKind.FINISHED, n, primitive=job.spec.name, reason=detail,
                       data={"outcome": outcome})
        self._ended[n] = outcome
        self._marked[n] = None
        if n.tree in self._has_failures:  # may it be stuck now? checked at the end of the tick
            self._suspect[n.tree] = None

    def _time_out(self, job: Job) -> None:
        """The attempt ran past its primitive's timeout: cancelled, and a failed attempt."""
        n = job.node
        why = f"timed out after {job.spec.timeout:g} s"
        self._cancel(n, why)
        n.reason = f"{job.spec.name} {why}"
        self._ended[n] = "timeout"

    def _cancel(self, n: Node, reason: str) -> None:
        job = n.job
        if job is None:
            return
        del self._jobs[n]
        n.job = None
        job.ctx._cancelled = True
        problem = None
        if job.gen is not None:
            try:
                job.gen.close()
            except Exception as e:
                problem = error_text(e)
        if job.task is not None and not job.task.done():
            job.task.cancel()
            loop = self._event_loop()
            loop.call_soon(loop.stop)
            loop.run_forever()
        hook = job.spec.on_cancel
        if hook is not None:
            try:
                hook(job.ctx)
            except Exception as e:
                problem = f"cancel hook raised {error_text(e)}"
        for r in job.spec.resources:
            if self._holders.get(r) is n:
                del self._holders[r]
                self._released[r] = None
        if self._subs:
            self._emit(EventKind.CANCELLED, n, primitive=job.spec.name, reason=reason,
                       data={"problem": problem} if problem else None)
        self._marked[n] = None

    def _event_loop(self) -> asyncio.AbstractEventLoop:
        if self._loop is None:
            self._loop = asyncio.new_event_loop()
        return self._loop

    # ------------------------------------------------------------ running

    @property
    def busy(self) -> bool:
        """Whether the next tick has something to do right away."""
        return bool(
            self._marked or self._ready or self._released or self._ended or self.world.dirty
            or any(j.gen is not None and j.wake <= self.clock.now() for j in self._jobs.values())
        )

    def run(
        self,
        max_ticks: int | None = None,
        until: Callable[[], bool] | None = None,
        timeout: float | None = None,
        wait_for_world: bool = False,
    ) -> RunResult:
        """Tick until every tree is accomplished or failed, or the run is stopped.

        Stopped by ``until()`` turning true, ``max_ticks`` ticks, ``timeout`` seconds of
        the executive's clock, or a stall (nothing running, nothing scheduled, nothing
        that could change the world). Between ticks it waits for the next moment that
        can change anything: a simulated clock jumps there; on the wall clock the
        thread sleeps and wakes at once on a world write from any thread, a
        primitive's wake time (``yield SECONDS``; a bare ``yield`` is the next tick, at
        ``rate``), an async primitive's completion, a sensor's wake time (a sensor
        that gives none is polled at ``rate``) or the timeout. With
        ``wait_for_world`` a wall-clock run that would stall sleeps instead until
        another thread writes the world (or the timeout).
        """
        clock = self.clock
        wall = not clock.simulated
        start_ticks = self.ticks
        deadline = None if timeout is None else clock.now() + max(0.0, float(timeout))
        outer_sink = self._run_sink
        finished: list[Tree] = []
        self._run_sink = finished
        stalled = timed_out = False
        try:
            while self.trees and (max_ticks is None or self.ticks - start_ticks < max_ticks):
                if until is not None and until():
                    break
                if deadline is not None and clock.now() >= deadline:
                    timed_out = True
                    break
                if self._reload_request is not None:
                    asked, self._reload_request = self._reload_request, None
                    self.reload(asked[0], asked[1])
                    if not self.trees:
                        break
                self.tick()
                if self.busy or not self.trees:
                    continue
                wake = self._next_wake()
                has_async = any(j.task is not None for j in self._jobs.values())
                if wall:
                    if (self.sensors and self._sensor_wake is None) or until is not None:
                        poll = clock.now() + self._period  # they may bring news: poll them
                        wake = poll if wake is None else min(wake, poll)
                    if wake is None and not has_async and not wait_for_world:
                        stalled = True  # nothing can change unless someone else writes
                        break
                    if deadline is not None:
                        wake = deadline if wake is None else min(wake, deadline)
                    self._sleep(wake)
                    continue
                if wake is None:
                    if has_async:
                        self._await_async()
                        continue
                    # In simulation nothing can change without time passing, and nobody
                    # asked for time to pass (a sensor that wants to be polled returns a wake).
                    stalled = True
                    break
                if deadline is not None and wake > deadline:
                    wake = deadline
                now = clock.now()
                if wake > now:
                    clock.advance(wake - now)
        finally:
            self._run_sink = outer_sink
        if outer_sink is not None:
            outer_sink.extend(finished)
        return RunResult(
            ticks=self.ticks - start_ticks,
            time=clock.now(),
            accomplished=[t.task for t in finished if t.status == "accomplished"],
            failed=[t.task for t in finished if t.status == "failed"],
            remaining=[t.task for t in self.trees.values()],
            stalled=stalled,
            timed_out=timed_out,
            blocked=[b for t in self.trees.values() for b in blockers(t, self.world)]
            if stalled else [],
        )

    def _next_wake(self) -> float | None:
        wakes = [j.wake for j in self._jobs.values() if j.gen is not None]
        wakes += [j.deadline for j in self._jobs.values() if j.deadline is not None]
        if self._sensor_wake is not None and self._sensor_wake != math.inf:
            wakes.append(self._sensor_wake)  # inf: "only when something else happens"
        return min(wakes) if wakes else None

    def _sleep(self, until: float | None) -> None:
        """Wall clock: sleep until ``until`` (None: no limit), a world write or an async end.

        The world's wake hook is set before its dirty flag is read, so a write from
        another thread either is seen here or wakes the sleep: none is missed.
        """
        world = self.world
        clock = self.clock
        tasks = [j.task for j in self._jobs.values() if j.task is not None]
        if not tasks:
            event = self._wakeup
            event.clear()
            world._wake = event.set
            try:
                if not world.dirty and self._reload_request is None:
                    event.wait(None if until is None else max(0.0, until - clock.now()))
            finally:
                world._wake = None
            return
        loop = self._event_loop()
        poked: asyncio.Future[None] = loop.create_future()

        def poke() -> None:
            if not poked.done():
                poked.set_result(None)

        def wake() -> None:
            with contextlib.suppress(RuntimeError):  # the loop was closed meanwhile
                loop.call_soon_threadsafe(poke)

        world._wake = wake
        try:
            if not world.dirty and self._reload_request is None:
                timeout = None if until is None else max(0.0, until - clock.now())
                loop.run_until_complete(asyncio.wait(
                    [*tasks, poked], timeout=timeout, return_when=asyncio.FIRST_COMPLETED))
        finally:
            world._wake = None
            poked.cancel()
        self._collect_async()

    def _await_async(self, timeout: float = 0.05) -> None:
        """Simulated clock, only coroutines running: give them wall time (and say so)."""
        jobs = [j for j in self._jobs.values() if j.task is not None]
        tasks = [j.task for j in jobs]
        deadlines = [j.wall_deadline for j in jobs if j.wall_deadline is not None]
        wall = time.monotonic()
        if deadlines:
            timeout = max(0.0, min(timeout, min(deadlines) - wall))
        if self._held_since is None:
            self._held_since = self._held_noted = wall
        elif wall - self._held_noted >= ASYNC_HOLD_WARNING:
            self._held_noted = wall
            names = ", ".join(j.node.path for j in jobs)
            log.warning(
                "the simulated clock has waited %.0f s of wall time at %.3f s for coroutines "
                "only (%s); they run in wall time: give them @primitive(timeout=SECONDS)",
                wall - self._held_since, self.clock.now(), names)
        loop = self._event_loop()
        loop.run_until_complete(
            asyncio.wait(tasks, timeout=timeout, return_when=asyncio.FIRST_COMPLETED)
        )
        self._collect_async()

    def close(self) -> None:
        """Cancel everything and release the event loop."""
        for tree in list(self.trees.values()):
            self.deallocate(tree, "closed")
        if self._loop is not None:
            self._loop.close()
            self._loop = None

    def __enter__(self) -> Executive:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ------------------------------------------------------------ looking

    def nodes(self) -> Iterable[Node]:
        for tree in self.trees.values():
            yield from tree.nodes()

    @property
    def holders(self) -> dict[str, str]:
        """resource → path of the node holding it."""
        return {r: n.path for r, n in self._holders.items()}

    @property
    def running(self) -> list[Node]:
        return list(self._jobs)

    @property
    def live_nodes(self) -> int:
        return sum(t.size for t in self.trees.values())
