"""The world: entity → attribute → value, the state every condition reads.

Writes are cheap and remembered as *changes* (which keys, and their value before),
so the executive re-evaluates only the conditions that read a changed key.
Values are JSON data: ``None``, booleans, numbers, strings, lists and objects.

Writes are thread-safe: a sensor thread or another library's callback may call
:meth:`World.set` while the executive runs, and a sleeping executive wakes at once.
"""

from __future__ import annotations

import copy
import json
import os
import threading
from collections.abc import Callable, Iterator, Mapping
from typing import Any

from .errors import WorldError
from .jsonfile import JsonInputError, parse_json, read_json

__all__ = ["World"]

_UNSET: Any = object()

Listener = Callable[[str, str, Any, Any], None]


class World:
    """A mutable world state with change tracking.

    >>> w = World({"b1": {"taken": True}})
    >>> w.get("b1", "taken"), w.get("b1", "known")
    (True, None)
    >>> w.set("b1", "known", True)
    True
    >>> w.set("b1", "known", True)   # no change, nothing to re-evaluate
    False
    """

    __slots__ = ("_changes", "_listeners", "_lock", "_wake", "data")

    def __init__(self, data: Mapping[str, Mapping[str, Any]] | None = None) -> None:
        self.data: dict[str, dict[str, Any]] = {}
        self._changes: dict[tuple[str, str], Any] = {}
        self._listeners: list[Listener] = []
        self._lock = threading.Lock()
        # Set by an executive while it sleeps: called after a write, from the writer's thread.
        self._wake: Callable[[], object] | None = None
        if data:
            self.update(data)

    # ------------------------------------------------------------ reading

    def get(self, entity: str, attr: str, default: Any = None) -> Any:
        """The value, or ``default`` when the world holds none (closed world)."""
        return self.data.get(str(entity), {}).get(attr, default)

    def has(self, entity: str, attr: str) -> bool:
        return attr in self.data.get(str(entity), {})

    def entity(self, entity: str) -> dict[str, Any]:
        """A copy of what the world holds about one entity."""
        return dict(self.data.get(str(entity), {}))

    def __contains__(self, entity: object) -> bool:
        return entity in self.data

    def __iter__(self) -> Iterator[str]:
        return iter(self.data)

    def items(self) -> Iterator[tuple[str, str, Any]]:
        for e, attrs in self.data.items():
            for a, v in attrs.items():
                yield e, a, v

    # ------------------------------------------------------------ writing

    def set(self, entity: str, attr: str, value: Any) -> bool:
        """Write one value; returns whether anything changed. Safe from any thread."""
        entity = str(entity)
        lock = self._lock
        lock.acquire()  # not `with`: half the cost, and this is the hot path of a run
        try:
            attrs = self.data.get(entity)
            if attrs is None:
                attrs = self.data[entity] = {}
            old = attrs.get(attr, _UNSET)
            if old is not _UNSET and type(old) is type(value):
                try:
                    if old == value:
                        return False
                except Exception:  # an array, or an __eq__ that raises: a change
                    pass
            attrs[attr] = value
            key = (entity, attr)
            if key not in self._changes:
                self._changes[key] = old
        finally:
            lock.release()
        self._changed(entity, attr, old, value)
        return True

    def unset(self, entity: str, attr: str) -> bool:
        """Forget a value (it then reads as missing: false). Safe from any thread."""
        entity = str(entity)
        with self._lock:
            attrs = self.data.get(entity)
            if not attrs or attr not in attrs:
                return False
            old = attrs.pop(attr)
            key = (entity, attr)
            if key not in self._changes:
                self._changes[key] = old
        self._changed(entity, attr, old, _UNSET)
        return True

    def update(self, data: Mapping[str, Mapping[str, Any]]) -> None:
        """Write many values: ``{"b1": {"taken": true}}``."""
        if not isinstance(data, Mapping):
            raise WorldError(f"a world is an object of entities, not {type(data).__name__}")
        for entity, attrs in data.items():
            if not isinstance(attrs, Mapping):
                raise WorldError(
                    f"entity {entity!r}: expected an object of attributes "
                    f"like {{\"taken\": true}}, got {type(attrs).__name__}"
                )
            for attr, value in attrs.items():
                self.set(str(entity), str(attr), value)

    def _changed(self, entity: str, attr: str, old: Any, new: Any) -> None:
        wake = self._wake
        if wake is not None:
            wake()
        for fn in self._listeners:
            fn(entity, attr, None if old is _UNSET else old, None if new is _UNSET else new)

    # ------------------------------------------------------------ changes

    def subscribe(self, fn: Listener) -> Callable[[], None]:
        """Call ``fn(entity, attr, old, new)`` on every change, in the writer's thread.

        Returns an unsubscribe function.
        """
        self._listeners.append(fn)
        return lambda: self._listeners.remove(fn)

    @property
    def dirty(self) -> bool:
        return bool(self._changes)

    def take_changes(self) -> dict[tuple[str, str], Any]:
        """The keys changed since the last call, with their earlier values."""
        if not self._changes:  # the idle tick's path: no lock to take
            return {}
        lock = self._lock
        lock.acquire()
        changes, self._changes = self._changes, {}
        lock.release()
        return changes

    # ------------------------------------------------------------ files

    def snapshot(self) -> dict[str, dict[str, Any]]:
        with self._lock:
            return copy.deepcopy(self.data)

    def to_json(self, **kw: Any) -> str:
        with self._lock:
            return json.dumps(self.data, sort_keys=True, **kw)

    @classmethod
    def from_json(cls, text: str | bytes, source: str = "<world>") -> World:
        try:
            data = parse_json(text, source)
        except JsonInputError as e:
            raise WorldError(str(e)) from None
        return cls._from_data(data, source)

    @classmethod
    def _from_data(cls, data: Any, source: str) -> World:
        if not isinstance(data, dict):
            raise WorldError(
                f"{source}: a world is a JSON object mapping entity → attribute → value, "
                f'like {{"b1": {{"taken": true}}}}; got {type(data).__name__}'
            )
        try:
            return cls(data)
        except WorldError as e:
            raise WorldError(f"{source}: {e}") from None

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> World:
        try:
            data = read_json(path, what="world file")
        except JsonInputError as e:
            raise WorldError(str(e)) from None
        return cls._from_data(data, str(path))

    def __repr__(self) -> str:
        return f"World({self.data!r})"
