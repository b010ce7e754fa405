"""What a database file is, found out before depal opens it for work.

:func:`inspect` reads the file's first bytes and, when it is an SQLite file, its list of
tables, without changing a byte and without leaving SQLite's ``-wal``/``-shm`` side files
(a WAL-mode file with no ``-wal`` beside it is read as immutable). :func:`refusal` says,
for the way a command opens its database (:data:`MODES`), whether that file may be used
and, if not, the one line that says why and what to do. Standard library only; see
docs/logistics.md, "What opens a database".
"""

from __future__ import annotations

import sqlite3
from dataclasses import dataclass
from pathlib import Path

__all__ = ["DEPAL_OBJECTS", "MODES", "FileState", "inspect", "refusal"]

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
    "notices", "lease",
})
"""The tables and indexes a depal database has (SQLite's own ``sqlite_*`` aside)."""


@dataclass(frozen=True, slots=True)
class FileState:
    """``kind``: missing, not_file, empty, not_sqlite, foreign, newer or depal."""

    kind: str
    version: int = 0
    detail: str = ""


def inspect(path: Path, known_version: int) -> FileState:
    """What ``path`` holds; reads it without writing (see the module's docstring)."""
    try:
        if not path.exists():
            return FileState("missing")
        if not path.is_file():
            return FileState("not_file", detail="a folder" if path.is_dir() else
                             "not a regular file")
        with path.open("rb") as file:
            head = file.read(100)
    except OSError as exc:
        return FileState("unreadable", detail=exc.strerror or str(exc))
    if not head:
        return FileState("empty")
    if not head.startswith(SQLITE_MAGIC) or len(head) < 100:
        return FileState("not_sqlite", detail=_what_it_is(head))
    wal = head[18] == 2 and head[19] == 2
    side = Path(f"{path}-wal")
    uri = path.resolve().as_uri() + "?mode=ro" + ("&immutable=1" if wal and not side.exists()
                                                   else "")
    try:
        conn = sqlite3.connect(uri, uri=True, timeout=2.0)
        try:
            names = [name for (name,) in conn.execute("SELECT name FROM sqlite_master")]
            version = int(conn.execute("PRAGMA user_version").fetchone()[0])
        finally:
            conn.close()
    except sqlite3.DatabaseError as exc:
        if isinstance(exc, sqlite3.OperationalError) and "not a database" not in str(exc):
            return FileState("unreadable", detail=str(exc))
        return FileState("not_sqlite", detail=f"a damaged SQLite file: {exc}")
    objects = [name for name in names if not name.startswith("sqlite_")]
    foreign = sorted(name for name in objects if name not in DEPAL_OBJECTS)
    if foreign or (objects and version == 0):
        shown = ", ".join(repr(n) if not n.isprintable() else n for n in (foreign or objects)[:5])
        more = f" and {len(foreign or objects) - 5} more" if len(foreign or objects) > 5 else ""
        return FileState("foreign", version, f"an SQLite file of another application "
                                             f"(tables {shown}{more})")
    if version > known_version:
        return FileState("newer", version)
    if not objects:
        return FileState("empty", version)
    return FileState("depal", version)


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
        return None if mode == "create" else f"no such database (create it with {init})"
    if state.kind == "empty":
        return None if mode == "create" else (
            f"an empty file, not a depal database yet (make it one with {init})")
    if state.kind == "depal":
        return None
    if state.kind == "newer":
        return (f"made by a newer depal (schema {state.version}; this one knows "
                f"{known_version})")
    if state.kind == "unreadable":
        return f"cannot open the database: {state.detail}"
    return (f"not a depal database: {state.detail}; depal leaves it as it is (create a "
            f"depal database with 'depal db init --db NEW.sqlite')")
