"""The live view: the paper's Fig. 3 as a terminal widget, redrawn while a run goes on.

A :class:`LiveView` draws the live trees of an :class:`~htnexec.executive.Executive`
(or of a replayed log, :class:`~htnexec.recording.ReplayState`) from its own thread
at a steady rate, so drawing never waits for a tick and a tick never waits for
drawing. It learns what happened either from the executive's events (one
``deque.append`` per event on the executive's side) or by comparing each frame
with the last (nothing at all on the executive's side); folding, formatting and
evaluating condition parts happen in the drawing thread, which throttles itself
to a CPU budget. Its parts: :mod:`~htnexec.viewsource` (what it reads),
:mod:`~htnexec.folding` (what fits the height), :mod:`~htnexec.nodeinfo`
(conditions cut into literals) and :mod:`~htnexec.frames` (lines written without
rich's layout machinery, which at 10+ fps would be most of the cost). Imports rich
and htnexec's own modules; never depal.
"""

from __future__ import annotations

import collections
import fnmatch
import json
import logging
import re
import threading
import time
from collections.abc import Callable, Mapping
from typing import TYPE_CHECKING, Any

from .display import STATE_STYLE
from .events import Event, EventKind
from .folding import ACTIVE, Row, Walk, fold_rows
from .frames import Frame, Line, box, clean
from .lines import LinePrinter
from .nodeinfo import NodeInfo, condition_line, node_info
from .tree import NodeState, split_path
from .viewsource import ExecutiveSource, TreeRef, ViewSource

if TYPE_CHECKING:
    from rich.console import Console

    from .executive import Executive

__all__ = [
    "SPINNER", "ExecutiveSource", "Frame", "Line", "LiveView", "TreeRef", "ViewSource",
    "condition_line",
]

log = logging.getLogger(__name__)

SPINNER = "⠋⠙⠹⠸⠼⠴⠦⠧⠇⠏"
_UNSEEN: Any = object()


def legend() -> Line:
    t = Line(" ○ abstract  ● concrete  ↺ loop  │ ", "dim")
    for state in ("enabled", "accomplished", "disabled", "running", "waiting", "failed"):
        t.append(state, STATE_STYLE[state][0]).append("  ")
    t.append("│ [pre]: ", "dim").append("true", "green").append("/", "dim")
    t.append("false", "red").append(" parts  ▸ folded", "dim")
    return t


# ---------------------------------------------------------------- the widget


class LiveView:
    """The live trees of a run (or a replay) in a terminal, with side panels.

    Use as ``with LiveView(ex): ex.run()``, or ``start()``/``stop()``. Off a
    terminal it prints one plain line per state change instead (no escape codes).

    - ``fps``: target redraw rate; ``budget``: the most CPU share drawing may take
      (the rate drops below ``fps`` rather than slow the run down);
    - ``focus``: a glob (or plain substring) over node calls and tree tasks:
      only matching trees are drawn, matching nodes stay in view;
    - ``active_only``: draw only trees with something running, waiting or failed;
    - ``height``: the most lines the view takes (default: the terminal's);
    - ``events``: how many recent events the events panel keeps;
    - ``keep_finished``: how many finished trees stay drawn (their last states);
    - ``watch``: how the view learns what happened. ``"events"`` subscribes to the
      executive (exact events, but the executive then builds an Event for every
      change, which is most of a tick's cost in event-heavy runs); ``"poll"``
      compares each frame with the last (the events panel then lists the changes
      it saw, and running times count from when it saw them), costing the
      executive nothing; ``"auto"``: poll on a simulated clock, where the run goes
      as fast as it can, and subscribe on the wall clock, where ticks wait anyway.
      A replay feeds its events by calling the view.
    """

    def __init__(
        self,
        source: Any,
        console: Console | None = None,
        *,
        fps: float = 12.0,
        budget: float = 0.05,
        focus: str | None = None,
        active_only: bool = False,
        height: int | None = None,
        events: int = 12,
        keep_finished: int = 4,
        side: bool | None = None,
        title: str = "htnexec",
        watch: str = "auto",
    ) -> None:
        from rich.console import Console

        self.console = console if console is not None else Console()
        is_ex = hasattr(source, "allocate") and hasattr(source, "tick")
        self.executive: Executive | None = source if is_ex else None
        self.source: ViewSource = ExecutiveSource(source) if is_ex else source
        self.fps = max(0.5, float(fps))
        self.budget = budget
        self.focus = focus
        self._focus_match = _focus_matcher(focus)
        self.active_only = active_only
        self.height = height
        self.keep_finished = keep_finished
        self.side = side
        self.title = title
        if watch not in ("auto", "events", "poll"):
            raise ValueError(f"watch must be 'auto', 'events' or 'poll', not {watch!r}")
        self.watch = watch
        if self.executive is None:
            self.watch = "feed"
        elif watch == "auto":
            self.watch = "poll" if self.source.simulated else "events"
        self.mode: str | None = None  # "live" or "lines" once started
        self._seen: dict[int, tuple[list[Any], list[NodeState | None]]] = {}
        self._finished_seen: set[int] = set()
        self._world_seen: dict[tuple[str, str], Any] = {}
        self._inbox: collections.deque[Event] = collections.deque()
        self._recent: collections.deque[Event] = collections.deque(maxlen=max(1, events))
        self._started: dict[tuple[int, str], float] = {}  # from events: (tree, path) → time
        self._started_nodes: dict[Any, float] = {}  # from polling: node → time first seen
        self._changed: dict[tuple[str, str], float] = {}  # world key → wall time it changed
        self._cache: dict[int, dict[Any, NodeInfo]] = {}
        self._unsub: Callable[[], None] | None = None
        self._live: Any = None
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self._wall0 = time.monotonic()
        self._rate = 0.0
        self._rate_now = 0.0
        self._rate_mark = (self._wall0, 0)
        self._last_frame: Frame | None = None
        self.frames = 0
        self.render_cpu = 0.0  # CPU seconds the drawing thread spent on refreshes
        self.interval = 1.0 / self.fps

    # ------------------------------------------------------------ lifecycle

    def __call__(self, ev: Event) -> None:
        """Feed one event (a replay does this; an executive's are subscribed by start)."""
        self._inbox.append(ev)

    def start(self) -> LiveView:
        if self.mode is not None:
            return self
        self._wall0 = time.monotonic()
        self._rate_mark = (self._wall0, self.source.ticks())
        c = self.console
        if not c.is_terminal or c.is_dumb_terminal:
            self.mode = "lines"
            if self.executive is not None:
                self._unsub = self.executive.subscribe(LinePrinter(c.file))
            return self
        from rich.live import Live

        self.mode = "live"
        if self.executive is not None and self.watch == "events":
            self._unsub = self.executive.subscribe(self._inbox.append)
        self._live = Live(
            console=c, get_renderable=self._safe_frame, auto_refresh=False,
            transient=False, vertical_overflow="crop", redirect_stdout=True,
            redirect_stderr=True,
        )
        self._live.start(refresh=True)
        self._stop.clear()
        self._thread = threading.Thread(target=self._loop, name="htnexec-live-view", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        """Stop redrawing; the last frame (the final states) stays on the screen."""
        if self._thread is not None:
            self._stop.set()
            self._thread.join()
            self._thread = None
        if self._unsub is not None:
            self._unsub()
            self._unsub = None
        if self._live is not None:
            self._live.stop()  # draws one last frame
            self._live = None
        self.mode = None

    def __enter__(self) -> LiveView:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def refresh(self) -> None:
        """Redraw now (the drawing thread does this by itself)."""
        if self._live is not None:
            self._live.refresh()

    def _loop(self) -> None:
        cost = 0.0
        while not self._stop.wait(self.interval):
            t0 = time.thread_time()
            try:
                self._live.refresh()
            except Exception:  # never let a drawing problem take the run down
                log.debug("live view refresh failed", exc_info=True)
            spent = time.thread_time() - t0
            self.render_cpu += spent
            cost = spent if not cost else 0.7 * cost + 0.3 * spent
            self.interval = max(1.0 / self.fps, cost / self.budget if self.budget > 0 else 0.0)

    # ------------------------------------------------------------ state from events

    def _drain(self) -> None:
        inbox = self._inbox
        started = self._started
        recent = self._recent
        wall = time.monotonic()
        while inbox:
            ev = inbox.popleft()
            k = ev.kind
            if k is EventKind.STARTED:
                started[(ev.tree, ev.path)] = ev.time
            elif k is EventKind.FINISHED or k is EventKind.CANCELLED:
                started.pop((ev.tree, ev.path), None)
            elif k is EventKind.WORLD and ev.data:
                for row in ev.data.get("changes", ()):
                    self._changed[(str(row[0]), str(row[1]))] = wall
            elif k is EventKind.DEALLOCATED:
                for key in [key for key in started if key[0] == ev.tree]:
                    del started[key]
            recent.append(ev)
        if len(self._changed) > 512:
            cutoff = wall - 2.0
            self._changed = {k: t for k, t in self._changed.items() if t >= cutoff}

    def reset(self) -> None:
        """Forget what events told (a replay jumping back in time)."""
        self._inbox.clear()
        self._recent.clear()
        self._started.clear()
        self._started_nodes.clear()
        self._changed.clear()

    def started_at(self, tree: int, path: str) -> float | None:
        return self._started.get((tree, path))

    def _observe(self, walks: list[tuple[TreeRef, Walk]], now: float, tick: int,
                 shown: set[int]) -> None:
        """Polling: turn the differences from the last frame into events.

        Only the newest changes become Event objects (the panel shows a dozen);
        start times are kept by node, so no path is built for the rest.
        """
        seen = self._seen
        seen_start = self._started_nodes
        running = NodeState.RUNNING
        changes: list[tuple[TreeRef, Any, NodeState | None, NodeState]] = []
        for r, w in walks:
            before = seen.get(r.id)
            seen[r.id] = (w.nodes, w.states)
            if before is None:
                continue  # first sight: nothing to compare with (and no start times)
            b_nodes, b_states = before
            if b_nodes == w.nodes:  # the usual case: same nodes; compare states in C first
                if b_states == w.states:
                    continue
                pairs = [(w.nodes[i], b_states[i], s)
                         for i, s in enumerate(w.states) if s is not b_states[i]]
            else:
                old_of = dict(zip(b_nodes, b_states, strict=True))
                pairs = [(n, old_of.get(n, s), s) for n, s in zip(w.nodes, w.states, strict=True)]
            for n, old, st in pairs:
                if old is st or st is None:
                    continue
                changes.append((r, n, old, st))
                if st is running:
                    seen_start[n] = now
                elif old is running:
                    seen_start.pop(n, None)
            if r.finished and r.id not in self._finished_seen:
                self._finished_seen.add(r.id)
                changes.append((r, r.root, None, NodeState.ACCOMPLISHED))  # marker, below
        for r, n, old, st in changes[-(self._recent.maxlen or 1):]:
            path = self._info(r.id, n).path
            if n is r.root and r.finished and old is None and st is NodeState.ACCOMPLISHED:
                self._recent.append(Event(EventKind.DEALLOCATED, tick, now, r.id, path,
                                          reason=r.status))
            else:
                self._recent.append(Event(EventKind.STATE, tick, now, r.id, path,
                                          old.value if old is not None else None, st.value))
        for tid in [t for t in seen if t not in shown]:
            del seen[tid]
        if len(seen_start) > 4096:
            live = {n for _, w in walks for n, s in zip(w.nodes, w.states, strict=True)
                    if s is running}
            self._started_nodes = {n: t for n, t in seen_start.items() if n in live}
        if len(self._finished_seen) > 256:
            self._finished_seen &= shown

    # ------------------------------------------------------------ frames

    def _safe_frame(self) -> Frame:
        for _ in range(3):
            try:
                frame = self.render()
            except Exception:  # a tick changed the trees under our feet: try again
                log.debug("live view frame failed", exc_info=True)
                continue
            frame.raw = True  # drawn by rich's Live on a terminal
            self._last_frame = frame
            return frame
        return self._last_frame if self._last_frame is not None else Frame([Line("…")])

    def _info(self, tree: int, n: Any) -> NodeInfo:
        cache = self._cache.get(tree)
        if cache is None:
            cache = self._cache[tree] = {}
        info = cache.get(n)
        if info is None:
            info = cache[n] = node_info(n)
        return info

    def render(self, width: int | None = None, height: int | None = None) -> Frame:
        """One frame (tests print it into a recording console, or read its lines)."""
        self._drain()
        self.frames += 1
        src = self.source
        width = max(40, width or self.console.width)
        total_h = height or self.height or self.console.height
        total_h = max(8, total_h - 1)  # one spare line: rich's live cursor needs it
        now = src.now()
        wall = time.monotonic()
        data = src.world_data()
        refs = src.view_trees(self.keep_finished)
        side = self.side if self.side is not None else width >= 110
        body_h = total_h - 2  # header and legend
        tree_budget = max(3, body_h - 2 if side else (body_h * 3) // 5 - 2)
        walks: list[tuple[TreeRef, Walk]] = []
        least = 0  # lines the walked trees need at the tightest fold level
        skipped = 0
        for r in refs:
            if least > tree_budget:
                # The screen is full of active branches already: trees further down
                # cannot be drawn, so they are not walked (a frame costs what it shows).
                skipped += 1
                continue
            w = Walk(r, self._focus_fn(r))
            if self._focus_match is not None and not w.matched and not self._tree_in_focus(r):
                continue
            if self.active_only and not w.active:
                continue
            walks.append((r, w))
            least += w.lines_at(5)
        shown = {r.id for r, _ in walks}
        for tid in [t for t in self._cache if t not in shown]:
            del self._cache[tid]
        if self.watch == "poll":
            self._observe(walks, now, src.ticks(), shown)

        rows, summary = self._rows(walks, tree_budget, skipped)
        tree_lines = self._tree_lines(rows, summary, now, wall, data)
        lines: list[Line] = [self._header(now, wall, refs, walks).fit(width)]
        if side:
            side_w = max(40, min(64, width * 2 // 5))
            left = box("trees", tree_lines, width - side_w, tree_budget)
            right = self._side_panels(rows, walks, data, wall, body_h, side_w)
            for k in range(max(len(left), len(right))):
                t = left[k] if k < len(left) else Line(" " * (width - side_w))
                if k < len(right):
                    t.extend(right[k])
                lines.append(t)
        else:
            lines.extend(box("trees", tree_lines, width, tree_budget))
            lines.extend(self._side_panels(rows, walks, data, wall,
                                           total_h - len(lines) - 1, width))
        lines.append(legend().fit(width))
        return Frame(lines[:total_h])

    def _focus_fn(self, ref: TreeRef) -> Callable[[Any], bool] | None:
        m = self._focus_match
        if m is None:
            return None
        return lambda n: m(self._info(ref.id, n).call)

    def _tree_in_focus(self, ref: TreeRef) -> bool:
        m = self._focus_match
        return m is None or m(ref.task)

    def _rows(self, walks: list[tuple[TreeRef, Walk]], budget: int,
              skipped: int = 0) -> tuple[list[Row], str]:
        idle = [(r, w) for r, w in walks if not w.active]
        level = 5
        for lv in range(6):
            n = sum(w.lines_at(lv) for _, w in walks)
            if lv >= 4 and (idle or skipped):
                n += 1  # the summary line
            if n <= budget:
                level = lv
                break
        rows: list[Row] = []
        for r, w in walks:
            if level >= 4 and not w.active:
                continue
            rows.extend(fold_rows(r, w, level))
        summary = ""
        if level >= 4 and idle:
            n_fin = sum(1 for r, _ in idle if r.finished)
            parts = []
            if len(idle) - n_fin:
                parts.append(f"{len(idle) - n_fin} idle tree(s)")
            if n_fin:
                parts.append(f"{n_fin} finished tree(s)")
            summary = " and ".join(parts) + " not shown (--focus PATTERN picks trees)"
        if skipped:
            more = f"{skipped} more tree(s) below"
            summary = f"{more}; {summary}" if summary else f"{more} (--focus PATTERN picks trees)"
        room = budget - (1 if summary else 0)
        if len(rows) > room:
            cut = len(rows) - (room - 1)
            rows = rows[: room - 1]
            more = f"… {cut} more line(s)"
            summary = more if not summary else f"{more}; {summary}"
        return rows, summary

    def _tree_lines(self, rows: list[Row], summary: str, now: float, wall: float,
                    data: Mapping[str, Any]) -> list[Line]:
        spin = SPINNER[int(wall * 10) % len(SPINNER)]
        holders = self.source.holders() if any(r.state is NodeState.WAITING for r in rows) else {}
        out = [self._line(row, now, spin, holders, data) for row in rows]
        if summary:
            out.append(Line(summary, "dim italic"))
        if not out:
            out.append(Line("no trees", "dim"))
        return out

    def _line(self, row: Row, now: float, spin: str, holders: dict[str, str],
              data: Mapping[str, Any]) -> Line:
        n = row.node
        info = self._info(row.tree.id, n)
        state = row.state
        name = state.value if state is not None else "new"
        style = STATE_STYLE.get(name, ("", ""))[0]
        t = Line(row.prefix, "dim")
        t.append(("↺ " if info.loop else "● " if info.concrete else "○ "), style)
        t.append(info.call, f"{style} bold" if info.concrete else f"{style} italic")
        t.append("  " + name, style)
        emph = _emphasis_label(n)
        if emph:
            t.append(emph, "dim")
        if state is NodeState.RUNNING and not row.tree.finished:
            job = getattr(n, "job", None)  # a live node knows exactly when it started
            t0 = getattr(job, "started", None)
            if t0 is None:
                t0 = self._started_nodes.get(n)
            if t0 is None:
                t0 = self.started_at(row.tree.id, info.path)
            if t0 is not None:
                t.append(f" {max(0.0, now - t0):.1f}s", style)
            t.append(" " + spin, style)
        elif state is NodeState.WAITING:
            res = getattr(n, "waiting_for", None)
            t.append(f" for {res or 'a resource'}", style)
            holder = holders.get(res) if res else None
            if holder:
                t.append(f" (held by {_short(holder)})", "dim")
        elif state is NodeState.FAILED:
            reason = getattr(n, "reason", None)
            if reason:
                t.append(" — " + clean(str(reason)), "red")
        if row.tree.finished and n is row.tree.root:
            status = row.tree.status
            if status == "accomplished":
                t.append("  ✔ done", "dim")
            elif status == "failed":
                t.append("  ✘ tree failed", "bold red")
            else:
                t.append(f"  [{status}]", "dim")
        if info.loop:
            t.append(f" ↺ {info.loop}", "dim")
        if row.hidden:
            t.append(f"  ▸ {row.hidden} folded", "dim")
        if info.pre is not None:
            t.append("  [", "dim")
            condition_line(info.pre, data, t)
            t.append("]", "dim")
        return t

    def _header(self, now: float, wall: float, refs: list[TreeRef],
                walks: list[tuple[TreeRef, Walk]]) -> Line:
        src = self.source
        ticks = src.ticks()
        t_mark, k_mark = self._rate_mark
        if wall - t_mark >= 0.5:
            rate = (ticks - k_mark) / (wall - t_mark)
            self._rate = rate if not self._rate else 0.5 * self._rate + 0.5 * rate
            self._rate_mark = (wall, ticks)
        elif not self._rate and wall > t_mark:  # the first half second: the mean so far
            self._rate_now = (ticks - k_mark) / (wall - t_mark)
        live = sum(1 for r in refs if not r.finished)
        nodes = sum(r.size for r in refs if not r.finished)
        clock = {True: "sim", False: "wall clock", None: "clock"}[src.simulated]
        t = Line(f" {self.title} ", "bold reverse")
        t.append(f" {src.label}  ")
        t.append(f"{clock} {now:.2f} s", "bold")
        rate = self._rate or self._rate_now
        t.append(f" · wall {wall - self._wall0:.1f} s · tick {ticks:,} · {rate:,.0f} ticks/s"
                 f" · {live} live tree(s), {nodes} nodes")
        if self.mode == "live":
            t.append(f" · {1 / self.interval:.0f} fps", "dim")
        if self.focus:
            t.append(f" · focus {self.focus}", "dim")
        return t

    def _side_panels(self, rows: list[Row], walks: list[tuple[TreeRef, Walk]],
                     data: Mapping[str, Any], wall: float, height: int,
                     width: int) -> list[Line]:
        res = self._resource_lines(walks)
        cond = self._condition_lines(rows, data)
        world = self._world_lines(rows, data, wall)
        evs = self._event_lines()
        # Heights: the small panels get what they need (up to a share), events the rest.
        room = height - 8  # four boxes' borders
        if room < 4:
            return box("events", evs, width, height - 2) if height >= 3 else []
        h_res = min(len(res) or 1, max(1, room // 6))
        h_cond = min(len(cond) or 1, max(1, room // 4))
        h_world = min(len(world) or 1, max(1, room // 3))
        h_ev = max(1, room - h_res - h_cond - h_world)
        return [
            *box("world (values the shown conditions read)", world, width, h_world),
            *box("conditions of active nodes", cond, width, h_cond),
            *box("resources", res, width, h_res),
            *box(f"last {self._recent.maxlen} events" if self.watch != "poll"
                  else "recent changes (seen by the view)", evs, width, h_ev),
        ]

    def _resource_lines(self, walks: list[tuple[TreeRef, Walk]]) -> list[Line]:
        holders = self.source.holders()
        waiting: dict[str, list[str]] = {}
        for r, w in walks:
            for n in w.waiting:
                res = getattr(n, "waiting_for", None) or "?"
                waiting.setdefault(res, []).append(self._info(r.id, n).call)
        out: list[Line] = []
        for res in sorted(set(holders) | set(waiting)):
            t = Line(f"{res:<14} ", "bold")
            h = holders.get(res)
            if h:
                t.append(_short(h), STATE_STYLE["running"][0])
            else:
                t.append("free", "dim")
            if res in waiting:
                t.append("  waiting: " + ", ".join(waiting[res]), STATE_STYLE["waiting"][0])
            out.append(t)
        return out

    def _condition_lines(self, rows: list[Row], data: Mapping[str, Any]) -> list[Line]:
        out: list[Line] = []
        for row in rows:
            s = row.state
            if s is None or row.tree.finished:
                continue
            info = self._info(row.tree.id, row.node)
            if not (s in ACTIVE or (s is NodeState.ENABLED and info.concrete)):
                continue
            t = Line(info.call, STATE_STYLE.get(s.value, ("", ""))[0])
            if info.pre is not None:
                t.append("  pre ", "dim")
                condition_line(info.pre, data, t)
            t.append("  post ", "dim")
            if info.post is not None:
                condition_line(info.post, data, t)
            else:
                t.append(info.post_text)
            out.append(t)
        return out

    def _world_lines(self, rows: list[Row], data: Mapping[str, Any], wall: float) -> list[Line]:
        # Keys of active nodes first: they are what the run waits on.
        keys: dict[tuple[str, str], None] = {}
        for active_first in (True, False):
            for row in rows:
                if (row.state in ACTIVE) is active_first:
                    for k in self._info(row.tree.id, row.node).reads:
                        keys[k] = None
        out: list[Line] = []
        changed = self._changed
        polling = self.watch == "poll"
        seen = self._world_seen
        rows: list[list[Any]] = []
        for e, a in keys:
            value = data.get(e, {}).get(a)
            if polling:
                old = seen.get((e, a), _UNSEEN)
                if old is not _UNSEEN and (old != value or type(old) is not type(value)):
                    changed[(e, a)] = wall
                    rows.append([e, a, old, value])
                seen[(e, a)] = value
            recent = wall - changed.get((e, a), -1e9) < 1.5
            t = Line("● " if recent else "  ", "yellow")
            t.append(f"{e}.{a}", "bold" if recent else "")
            t.append(" = ")
            if value is None:
                t.append("—", "red dim")
            else:
                t.append(clean(_value(value)), "green" if value else "red")
            out.append(t)
        if rows:
            self._recent.append(Event(EventKind.WORLD, self.source.ticks(), self.source.now(),
                                      data={"changes": rows}))
        if polling and len(seen) > 4 * len(keys) + 256:
            self._world_seen = {k: seen[k] for k in keys if k in seen}
        return out

    def _event_lines(self) -> list[Line]:
        out: list[Line] = []
        for ev in reversed(self._recent):  # newest first
            t = Line(f"{ev.time:8.2f} ", "dim")
            what = clean(split_path(ev.path)[-1]) if ev.path else ""
            k = ev.kind
            if k is EventKind.STATE:
                t.append(what + " ")
                t.append(f"{ev.old or '·'} → ", "dim")
                t.append(ev.new or "?", STATE_STYLE.get(ev.new or "", ("", ""))[0])
            elif k is EventKind.WORLD:
                rows = (ev.data or {}).get("changes", [])
                t.append("world ", "yellow")
                t.append(clean(", ".join(f"{r[0]}.{r[1]}={_value(r[3])}" for r in rows[:4])))
                if len(rows) > 4:
                    t.append(f" (+{len(rows) - 4})", "dim")
            else:
                t.append(k.value + " ", _EVENT_STYLE.get(k, ""))
                t.append(what)
                if ev.reason:
                    t.append(f" ({clean(ev.reason)})", "dim")
            out.append(t)
        return out


_EVENT_STYLE = {
    EventKind.STARTED: STATE_STYLE["running"][0],
    EventKind.FAILED: "bold red", EventKind.TREE_FAILED: "bold red",
    EventKind.CANCELLED: "magenta", EventKind.RETRY: "yellow",
    EventKind.ACCOMPLISHED: "blue", EventKind.ALLOCATED: "green",
}


def _focus_matcher(pattern: str | None) -> Callable[[str], bool] | None:
    if not pattern:
        return None
    if not any(ch in pattern for ch in "*?["):
        return lambda s: pattern in s
    compiled = re.compile(fnmatch.translate(pattern))
    return lambda s: compiled.match(s) is not None


def _emphasis_label(n: Any) -> str:
    """`` ⚑0.7`` for a node with an emphasis (live: its value now; replayed: as written)."""
    if getattr(n, "emph", None) is not None:
        return f" ⚑{n.emphasis:g}"
    text = getattr(n, "emphasis_text", None)
    return f" ⚑{clean(str(text))}" if text else ""


def _short(path: str) -> str:
    """``kr60_transfer(b2) in store(b2)`` from a full node path."""
    parts = split_path(path)
    if len(parts) <= 1:
        return clean(path)
    return clean(f"{parts[-1]} in {parts[0]}")


def _value(v: Any) -> str:
    if v is True:
        return "true"
    if v is False:
        return "false"
    if isinstance(v, str):
        return v
    return json.dumps(v, default=str)
