"""Watching a run: one plain line per state change off a terminal, a live tree on one.

:class:`~htnexec.lines.LinePrinter` is the terminal-less fallback (CI logs, pipes);
the live widget itself is :class:`htnexec.view.LiveView`; :func:`run_live` is the
one-call form. This module sits above both, so neither imports it.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from .lines import LinePrinter, format_line

if TYPE_CHECKING:
    from .executive import Executive, RunResult

__all__ = ["LinePrinter", "format_line", "run_live"]


def run_live(ex: Executive, max_ticks: int | None = None, **view_options: Any) -> RunResult:
    """Run ``ex`` with its live view on (plain lines when there is no terminal)."""
    from .view import LiveView  # imports rich: only when a view is wanted

    with LiveView(ex, **view_options):
        return ex.run(max_ticks=max_ticks)
