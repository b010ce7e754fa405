"""Event logs: one JSON object per line, flushed as it goes, and their replay.

A killed run leaves a readable log up to its last event. Replay rebuilds the
trees' states from the log alone: no task files, no backend.
"""

from __future__ import annotations

import json
import sys
import time
from typing import Any, TextIO

from .errors import ConfigurationError
from .events import Event, EventKind

__all__ = ["JsonlLog", "ReplayState", "read_log", "replay"]


class JsonlLog:
    """Subscriber writing each event as a JSON line, with the wall time it was seen."""

    def __init__(self, out: TextIO) -> None:
        self.out = out
        self._t0 = time.monotonic()

    def __call__(self, ev: Event) -> None:
        d = ev.to_dict()
        d["wall"] = round(time.monotonic() - self._t0, 6)
        self.out.write(json.dumps(d, default=str, sort_keys=True) + "\n")
        self.out.flush()


def read_log(path: str) -> list[Event]:
    events: list[Event] = []
    try:
        f = open(path, encoding="utf-8")  # noqa: SIM115
    except OSError as e:
        raise ConfigurationError(f"{path}: cannot read the log ({e.strerror})") from None
    with f:
        for i, line in enumerate(f, 1):
            line = line.strip()
            if not line:
                continue
            try:
                events.append(Event.from_dict(json.loads(line)))
            except (ValueError, KeyError, TypeError) as e:
                # A run killed mid-write leaves a torn last line; anything else is an error.
                if f.read(1) == "":
                    break
                raise ConfigurationError(f"{path}:{i}: not an htnexec event ({e})") from None
    return events


class ReplayState:
    """Node states per tree, rebuilt from events: path → state."""

    def __init__(self) -> None:
        self.trees: dict[int, dict[str, str]] = {}
        self.tasks: dict[int, str] = {}
        self.status: dict[int, str] = {}
        self.time = 0.0
        self.tick = 0

    def apply(self, ev: Event) -> None:
        self.time, self.tick = ev.time, ev.tick
        if ev.kind is EventKind.ALLOCATED:
            self.trees[ev.tree] = {}
            self.tasks[ev.tree] = (ev.data or {}).get("task", ev.path)
            self.status[ev.tree] = "active"
        elif ev.kind is EventKind.STATE and ev.new is not None:
            self.trees.setdefault(ev.tree, {})[ev.path] = ev.new
        elif ev.kind is EventKind.DEALLOCATED:
            self.status[ev.tree] = ev.reason or "deallocated"

    def text(self) -> str:
        lines: list[str] = []
        for tid, nodes in self.trees.items():
            lines.append(f"tree {tid} {self.tasks.get(tid, '?')} [{self.status.get(tid)}]")
            for path, state in nodes.items():
                depth = path.count("/")
                lines.append(f"{'  ' * (depth + 1)}{path.rsplit('/', 1)[-1]}  {state}")
        return "\n".join(lines)


def replay(path: str, speed: float = 0.0, at: float | None = None, step: bool = False,
           out: TextIO | None = None) -> int:
    out = out or sys.stdout
    events = read_log(path)
    state = ReplayState()
    last = events[0].time if events else 0.0
    for ev in events:
        if at is not None and ev.time > at:
            break
        if at is None:
            if speed > 0 and ev.time > last:
                time.sleep((ev.time - last) / speed)
            print(str(ev), file=out)
            if step:
                input()
        last = ev.time
        state.apply(ev)
    print(state.text(), file=out)
    return 0
