"""What happens during a run, as typed events that observers subscribe to.

The live view, the JSONL log, replay and tests are all subscribers; the
executive never prints. Each kind is documented because they are, with node
states, the vocabulary of the library.
"""

from __future__ import annotations

import enum
import json
import math
from dataclasses import dataclass, field
from typing import Any

from .tree import split_path

__all__ = ["Event", "EventKind", "EventRecorder"]


class EventKind(enum.StrEnum):
    ALLOCATED = "allocated"
    """A task was allocated: a new tree is live."""
    STATE = "state"
    """A node changed state (``old`` → ``new``)."""
    STARTED = "started"
    """A concrete node's primitive was started (``data.attempt`` counts from 1)."""
    FINISHED = "finished"
    """A primitive ended on its own (``data.outcome``: ok / error / false)."""
    CANCELLED = "cancelled"
    """A running primitive was pre-empted; ``reason`` says why."""
    RETRY = "retry"
    """A primitive ended with its postcondition still false and will run again."""
    FAILED = "failed"
    """A concrete node gave up (retries exhausted); ``reason`` says why."""
    LOOP = "loop"
    """A loop back-edge turned enabled and re-armed its ancestor."""
    PRUNED = "pruned"
    """A lazily grown (recursive) subtree was forgotten; it grows again when enabled."""
    ACCOMPLISHED = "accomplished"
    """A tree's root postcondition holds."""
    DEALLOCATED = "deallocated"
    """A tree left the executive (accomplished, failed or removed)."""
    TREE_FAILED = "tree_failed"
    """A tree can no longer progress: a node failed and nothing else can run."""
    WORLD = "world"
    """World values changed (``data.changes``: [[entity, attr, old, new], ...])."""
    CONDITION_FAILED = "condition_failed"
    """A node's condition could not be evaluated (a world value whose truth or equality
    raises); it counts as false. ``reason`` says which and why; ``data.condition``: pre/post."""
    RELOADED = "reloaded"
    """The task files were read again: ``data.ok``; ``data.errors`` when the running
    version was kept; ``data.regrounded`` (tasks) and ``data.cancelled`` (paths)."""
    SENSOR_FAILED = "sensor_failed"
    """A sensor raised (``reason``; ``data``: sensor, failures in a row, retry_in seconds,
    traceback); it is called again after the back-off and the run goes on."""


@dataclass(slots=True)
class Event:
    """One thing that happened, at a tick and a clock time."""

    kind: EventKind
    tick: int
    time: float
    tree: int = 0
    path: str = ""
    old: str | None = None
    new: str | None = None
    primitive: str | None = None
    reason: str | None = None
    data: dict[str, Any] | None = field(default=None)

    def to_dict(self) -> dict[str, Any]:
        d: dict[str, Any] = {"kind": self.kind.value, "tick": self.tick, "time": self.time}
        if self.tree:
            d["tree"] = self.tree
        if self.path:
            d["path"] = self.path
        for key in ("old", "new", "primitive", "reason", "data"):
            value = getattr(self, key)
            if value is not None:
                d[key] = value
        return d

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), default=str, sort_keys=True)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Event:
        """An event from its JSON form; ``ValueError`` naming the field when it is not one."""
        tick, time_ = d.get("tick"), d.get("time")
        if type(tick) is not int or tick < 0:
            raise ValueError(f"tick must be a whole number >= 0, not {_shown(tick)}")
        if type(time_) not in (int, float) or not math.isfinite(time_):
            raise ValueError(f"time must be a finite number, not {_shown(time_)}")
        tree = d.get("tree", 0)
        if type(tree) is not int or tree < 0:
            raise ValueError(f"tree must be a whole number >= 0, not {_shown(tree)}")
        for key in ("path", "old", "new", "primitive", "reason"):
            if d.get(key) is not None and not isinstance(d[key], str):
                raise ValueError(f"{key} must be text, not {_shown(d[key])}")
        data = d.get("data")
        if data is not None and not isinstance(data, dict):
            raise ValueError(f"data must be an object, not {_shown(data)}")
        return cls(
            EventKind(d["kind"]), tick, float(time_), tree, d.get("path") or "", d.get("old"),
            d.get("new"), d.get("primitive"), d.get("reason"), data,
        )

    def __str__(self) -> str:
        what = self.kind.value
        if self.kind is EventKind.STATE:
            what = f"{self.old or '-'} -> {self.new}"
        parts = [f"[{self.tick:>5} {self.time:8.2f}s]", what]
        if self.path:
            parts.append(self.path)
        if self.reason:
            parts.append(f"({self.reason})")
        return " ".join(parts)


def _shown(value: Any) -> str:
    text = json.dumps(value, default=str)
    return text if len(text) <= 40 else text[:37] + "..."


class EventRecorder:
    """A subscriber that keeps every event (for tests and small runs)."""

    def __init__(self, kinds: set[EventKind] | None = None) -> None:
        self.events: list[Event] = []
        self.kinds = kinds

    def __call__(self, event: Event) -> None:
        if self.kinds is None or event.kind in self.kinds:
            self.events.append(event)

    def of(self, kind: EventKind) -> list[Event]:
        return [e for e in self.events if e.kind is kind]

    def started(self) -> list[str]:
        """The grounded calls of started primitives, in order: the action sequence."""
        return [split_path(e.path)[-1] for e in self.events if e.kind is EventKind.STARTED]
