"""Watching a run: one plain line per state change off a terminal, a live tree on one.

:class:`LinePrinter` is the terminal-less fallback (CI logs, pipes): no escape
codes, one line per event that a person follows. The live widget itself is
:class:`htnexec.view.LiveView`; :func:`run_live` is the one-call form.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, TextIO

from .events import Event, EventKind

if TYPE_CHECKING:
    from .executive import Executive, RunResult

__all__ = ["LinePrinter", "run_live"]

_SHOWN = frozenset({
    EventKind.STATE, EventKind.STARTED, EventKind.CANCELLED, EventKind.FAILED,
    EventKind.RETRY, EventKind.ACCOMPLISHED, EventKind.TREE_FAILED, EventKind.DEALLOCATED,
    EventKind.ALLOCATED, EventKind.LOOP,
})


def format_line(ev: Event) -> str:
    """``[ tick     time] what path (reason)``, plus what a waiting node waits for."""
    line = str(ev)
    data = ev.data or {}
    if ev.kind is EventKind.STATE and ev.new == "waiting" and data.get("resource"):
        line += f" for {data['resource']}"
        if data.get("holder"):
            line += f" (held by {data['holder']})"
    elif ev.kind is EventKind.STARTED and int(data.get("attempt", 1) or 1) > 1:
        line += f" (attempt {data['attempt']})"
    return line


class LinePrinter:
    """Plain lines, no escape codes: for CI logs and pipes. Flushes each line."""

    def __init__(self, out: TextIO, kinds: frozenset[EventKind] = _SHOWN) -> None:
        self.out = out
        self.kinds = kinds
        self.closed = False

    def __call__(self, ev: Event) -> None:
        if ev.kind in self.kinds and not self.closed:
            try:
                self.out.write(format_line(ev) + "\n")
                self.out.flush()
            except BrokenPipeError:
                self.closed = True  # `| head` has read enough: say so once, then keep quiet
                raise


def run_live(ex: Executive, max_ticks: int | None = None, **view_options: Any) -> RunResult:
    """Run ``ex`` with its live view on (plain lines when there is no terminal)."""
    from .view import LiveView

    with LiveView(ex, **view_options):
        return ex.run(max_ticks=max_ticks)
