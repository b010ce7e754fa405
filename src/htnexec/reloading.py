"""Hot reload: new task files for a running executive, without stopping its work.

A reload re-reads and re-checks the task files. With any error the executive keeps
the version it runs, and the errors are reported (a ``reloaded`` event with
``ok: false``). When clean, trees allocated from then on use the new schemata,
while live trees keep theirs — unless re-grounding is asked for: then each live tree
is grounded again from the new schemata, and its nodes that still exist (same path,
same primitive) keep their running primitive, attempts and failures; running
primitives of nodes that no longer exist are cancelled (their cancel hooks run).

:class:`Watcher` polls the files' modification times from a thread and asks the
executive for a reload, which it does between two ticks (``htnexec run --watch``).
"""

from __future__ import annotations

import threading
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .errors import HtnError
from .events import EventKind
from .repository import Repository
from .tree import Tree

# The executive is typed Any: it imports this module (Executive.reload), and this
# module works on its insides, so naming its class here would close an import circle.
Executive = Any

__all__ = ["ReloadResult", "Watcher", "reload"]


@dataclass
class ReloadResult:
    """What a reload did."""

    ok: bool
    files: list[str] = field(default_factory=list)
    errors: list[str] = field(default_factory=list)
    """``FILE:LINE:COL: error: ...`` lines, when the new version was refused."""
    regrounded: dict[str, Tree] = field(default_factory=dict)
    """Task → its new live tree (the old tree object is left behind)."""
    cancelled: list[str] = field(default_factory=list)
    """Paths of running primitives whose node no longer exists."""


def reload(ex: Executive, paths: Iterable[str] | None = None,
           reground: bool = False) -> ReloadResult:
    """Re-read the task files into ``ex``; see the module docstring."""
    where = tuple(str(p) for p in paths) if paths else ex.repo.paths
    if not where:
        return _refused(ex, [], ["nothing to reload: the executive's tasks were not loaded "
                                 "from files; give the paths"])
    try:
        new = Repository.collect(*where)
    except HtnError as e:
        return _refused(ex, list(where), [str(e)])
    files = sorted(new.sources)
    errors = [d.format(caret=False) for d in new.diagnostics if d.severity == "error"]
    if errors:
        return _refused(ex, files, errors)
    old = ex.repo
    ex.repo = new
    ex._checked.clear()
    fresh: dict[int, Tree] = {}
    if reground:
        try:
            for tree in ex.trees.values():  # every tree must ground before any is replaced
                fresh[tree.id] = ex._ground(tree.task)
        except HtnError as e:
            ex.repo = old
            ex._checked.clear()
            return _refused(ex, files, [str(e)])
    result = ReloadResult(True, files)
    for tree_id, t in fresh.items():
        result.cancelled += _swap(ex, ex.trees[tree_id], t)
        result.regrounded[t.task] = t
    if ex._subs:
        ex._emit(EventKind.RELOADED, data={
            "ok": True, "files": files, "regrounded": sorted(result.regrounded),
            "cancelled": result.cancelled})
    return result


def _refused(ex: Executive, files: list[str], errors: list[str]) -> ReloadResult:
    if ex._subs:
        ex._emit(EventKind.RELOADED, reason="the running version is kept",
                 data={"ok": False, "files": files, "errors": errors})
    return ReloadResult(False, files, errors)


def _swap(ex: Executive, old: Tree, new: Tree) -> list[str]:
    """Put ``new`` in ``old``'s place, moving over what still has a node to go to."""
    by_path = {n.path: n for n in old.nodes()}
    for n in new.nodes():
        was = by_path.get(n.path)
        if was is None or not (was.concrete and n.concrete and was.name == n.name):
            continue
        n.attempts, n.failed, n.reason = was.attempts, was.failed, was.reason
        job = was.job
        if job is not None:  # the primitive goes on, now on behalf of the new node
            was.job = None
            del ex._jobs[was]
            job.node = n
            job.ctx.node = n
            n.job = job
            ex._jobs[n] = job
            for r in job.spec.resources:
                if ex._holders.get(r) is was:
                    ex._holders[r] = n
    cancelled = [n.path for n in old.nodes() if n.job is not None]
    ex.deallocate(old, "regrounded")  # cancels what is left running, with the reason
    ex._adopt(new)
    return cancelled


class Watcher:
    """Polls task files for changes from a thread; asks ``ex`` for a reload on each."""

    def __init__(self, ex: Executive, paths: Iterable[str], interval: float = 0.5,
                 reground: bool = False) -> None:
        self.ex = ex
        self.paths = [Path(p) for p in paths]
        self.interval = interval
        self.reground = reground
        self._stop = threading.Event()
        self._seen = self._snapshot()
        self._thread = threading.Thread(target=self._loop, name="htnexec-watch", daemon=True)

    def _snapshot(self) -> dict[str, tuple[int, int]]:
        seen: dict[str, tuple[int, int]] = {}
        for p in self.paths:
            files = sorted(p.rglob("*.schema")) if p.is_dir() else [p]
            for f in files:
                try:
                    st = f.stat()
                except OSError:
                    continue
                seen[str(f)] = (st.st_mtime_ns, st.st_size)
        return seen

    def _loop(self) -> None:
        while not self._stop.wait(self.interval):
            now = self._snapshot()
            if now != self._seen:
                self._seen = now
                self.ex.request_reload([str(p) for p in self.paths], reground=self.reground)

    def __enter__(self) -> Watcher:
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        self._thread.join()
