"""Testing task files like code: a scripted backend, and a run with assertions.

A task author wants to know that ``store(b1)`` asks the reader before the target,
that a lost vacuum is retried, that a transfer is pre-empted when the case is
dropped — without a robot. :class:`TaskRun` is an executive over a task folder on
the simulated clock, whose primitives are *scripted*: each effect written as data,

    {"kr60_grasp": {"ticks": 3, "set": {"{Box}.taken": True}},
     "read_barcode": {"fail_on": [1]},                # the first read fails
     "ask_target": {"raise_on": {"2": "timeout"}}}    # the second ask raises

or as a callable taking the context. Unscripted primitives make their own
postcondition true in one tick. Its assertions fail with the tree drawn and the
offending node marked. The pytest plugin (:mod:`htnexec.pytest_plugin`) gives it
as the ``task_run`` fixture.
"""

from __future__ import annotations

import difflib
import os
import re
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from . import display
from .backends import Context, PrimitiveSpec
from .clock import SimClock
from .errors import HtnError
from .events import EventKind, EventRecorder
from .executive import Executive, RunResult
from .jsonfile import read_json
from .loopback import _satisfy
from .repository import Repository
from .stall import blockers
from .tree import FAILED, Node, NodeState, Tree
from .world import World

__all__ = ["Effect", "ScriptError", "ScriptedBackend", "ScriptedCall", "TaskRun"]

_TEMPLATE = re.compile(r"\{([A-Za-z_][A-Za-z0-9_]*)\}")


class ScriptError(HtnError):
    """A script that cannot drive the task files: names the script, the primitive, the key."""


class Effect(BaseModel):
    """What one scripted primitive does, each time it is called."""

    model_config = ConfigDict(extra="forbid", populate_by_name=True)

    ticks: int = Field(0, ge=0, le=1_000_000)
    """Ticks it takes (bare yields) before its effect."""
    seconds: float = Field(0.0, ge=0, le=1e9, allow_inf_nan=False)
    """Simulated seconds it takes before its effect."""
    set_: dict[str, Any] = Field(default_factory=dict, alias="set")
    """``"{Param}.attr"`` or ``"entity.attr"`` → value; a value ``"{Param}"`` is the argument."""
    unset: list[str] = Field(default_factory=list)
    satisfy: bool | None = None
    """Make the postcondition true (default: when nothing is ``set`` or ``unset``)."""
    fail_on: list[int] = Field(default_factory=list)
    """Call numbers (1 = first call of this primitive) that return False, with no effect."""
    raise_on: dict[int, str] = Field(default_factory=dict)
    """Call number → message of the RuntimeError raised instead of the effect."""
    resources: list[str] = Field(default_factory=list)
    retries: int | None = Field(None, ge=0)
    preemptible: bool = True
    timeout: float | None = Field(None, gt=0, allow_inf_nan=False)


@dataclass(frozen=True, slots=True)
class ScriptedCall:
    """One call of a scripted primitive, as recorded."""

    name: str
    args: tuple[Any, ...]
    number: int
    """1 for the first call of this primitive, 2 for the second…"""
    attempt: int
    time: float
    outcome: str = "started"

    @property
    def call(self) -> str:
        from .language import Call, Const, format_call

        return format_call(Call(self.name, tuple(Const(a) for a in self.args)))


Script = Mapping[str, "Effect | Mapping[str, Any] | Callable[[Context], Any]"]


class ScriptedBackend:
    """Primitives made from a script, checked against the task files they will run."""

    def __init__(self, script: Script | str | os.PathLike[str], repo: Repository,
                 default: str | None = "postcondition") -> None:
        self.source = "script"
        if isinstance(script, str | os.PathLike):
            self.source = str(script)
            self._text = Path(script).read_text(encoding="utf-8", errors="replace")
            script = read_json(script)
            if not isinstance(script, Mapping):
                raise ScriptError(f"{self.source}: a script is a JSON object: primitive → effect")
        else:
            self._text = ""
        self.repo = repo
        self.default = default
        self.calls: list[ScriptedCall] = []
        self._counts: dict[str, int] = {}
        concrete = {s.name: s for s in repo.schemata.values() if s.concrete}
        self.primitives: dict[str, PrimitiveSpec] = {}
        for name, effect in script.items():
            schema = concrete.get(name)
            if schema is None:
                close = difflib.get_close_matches(name, list(concrete), n=1)
                hint = f" (did you mean {close[0]}?)" if close else ""
                raise ScriptError(f"{self._where(name)}: {name!r} is not a concrete schema "
                                  f"of the task files{hint}")
            self.primitives[name] = self._make(name, schema.params, effect)

    def _where(self, name: str) -> str:
        if self._text:
            for i, line in enumerate(self._text.splitlines(), 1):
                if f'"{name}"' in line:
                    return f"{self.source}:{i}"
        return self.source

    def provide(self, name: str) -> PrimitiveSpec | None:
        """Unscripted primitives: make their postcondition true in one tick (by default)."""
        if self.default != "postcondition":
            return None

        def run(ctx: Context) -> Any:
            self._record(ctx)
            yield
            _satisfy(ctx, ctx.node.plan.schema.post)

        run.__name__ = name
        return PrimitiveSpec(name, run, kind="generator")

    def _record(self, ctx: Context) -> int:
        k = self._counts[ctx.name] = self._counts.get(ctx.name, 0) + 1
        self.calls.append(ScriptedCall(ctx.name, ctx.args, k, ctx.attempt, ctx.now))
        return k

    def _make(self, name: str, params: tuple[str, ...], effect: Any) -> PrimitiveSpec:
        if callable(effect):
            def call(ctx: Context) -> Any:
                self._record(ctx)
                return effect(ctx)

            call.__name__ = name
            return PrimitiveSpec(name, call, kind=PrimitiveSpec.kind_of(effect))
        try:
            spec = effect if isinstance(effect, Effect) else Effect.model_validate(effect)
        except ValidationError as e:
            problems = "; ".join(
                f"{'.'.join(str(p) for p in err['loc']) or 'effect'}: {err['msg']}"
                for err in e.errors()
            )
            raise ScriptError(f"{self._where(name)}: {name}: {problems}") from None
        sets = [(self._key(name, params, k), v) for k, v in spec.set_.items()]
        unsets = [self._key(name, params, k) for k in spec.unset]
        satisfy = spec.satisfy if spec.satisfy is not None else not (sets or unsets)

        def run(ctx: Context) -> Any:
            k = self._record(ctx)
            for _ in range(spec.ticks):
                yield
            if spec.seconds:
                yield spec.seconds
            if k in spec.raise_on:
                raise RuntimeError(spec.raise_on[k])
            if k in spec.fail_on:
                return False
            for (ent, attr), value in sets:
                ctx.world.set(_fill(ent, params, ctx.args), attr, _value(value, params, ctx))
            for ent, attr in unsets:
                ctx.world.unset(_fill(ent, params, ctx.args), attr)
            if satisfy:
                _satisfy(ctx, ctx.node.plan.schema.post)
            return None

        run.__name__ = name
        return PrimitiveSpec(name, run, tuple(spec.resources), spec.retries, spec.preemptible,
                             kind="generator", timeout=spec.timeout)

    def _key(self, name: str, params: tuple[str, ...], key: str) -> tuple[str, str]:
        entity, dot, attr = key.rpartition(".")
        if not dot or not entity or not attr:
            raise ScriptError(f"{self._where(name)}: {name}: {key!r} is not ENTITY.ATTR "
                              '(like "{Box}.taken")')
        for p in _TEMPLATE.findall(entity):
            if p not in params:
                raise ScriptError(
                    f"{self._where(name)}: {name}: {key!r} names {{{p}}}, but "
                    f"{name}({', '.join(params)}) has no parameter {p}")
        return entity, attr


def _fill(template: str, params: tuple[str, ...], args: tuple[Any, ...]) -> str:
    return _TEMPLATE.sub(lambda m: str(args[params.index(m.group(1))]), template)


def _value(value: Any, params: tuple[str, ...], ctx: Context) -> Any:
    if isinstance(value, str):
        m = _TEMPLATE.fullmatch(value)
        if m and m.group(1) in params:
            return ctx.args[params.index(m.group(1))]
    return value


class TaskRun:
    """An executive over task files with a scripted backend, and assertions about it.

    >>> run = TaskRun.from_text(
    ...     "schema(go(X), <(move(X), true)>, X.moved). schema(move(X), <>, X.moved).",
    ...     script={"move": {"ticks": 2}})
    >>> run.assert_accomplished("go(a)", within=10)
    >>> run.dispatched
    ['move(a)']
    """

    def __init__(self, paths: str | os.PathLike[str] | Iterable[str | os.PathLike[str]] | None,
                 script: Script | str | os.PathLike[str] | None = None, *,
                 world: Mapping[str, Mapping[str, Any]] | World | None = None,
                 repo: Repository | None = None, default: str | None = "postcondition",
                 retries: int = 2, seed: int = 0) -> None:
        if repo is None:
            if paths is None:
                raise ValueError("give task file paths or a repository")
            many = [paths] if isinstance(paths, str | os.PathLike) else list(paths)
            repo = Repository.load(*many)
        self.repo = repo
        self.backend = ScriptedBackend(script or {}, repo, default)
        w = world if isinstance(world, World) else World(world or {})
        self.executive = Executive(repo, backends=[self.backend], world=w, clock=SimClock(),
                                   retries=retries, seed=seed)
        self.events = EventRecorder()
        self.executive.subscribe(self.events)
        self.trees: dict[str, Tree] = {}

    @classmethod
    def from_text(cls, text: str, script: Script | None = None, **kw: Any) -> TaskRun:
        return cls(None, script, repo=Repository.from_text(text), **kw)

    # ------------------------------------------------------------ driving

    @property
    def world(self) -> World:
        return self.executive.world

    def allocate(self, task: str) -> Tree:
        tree = self.executive.allocate(task)
        self.trees[tree.task] = tree
        return tree

    def tick(self, n: int = 1) -> None:
        for _ in range(n):
            self.executive.tick()

    def run(self, max_ticks: int = 10_000) -> RunResult:
        return self.executive.run(max_ticks=max_ticks)

    def close(self) -> None:
        self.executive.close()

    # ------------------------------------------------------------ looking

    @property
    def calls(self) -> list[ScriptedCall]:
        return list(self.backend.calls)

    @property
    def dispatched(self) -> list[str]:
        """The grounded calls of the primitives started, in order (retries included)."""
        return self.events.started()

    def node(self, name: str) -> Node:
        """A node by path (``store(b1)/take(b1)``) or call (``take(b1)``), live or finished."""
        for tree in [*self.executive.trees.values(), *reversed(self.executive.finished_trees)]:
            try:
                return tree.find(name)
            except KeyError:
                continue
        raise AssertionError(f"no node {name} in any tree; trees: "
                             f"{', '.join(self._all_tasks()) or 'none allocated'}")

    def state(self, name: str) -> NodeState:
        return self.node(name).state

    def _all_tasks(self) -> list[str]:
        return [t.task for t in (*self.executive.trees.values(), *self.executive.finished_trees)]

    def tree_text(self, tree: Tree, mark: Node | None = None) -> str:
        return display.to_text(tree, mark=mark)

    # ------------------------------------------------------------ assertions

    def assert_dispatched(self, expected: Iterable[str], exact: bool = False) -> None:
        """The primitives started include ``expected`` in this order (names or calls).

        ``exact``: nothing else was started.
        """
        want = list(expected)
        got = self.dispatched
        names = [c.split("(", 1)[0] for c in got]
        if exact:
            ok = want in (got, names)
        else:
            it = iter(zip(got, names, strict=True))
            ok = all(any(w in (c, n) for c, n in it) for w in want)
        if not ok:
            raise AssertionError(f"primitives started: {got}; expected "
                                 f"{'exactly' if exact else 'in this order'}: {want}")

    def assert_state(self, name: str, state: str | NodeState, after: int | None = None) -> None:
        """Node ``name`` is in ``state`` (after ``after`` more ticks, if given)."""
        if after:
            self.tick(after)
        n = self.node(name)
        if n.state != state:
            raise AssertionError(
                f"{n.path} is {n.state}, not {state}\n{self.tree_text(n.tree, mark=n)}")

    def assert_preempted(self, name: str) -> None:
        """A primitive of node ``name`` was cancelled while running."""
        n = self.node(name)
        if not any(e.path == n.path for e in self.events.of(EventKind.CANCELLED)):
            raise AssertionError(f"{n.path} was never pre-empted\n"
                                 f"{self.tree_text(n.tree, mark=n)}")

    def assert_accomplished(self, task: str, within: int = 10_000) -> None:
        """``task`` (allocated now if it is not yet) is accomplished within ``within`` ticks."""
        self._finish(task, within, "accomplished")

    def assert_fails(self, task: str, within: int = 10_000) -> None:
        """``task`` fails (a node out of retries, nothing else can run) within ``within``."""
        self._finish(task, within, "failed")

    def _finish(self, task: str, within: int, want: str) -> None:
        tree = self._tree(task)
        start = self.executive.ticks
        while tree.status == "active" and self.executive.ticks - start < within:
            result = self.executive.run(max_ticks=within - (self.executive.ticks - start),
                                        until=lambda: tree.status != "active")
            if result.stalled:
                break
        if tree.status == want:
            return
        how = "still running" if tree.status == "active" else tree.status
        raise AssertionError(f"{tree.task} is {how} after {self.executive.ticks - start} "
                             f"tick(s), not {want}\n{self.tree_text(tree, self._culprit(tree))}")

    def _tree(self, task: str) -> Tree:
        tree = self.trees.get(task)
        if tree is None:
            for t in (*self.executive.trees.values(), *self.executive.finished_trees):
                if t.task == task:
                    return t
            tree = self.allocate(task)
        return tree

    def _culprit(self, tree: Tree) -> Node | None:
        failed = next((n for n in tree.nodes() if n.state is FAILED), None)
        if failed is not None:
            return failed
        stuck = blockers(tree, self.world)
        if stuck:
            return tree.find(stuck[0].node)
        return next((n for n in tree.nodes() if n.job is not None), None)
