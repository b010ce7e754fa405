"""Plain event lines: the terminal-less way to follow a run (CI logs, pipes).

No escape codes and no rich: one line per event a person follows, flushed as it
goes. The live widget (:mod:`htnexec.view`) falls back to this off a terminal.
"""

from __future__ import annotations

from typing import TextIO

from .events import Event, EventKind

__all__ = ["LinePrinter", "format_line"]

_SHOWN = frozenset({
    EventKind.STATE, EventKind.STARTED, EventKind.CANCELLED, EventKind.FAILED,
    EventKind.RETRY, EventKind.ACCOMPLISHED, EventKind.TREE_FAILED, EventKind.DEALLOCATED,
    EventKind.ALLOCATED, EventKind.LOOP, EventKind.SENSOR_FAILED, EventKind.RELOADED,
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
    elif ev.kind is EventKind.RELOADED:
        files = len(data.get("files", ()))
        line += f" {files} file(s): " + ("ok" if data.get("ok") else "refused")
        if data.get("regrounded"):
            line += f", regrounded {', '.join(data['regrounded'])}"
    elif ev.kind is EventKind.SENSOR_FAILED:
        line += f" {data.get('sensor', '?')}: called again in {data.get('retry_in', 0):g} s"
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
