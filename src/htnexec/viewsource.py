"""What the live view reads: a tree as :class:`TreeRef`, a source as :class:`ViewSource`.

A source is an executive (through :class:`ExecutiveSource`) or a replayed log
(:class:`~htnexec.recording.ReplayState`); this module is kept apart from the
widget so that the replay can offer trees without importing it.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING, Any, NamedTuple, Protocol

if TYPE_CHECKING:
    from .executive import Executive

__all__ = ["ExecutiveSource", "TreeRef", "ViewSource"]


class TreeRef(NamedTuple):
    """One tree as the view sees it: live or finished, with its root node."""

    id: int
    task: str
    status: str
    root: Any
    finished: bool
    size: int = 0


class ViewSource(Protocol):
    """What the view reads: an executive (through :class:`ExecutiveSource`) or a replay."""

    label: str
    simulated: bool | None

    def now(self) -> float: ...
    def ticks(self) -> int: ...
    def view_trees(self, keep_finished: int) -> list[TreeRef]: ...
    def holders(self) -> dict[str, str]: ...
    def world_data(self) -> Mapping[str, Mapping[str, Any]]: ...


class ExecutiveSource:
    """Reads an executive from the drawing thread without locks.

    Every read is a single C-level copy (``list(dict.values())``, a slice) or is
    retried, so a tick changing the trees meanwhile costs at worst a stale frame.
    """

    label = "live"

    def __init__(self, executive: Executive) -> None:
        self.ex = executive
        self.simulated = bool(getattr(executive.clock, "simulated", False))

    def now(self) -> float:
        return float(self.ex.clock.now())

    def ticks(self) -> int:
        return int(self.ex.ticks)

    def view_trees(self, keep_finished: int) -> list[TreeRef]:
        live = [TreeRef(t.id, t.task, t.status, t.root, False, t.size)
                for t in list(self.ex.trees.values())]
        done = self.ex.finished_trees[-keep_finished:] if keep_finished > 0 else []
        ids = {r.id for r in live}
        return live + [TreeRef(t.id, t.task, t.status, t.root, True, t.size) for t in done
                       if t.id not in ids]

    def holders(self) -> dict[str, str]:
        for _ in range(5):
            try:
                return self.ex.holders
            except RuntimeError:  # "dictionary changed size during iteration": a tick ran
                continue
        return {}

    def world_data(self) -> Mapping[str, Mapping[str, Any]]:
        return self.ex.world.data
