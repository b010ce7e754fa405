"""What a database file is, found out before depal opens it for work.

:func:`inspect` reads the file's first bytes and, when it is an SQLite file, its list of
tables and a ``quick_check`` of its pages, without changing a byte and without leaving
SQLite's ``-wal``/``-shm`` side files (a WAL-mode file with no ``-wal`` beside it is read as
immutable); it notes whether the file and its folder may be written. :func:`refusal` says,
for the way a command opens its database (:data:`MODES`), whether that file may be used
and, if not, the one line that says why and what to do. Standard library only; see
docs/logistics.md, "What opens a database".
"""

from __future__ import annotations

import os
import sqlite3
import threading
from dataclasses import dataclass, replace
from pathlib import Path

from depal.logistics.errors import damaged, folder_of, read_only

__all__ = ["DEPAL_OBJECTS", "MODES", "FileState", "closed", "inspect", "opened", "refusal"]

MODES = ("create", "existing", "write", "read")
"""How a command opens its database:

- ``create`` (``depal db init``, ``depal run``): a missing or empty file becomes a depal
  database; a depal database of an older schema is brought up to date;
- ``existing`` (``depal run --resume``): a depal database only, brought up to date;
- ``write`` (``depal request``, ``depal db import-manifest``): a depal database only, its
  schema as it is;
- ``read`` (``depal db show``): a depal database only, opened read-only.
"""

SQLITE_MAGIC = b"SQLite format 3\x00"
DEPAL_OBJECTS = frozenset({
    "products", "manifest", "manifest_barcode", "requests", "requests_box", "stored", "run",
    "notices", "lease", "requests_ref",
})
"""The tables and indexes a depal database has (SQLite's own ``sqlite_*`` aside)."""


_LIVE: dict[tuple[int, int], int] = {}
"""Database files (device, inode) a connection of this process has open → how many."""
_LIVE_LOCK = threading.Lock()


def _file_key(path: str | os.PathLike[str]) -> tuple[int, int] | None:
    try:
        st = os.stat(path)
    except OSError:
        return None
    return st.st_dev, st.st_ino


def opened(path: str | os.PathLike[str]) -> tuple[int, int] | None:
    """Note that a connection of this process has ``path`` open; the key for :func:`closed`.

    Closing *any* descriptor of a file drops every POSIX lock the process holds on it
    (SQLite's included), so :func:`inspect` must not read the header of a file this
    process has open: another process would then think itself its last user, checkpoint
    and delete the ``-wal`` and ``-shm`` files, and this process's connections would go
    on with the deleted ones — blind to later commits, their own writes lost."""
    key = _file_key(path)
    if key is not None:
        with _LIVE_LOCK:
            _LIVE[key] = _LIVE.get(key, 0) + 1
    return key


def closed(key: tuple[int, int] | None) -> None:
    if key is None:
        return
    with _LIVE_LOCK:
        left = _LIVE.get(key, 0) - 1
        if left > 0:
            _LIVE[key] = left
        else:
            _LIVE.pop(key, None)


@dataclass(frozen=True, slots=True)
class FileState:
    """``kind``: missing, not_file, empty, not_sqlite, damaged, busy, unreadable, foreign,
    newer or depal."""

    kind: str
    version: int = 0
    detail: str = ""
    writable: bool = True
    """The file may be written (True for a missing one)."""
    folder_writable: bool = True
    """Its folder may be written: SQLite can make the -wal and -shm files there."""
    side_files: bool = False
    """The -wal and -shm files are there and writable (a read-only folder is then no bar)."""


def inspect(path: Path, known_version: int, *, timeout: float = 2.0) -> FileState:
    """What ``path`` holds; reads it without writing (see the module's docstring).
    ``timeout``: how long to wait for a process that holds it locked even to readers."""
    state = _inspect(path, known_version, timeout)
    if state.kind == "missing":
        return replace(state, folder_writable=os.access(path.parent, os.W_OK))
    return replace(state, writable=os.access(path, os.W_OK),
                   folder_writable=os.access(path.parent, os.W_OK),
                   side_files=all(os.access(f"{path}{side}", os.W_OK)
                                  for side in ("-wal", "-shm")))


def _inspect(path: Path, known_version: int, timeout: float) -> FileState:
    try:
        if not path.exists():
            return FileState("missing")
        if not path.is_file():
            return FileState("not_file", detail="a folder" if path.is_dir() else
                             "not a regular file")
        live = _file_key(path) in _LIVE
        if not live:  # (open in this process: SQLite's, its header read then — see opened)
            with path.open("rb") as file:
                head = file.read(100)
    except OSError as exc:
        return FileState("unreadable", detail=exc.strerror or str(exc))
    uri = path.resolve().as_uri() + "?mode=ro"
    if not live:
        if not head:
            return FileState("empty")
        if not head.startswith(SQLITE_MAGIC) or len(head) < 100:
            return FileState("not_sqlite", detail=_what_it_is(head))
        wal = head[18] == 2 and head[19] == 2
        if wal and not Path(f"{path}-wal").exists():
            uri += "&immutable=1"
    try:
        conn = sqlite3.connect(uri, uri=True, timeout=timeout)
        try:
            names = [name for (name,) in conn.execute("SELECT name FROM sqlite_master")]
            version = int(conn.execute("PRAGMA user_version").fetchone()[0])
            ours = all(n in DEPAL_OBJECTS or n.startswith("sqlite_") for n in names)
            damage = _damage(conn) if ours else None  # another application's: refused anyway
        finally:
            conn.close()
    except sqlite3.DatabaseError as exc:
        if "locked" in str(exc) or "busy" in str(exc):
            return FileState("busy", detail=f"{timeout:.3g}")
        if isinstance(exc, sqlite3.OperationalError) and "not a database" not in str(exc):
            return FileState("unreadable", detail=str(exc))
        return FileState("damaged", detail=str(exc))
    objects = [name for name in names if not name.startswith("sqlite_")]
    foreign = sorted(name for name in objects if name not in DEPAL_OBJECTS)
    if foreign or (objects and version == 0):
        shown = ", ".join(repr(n) if not n.isprintable() else n for n in (foreign or objects)[:5])
        more = f" and {len(foreign or objects) - 5} more" if len(foreign or objects) > 5 else ""
        return FileState("foreign", version, f"an SQLite file of another application "
                                             f"(tables {shown}{more})")
    if damage is not None:
        return FileState("damaged", version, damage)
    if version > known_version:
        return FileState("newer", version)
    if not objects:
        return FileState("empty", version)
    return FileState("depal", version)


def _damage(conn: sqlite3.Connection) -> str | None:
    """What SQLite's ``quick_check`` of every page finds wrong (a few ms a megabyte), or None.
    A row breaking a CHECK or NOT NULL is no damaged page: such rows are named one by one
    (docs/logistics.md, "Bad rows")."""
    found = [str(r[0]) for r in conn.execute("PRAGMA quick_check(1000)")]
    pages = [f for f in found if f != "ok" and not f.startswith(_ROW_PROBLEMS)]
    if not pages:
        return None
    more = f" and {len(pages) - 1} more problems" if len(pages) > 1 else ""
    return " ".join(pages[0].replace("*** in database main ***", "").split()) + more


_ROW_PROBLEMS = ("CHECK constraint failed", "NULL value in")
"""How ``quick_check`` begins a line about a row rather than a page."""


def _what_it_is(head: bytes) -> str:
    if head.startswith(SQLITE_MAGIC):
        return "a truncated SQLite file"
    for cut in range(4):  # the first 100 bytes may end inside a character
        try:
            text = head[: len(head) - cut].decode("utf-8")
        except UnicodeDecodeError:
            continue
        if all(c.isprintable() or c in "\t\r\n" for c in text):
            return "not an SQLite file: text"
        break
    return "not an SQLite file: binary data"


def refusal(state: FileState, path: str, mode: str, known_version: int) -> str | None:
    """Why a command that opens in ``mode`` must not use this file, one line; None: it may."""
    init = f"'depal db init --db {path}'"
    if state.kind == "missing":
        if mode != "create":
            return f"no such database (create it with {init})"
        return None if state.folder_writable else (
            f"cannot make the database: its folder {folder_of(path)} is read-only")
    if state.kind == "empty" and mode != "create":
        return f"an empty file, not a depal database yet (make it one with {init})"
    if state.kind in ("empty", "depal"):
        if mode == "read":
            return None
        if not state.writable or not (state.folder_writable or state.side_files):
            return read_only(path)
        return None
    if state.kind == "damaged":
        return damaged(path, state.detail)
    if state.kind == "busy":
        return (f"the database is busy: another process kept it locked for more than "
                f"{state.detail} s")
    if state.kind == "newer":
        return (f"made by a newer depal (schema {state.version}; this one knows "
                f"{known_version})")
    if state.kind == "unreadable":
        return f"cannot open the database: {state.detail}"
    return (f"not a depal database: {state.detail}; depal leaves it as it is (create a "
            f"depal database with 'depal db init --db NEW.sqlite')")
