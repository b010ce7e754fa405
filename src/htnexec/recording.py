"""Event logs: one JSON object per line, flushed as it goes, and their replay.

A killed run leaves a readable log up to its last event. Replay rebuilds the
trees from the log alone (no task files, no backend): their shape from the
node paths, their states from ``state`` events, the world from ``world``
events; ``docs/events.md`` documents every field.
"""

from __future__ import annotations

import contextlib
import datetime
import json
import os
import stat
import sys
import time
from collections.abc import Iterator, Mapping
from typing import TYPE_CHECKING, Any, TextIO

from .errors import ConfigurationError
from .events import Event, EventKind
from .jsonfile import parse_json
from .lines import LinePrinter
from .tree import NodeState, split_path
from .viewsource import TreeRef

if TYPE_CHECKING:
    from rich.console import Console

    from .executive import Executive
    from .tree import Node

__all__ = [
    "LOG_FORMAT",
    "JsonlLog",
    "ReplayNode",
    "ReplayState",
    "ReplayTree",
    "load_log",
    "read_log",
    "replay",
    "split_path",
]

LOG_FORMAT = "htnexec-events"
LOG_VERSION = 1


# ---------------------------------------------------------------- writing


class JsonlLog:
    """Subscriber writing each event as a JSON line, with the wall time it was seen.

    Given the executive, it also writes a header line (tasks, clock, the world as
    it stands), lists each allocated tree's nodes with their kind and conditions,
    and says which resource a waiting node waits for: what a replay needs to draw
    the run as it was, without the task files.
    """

    def __init__(
        self,
        out: TextIO,
        executive: Executive | None = None,
        tasks: list[str] | None = None,
        header: bool = True,
    ) -> None:
        self.out = out
        self.ex = executive
        self._t0 = time.monotonic()
        self._index: dict[int, dict[str, Node]] = {}
        self._announced: set[tuple[int, str]] = set()
        if header:
            self._write(self.header(tasks))

    def header(self, tasks: list[str] | None) -> dict[str, Any]:
        h: dict[str, Any] = {
            "kind": "header", "format": LOG_FORMAT, "version": LOG_VERSION,
            "created": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
            "tasks": list(tasks or []), "wall": 0.0,
        }
        ex = self.ex
        if ex is not None:
            h["clock"] = "simulated" if getattr(ex.clock, "simulated", False) else "wall"
            h["tick"] = ex.ticks
            h["time"] = round(ex.clock.now(), 6)
            h["world"] = ex.world.data
            h["backends"] = [b.label for b in ex.backends]
        return h

    def _write(self, d: dict[str, Any]) -> None:
        self.out.write(json.dumps(d, default=_json_default, sort_keys=True) + "\n")
        self.out.flush()

    def __call__(self, ev: Event) -> None:
        d = ev.to_dict()
        d["wall"] = round(time.monotonic() - self._t0, 6)
        if self.ex is not None:
            extra = self._extra(ev)
            if extra:
                d["data"] = {**(d.get("data") or {}), **extra}
        self._write(d)

    def _extra(self, ev: Event) -> dict[str, Any] | None:
        k = ev.kind
        assert self.ex is not None
        if k is EventKind.ALLOCATED:
            tree = self.ex.trees.get(ev.tree)
            if tree is None:
                return None
            nodes = []
            index = self._index[ev.tree] = {}
            for n in tree.nodes():
                path = n.path
                index[path] = n
                self._announced.add((ev.tree, path))
                nodes.append({"path": path, **_describe(n, self.ex)})
            return {"nodes": nodes}
        if k is EventKind.STATE:
            extra: dict[str, Any] = {}
            if ev.old is None and (ev.tree, ev.path) not in self._announced:
                n = self._node(ev.tree, ev.path)  # grown lazily after allocation
                if n is not None:
                    self._announced.add((ev.tree, ev.path))
                    extra["node"] = _describe(n, self.ex)
            if ev.new == "waiting":
                n = self._node(ev.tree, ev.path)
                res = n.waiting_for if n is not None else None
                if res:
                    extra["resource"] = res
                    holder = self.ex.holders.get(res)
                    if holder:
                        extra["holder"] = holder
            return extra or None
        if k is EventKind.DEALLOCATED:
            self._index.pop(ev.tree, None)
            self._announced = {a for a in self._announced if a[0] != ev.tree}
        return None

    def _node(self, tree_id: int, path: str) -> Node | None:
        index = self._index.get(tree_id)
        if index is None or path not in index:
            tree = self.ex.trees.get(tree_id) if self.ex is not None else None
            if tree is None:  # deallocated meanwhile
                return None
            index = self._index[tree_id] = {n.path: n for n in tree.nodes()}
        return index.get(path)


def _json_default(o: object) -> Any:
    # The world marks "no value before" with a bare object() sentinel: that is null.
    return None if type(o) is object else str(o)


def _describe(n: Node, ex: Executive) -> dict[str, Any]:
    d: dict[str, Any] = {"kind": n.kind, "pre": n.pre_text, "post": n.post_text}
    if n.emph is not None:
        d["emphasis"] = n.emphasis_text
    if n.loop is not None:
        d["loop"] = n.loop.path
    if n.concrete:
        # n.prim is set only once the node registers, after the allocation event
        spec = n.prim if n.prim is not None else ex.lookup_primitive(n.name)
        if spec is not None and spec.resources:
            d["resources"] = list(spec.resources)
    return d


# ---------------------------------------------------------------- reading


def load_log(path: str) -> tuple[dict[str, Any] | None, list[Event]]:
    """The header (None for a log written without one) and the events of a log."""
    events: list[Event] = []
    header: dict[str, Any] | None = None
    try:
        st = os.stat(path)
    except OSError as e:
        raise ConfigurationError(f"{path}: cannot read the log ({e.strerror})") from None
    if not stat.S_ISREG(st.st_mode):
        raise ConfigurationError(f"{path}: not a regular file; give an event log (EVENTS.jsonl)")
    try:
        f = open(path, "rb")  # noqa: SIM115 - closed by the with below
    except OSError as e:
        raise ConfigurationError(f"{path}: cannot read the log ({e.strerror})") from None
    with f:
        for i, raw in enumerate(f, 1):
            line = raw.strip()
            if not line:
                continue
            try:
                d = parse_json(line)
                if not isinstance(d, dict):
                    raise ValueError(f"a line is a JSON object, not {type(d).__name__}")
                if d.get("kind") == "header":
                    if d.get("format") not in (None, LOG_FORMAT):
                        raise ValueError(f"format {d.get('format')!r}")
                    header = d
                    continue
                events.append(Event.from_dict(d))
            except (ValueError, KeyError, TypeError, AttributeError) as e:
                # A run killed mid-write leaves a torn last line; anything else is an error,
                # and so is a file whose only line is not an event.
                if f.read(1) == b"" and (header is not None or events):
                    break
                raise ConfigurationError(
                    f"{path}:{i}: not an htnexec event ({_short(e)})") from None
    if header is None and not events:
        raise ConfigurationError(f"{path}: empty; an event log has a header line and events")
    return header, events


def _short(e: BaseException) -> str:
    text = str(e)
    return text if len(text) <= 200 else text[:197] + "..."


def read_log(path: str) -> list[Event]:
    """The events of a log, in order (its header left out)."""
    return load_log(path)[1]


# ---------------------------------------------------------------- replaying


class ReplayNode:
    """A node rebuilt from a log: what the live view draws, nothing it executes."""

    __slots__ = (
        "call",
        "children",
        "concrete",
        "emphasis_text",
        "failed",
        "kind_known",
        "loop",
        "parent",
        "path",
        "post_text",
        "pre_text",
        "reason",
        "resources",
        "state",
        "waiting_for",
    )

    def __init__(self, path: str, call: str, parent: ReplayNode | None) -> None:
        self.path = path
        self.call = call
        self.parent = parent
        self.children: list[ReplayNode] = []
        self.state: NodeState | None = None
        self.concrete = True  # a leaf until children show up, or the log says so
        self.kind_known = False
        self.loop: str | None = None
        self.pre_text: str | None = None
        self.post_text: str | None = None
        self.reason: str | None = None
        self.failed = False
        self.waiting_for: str | None = None
        self.resources: tuple[str, ...] = ()
        self.emphasis_text: str | None = None

    def walk(self) -> Iterator[ReplayNode]:
        stack = [self]
        while stack:
            n = stack.pop()
            yield n
            stack.extend(reversed(n.children))

    def describe(self, d: Mapping[str, Any]) -> None:
        kind = d.get("kind")
        if kind in ("abstract", "concrete", "loop"):
            self.concrete = kind == "concrete"
            self.kind_known = True
        if d.get("loop"):
            self.loop = split_path(str(d["loop"]))[-1]
        if d.get("emphasis"):
            self.emphasis_text = str(d["emphasis"])
        self.pre_text = d.get("pre", self.pre_text)
        self.post_text = d.get("post", self.post_text)
        if d.get("resources"):
            self.resources = tuple(d["resources"])

    def __repr__(self) -> str:
        return f"<ReplayNode {self.path} {self.state}>"


class ReplayTree:
    """One tree of a replayed run."""

    __slots__ = ("finished", "id", "nodes", "root", "status", "task")

    def __init__(self, tree_id: int, task: str) -> None:
        self.id = tree_id
        self.task = task
        self.status = "active"
        self.finished = False
        self.root: ReplayNode | None = None
        self.nodes: dict[str, ReplayNode] = {}

    def node(self, path: str) -> ReplayNode:
        """The node at ``path``, created (with its missing ancestors) when new."""
        n = self.nodes.get(path)
        if n is not None:
            return n
        parts = split_path(path)
        parent = self.node("/".join(parts[:-1])) if len(parts) > 1 else None
        n = ReplayNode(path, parts[-1], parent)
        if parent is None:
            if self.root is None:
                self.root = n
        else:
            parent.children.append(n)
            if not parent.kind_known:
                parent.concrete = False
        self.nodes[path] = n
        return n

    def states(self) -> dict[str, str]:
        return {p: n.state.value for p, n in self.nodes.items() if n.state is not None}


class ReplayState:
    """Trees, world and resources rebuilt from events; a source for the live view."""

    def __init__(self, header: Mapping[str, Any] | None = None) -> None:
        self.label = "replay"
        self.header = dict(header or {})
        self.trees: dict[int, ReplayTree] = {}
        self.finished: list[int] = []
        self.world: dict[str, dict[str, Any]] = {}
        self._holders: dict[str, tuple[int, str]] = {}
        clock = self.header.get("clock")
        self.simulated: bool | None = None if clock is None else clock == "simulated"
        self.time = float(self.header.get("time", 0.0) or 0.0)
        self.tick = int(self.header.get("tick", 0) or 0)
        self.events = 0
        for e, attrs in (self.header.get("world") or {}).items():
            self.world[str(e)] = dict(attrs)

    @property
    def tasks(self) -> dict[int, str]:
        return {tid: t.task for tid, t in self.trees.items()}

    @property
    def status(self) -> dict[int, str]:
        return {tid: t.status for tid, t in self.trees.items()}

    def _tree(self, ev: Event) -> ReplayTree:
        t = self.trees.get(ev.tree)
        if t is None:  # a log that starts mid-run: the root's call names the task
            task = split_path(ev.path)[0] if ev.path else f"tree {ev.tree}"
            t = self.trees[ev.tree] = ReplayTree(ev.tree, task)
        return t

    def apply(self, ev: Event) -> None:
        self.time, self.tick = ev.time, ev.tick
        self.events += 1
        k = ev.kind
        data = ev.data or {}
        if k is EventKind.WORLD:
            for row in data.get("changes", ()):
                e, a, new = str(row[0]), str(row[1]), row[3]
                if new is None:
                    self.world.get(e, {}).pop(a, None)
                else:
                    self.world.setdefault(e, {})[a] = new
            return
        if not ev.tree:
            return
        tree = self._tree(ev)
        if k is EventKind.ALLOCATED:
            tree.task = data.get("task", tree.task)
            for d in data.get("nodes", ()):
                tree.node(d["path"]).describe(d)
            if ev.path:
                tree.node(ev.path)
            return
        if k is EventKind.DEALLOCATED:
            if tree.status == "active":
                tree.status = ev.reason or "deallocated"
            elif ev.reason:
                tree.status = ev.reason
            tree.finished = True
            self.finished.append(tree.id)
            for r in [r for r, (tid, _) in self._holders.items() if tid == tree.id]:
                del self._holders[r]
            return
        if k is EventKind.ACCOMPLISHED:
            tree.status = "accomplished"
            return
        if k is EventKind.TREE_FAILED:
            tree.status = "failed"
            return
        if not ev.path:
            return
        n = tree.node(ev.path)
        if k is EventKind.STATE:
            if "node" in data:
                n.describe(data["node"])
            new = NodeState(ev.new) if ev.new else None
            n.state = new
            if new is NodeState.WAITING:
                n.waiting_for = data.get("resource") or next(
                    (r for r in n.resources if r in self._holders), None)
            else:
                n.waiting_for = None
            n.failed = new is NodeState.FAILED
        elif k is EventKind.STARTED:
            n.concrete = True
            res = tuple(data.get("resources") or ())
            if res:
                n.resources = res
            for r in res:
                self._holders[r] = (tree.id, n.path)
            n.reason = None
        elif k is EventKind.FINISHED or k is EventKind.CANCELLED:
            for r in [r for r, h in self._holders.items() if h == (tree.id, n.path)]:
                del self._holders[r]
            if ev.reason and k is EventKind.FINISHED:
                n.reason = ev.reason
        elif k is EventKind.FAILED:
            n.reason = ev.reason or n.reason
            n.failed = True
        elif k is EventKind.RETRY:
            n.reason = ev.reason
        elif k is EventKind.PRUNED:
            prefix = n.path + "/"
            for path in [p for p in tree.nodes if p.startswith(prefix)]:
                del tree.nodes[path]
            n.children.clear()

    # ------------------------------------------------------------ for the live view

    def now(self) -> float:
        return self.time

    def ticks(self) -> int:
        return self.tick

    def view_trees(self, keep_finished: int) -> list[TreeRef]:
        live = [TreeRef(t.id, t.task, t.status, t.root, False, len(t.nodes))
                for t in list(self.trees.values()) if not t.finished and t.root is not None]
        done = self.finished[-keep_finished:] if keep_finished > 0 else []
        out = live
        for tid in done:
            t = self.trees[tid]
            if t.root is not None:
                out.append(TreeRef(t.id, t.task, t.status, t.root, True, len(t.nodes)))
        return out

    def holders(self) -> dict[str, str]:
        return {r: p for r, (_, p) in list(self._holders.items())}

    def world_data(self) -> Mapping[str, Mapping[str, Any]]:
        return self.world

    # ------------------------------------------------------------ as text

    def states(self, tree_id: int) -> dict[str, str]:
        """path → state of one tree, as the log last said."""
        return self.trees[tree_id].states()

    def text(self) -> str:
        """Every tree, indented like ``htnexec show``, with its last states."""
        lines: list[str] = []
        for tid, t in self.trees.items():
            lines.append(f"tree {tid} {t.task} [{t.status}]")
            if t.root is None:
                continue

            def walk(n: ReplayNode, prefix: str, conn: str) -> None:
                mark = "↺" if n.loop else ("●" if n.concrete else "○")
                state = n.state.value if n.state is not None else "?"
                pre = "" if not n.pre_text or n.pre_text == "true" or n.parent is None \
                    else f"  [{n.pre_text}]"
                extra = ""
                if n.state is NodeState.WAITING and n.waiting_for:
                    extra = f" for {n.waiting_for}"
                elif n.state is NodeState.FAILED and n.reason:
                    extra = f" — {n.reason}"
                lines.append(f"{prefix}{conn}{mark} {n.call}  {state}{extra}{pre}")
                below = prefix + ("" if not conn else ("   " if conn == "└─ " else "│  "))
                for i, c in enumerate(n.children):
                    walk(c, below, "└─ " if i == len(n.children) - 1 else "├─ ")

            walk(t.root, "  ", "")
        return "\n".join(lines)


def replay(
    path: str,
    speed: float | None = None,
    at: float | None = None,
    step: bool = False,
    out: TextIO | None = None,
    console: Console | None = None,
    **view_options: Any,
) -> int:
    """Play a log back: the live view on a terminal, plain lines and the final tree off one.

    ``speed`` is times the logged clock (0: as fast as possible; default 1 on a
    terminal, 0 off one); ``at`` shows the trees as they were at that time.
    """
    from rich.console import Console

    header, events = load_log(path)
    state = ReplayState(header)
    state.label = os.path.basename(path)
    stream = out or sys.stdout
    if console is None:
        console = Console(file=stream)
    terminal = console.is_terminal and not console.is_dumb_terminal
    if at is not None:
        shown = [ev for ev in events if ev.time <= at]
        for ev in shown:
            state.apply(ev)
        state.time = max(state.time, at) if shown else at
        if terminal:
            from .view import LiveView

            view = LiveView(state, console, title="htnexec replay", **view_options)
            for ev in shown[-(view._recent.maxlen or 1):]:
                view(ev)
            console.print(view.render())
        else:
            print(f"at {at:g} s (tick {state.tick}, {len(shown)} events)", file=stream)
            print(state.text(), file=stream)
        return 0
    if not terminal:
        printer = LinePrinter(stream)
        last = events[0].time if events else 0.0
        stepping = step
        for ev in events:
            if speed and ev.time > last:
                time.sleep((ev.time - last) / speed)
            last = ev.time
            state.apply(ev)
            printer(ev)
            if stepping:
                stream.flush()
                try:
                    input()
                except EOFError:
                    stepping = False
        print(state.text(), file=stream)
        return 0
    from .view import LiveView

    speed = 1.0 if speed is None else speed
    view = LiveView(state, console, title="htnexec replay", **view_options)
    with view, _keys(step) as key:
        last = events[0].time if events else 0.0
        stepping = step
        for ev in events:
            if speed > 0 and ev.time > last:
                _pace(state, last, ev.time, speed)
            last = ev.time
            state.apply(ev)
            view(ev)
            if stepping and ev.kind is not EventKind.WORLD:
                view.refresh()
                k = key()
                if k == "q":
                    break
                if k == "c":
                    stepping = False
    return 0


def _pace(state: ReplayState, start: float, end: float, speed: float) -> None:
    """Sleep (end - start) / speed, moving the replay clock as it goes (spinners, elapsed)."""
    t0 = time.monotonic()
    while True:
        t = start + (time.monotonic() - t0) * speed
        if t >= end:
            return
        state.time = t
        time.sleep(min(0.05, (end - t) / speed))


@contextlib.contextmanager
def _keys(enabled: bool) -> Iterator[Any]:
    """A ``key()`` function reading one key press without echo (Enter, c, q)."""
    if not enabled or not sys.stdin.isatty():
        def line() -> str:
            try:
                return input().strip()[:1]
            except EOFError:
                return "c"

        yield line
        return
    import termios
    import tty

    fd = sys.stdin.fileno()
    saved = termios.tcgetattr(fd)
    try:
        tty.setcbreak(fd)
        yield lambda: sys.stdin.read(1)
    finally:
        termios.tcsetattr(fd, termios.TCSADRAIN, saved)
