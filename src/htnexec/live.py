"""Watching a run: one line per state change off a terminal, a live tree on one."""

from __future__ import annotations

from typing import Any, TextIO

from .events import Event, EventKind

__all__ = ["LinePrinter", "run_live"]

_SHOWN = {
    EventKind.STATE, EventKind.STARTED, EventKind.CANCELLED, EventKind.FAILED,
    EventKind.RETRY, EventKind.ACCOMPLISHED, EventKind.TREE_FAILED, EventKind.DEALLOCATED,
    EventKind.ALLOCATED, EventKind.LOOP,
}


class LinePrinter:
    """Plain lines, no escape codes: for CI logs and pipes."""

    def __init__(self, out: TextIO) -> None:
        self.out = out

    def __call__(self, ev: Event) -> None:
        if ev.kind in _SHOWN:
            self.out.write(str(ev) + "\n")


def run_live(ex: Any, max_ticks: int | None = None) -> Any:
    """Run ``ex`` while drawing its trees with rich (a fuller view is in ``htnexec.view``)."""
    from rich.console import Group
    from rich.live import Live

    from .display import to_rich

    def render() -> Group:
        return Group(*(to_rich(t) for t in ex.trees.values()))

    with Live(render(), refresh_per_second=10, transient=False) as live:
        result = ex.run(max_ticks=max_ticks, until=lambda: (live.update(render()), False)[1])
    return result
