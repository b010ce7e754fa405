"""The errors of the logistics database: a refusal, a database in use, a lease lost, and
what SQLite's own errors mean for the file (busy, damaged, read-only), one line each."""

from __future__ import annotations

import os
import sqlite3
from pathlib import Path
from typing import Any

from depal.errors import DepalError

__all__ = ["DatabaseInUse", "LeaseLost", "LogisticsError", "damaged", "folder_of", "read_only",
           "sqlite_problem"]


class LogisticsError(DepalError):
    """An operation the database refuses; the message is one line saying why.

    It reads like the rest of depal's messages, subject first: ``box b3: already
    stored in trolley2/2 at 12.4 s``.
    """


class DatabaseInUse(LogisticsError):
    """Another run holds the database's lease and lives: ``FILE is in use by depal run (pid
    1234 on host h, since 12:03:04, last heartbeat 1 s ago); wait for it to end, or stop it``.
    """

    def __init__(self, path: str, lease: Any) -> None:  # a depal.logistics.lease.Lease
        self.path = path
        self.lease = lease
        super().__init__(f"{path} is in use by {lease.describe()}; wait for it to end, "
                         "or stop it")


class LeaseLost(LogisticsError):
    """This run's lease was taken over (it looked dead for too long): it must write no more."""


def damaged(path: str, detail: str) -> str:
    """The refusal for a damaged file: depal writes nothing more into it, and says what to do."""
    return (f"the database is damaged ({detail}); depal leaves it as it is: restore it from a "
            f"backup, or recover what SQLite can still read with 'sqlite3 {path} .recover'")


def folder_of(path: str) -> Path:
    """The folder a database file is in, as a person would look for it."""
    return Path(path).resolve().parent


def read_only(path: str, detail: str | None = None) -> str:
    """Why ``path`` cannot be written: the file, or its folder (SQLite's -wal and -shm files
    are made there); ``detail``: what SQLite said, if it was asked."""
    file = Path(path)
    said = f" ({detail})" if detail else ""
    if file.exists() and not os.access(file, os.W_OK):
        return (f"the file is read-only: depal cannot record anything in it{said}; make it "
                f"writable, or read it with 'depal db show --db {path}'")
    if not os.access(file.parent, os.W_OK):
        return (f"its folder {folder_of(path)} is read-only: SQLite keeps {file.name}-wal and "
                f"{file.name}-shm beside the database and cannot make them there{said}")
    return f"read-only: {detail or 'cannot write'}"


def sqlite_problem(exc: sqlite3.Error, path: str, waited: float) -> str:
    """What SQLite's error means for a depal database, one line, subject first; ``waited``:
    how long a write waited for another process's lock (for a busy database)."""
    detail = str(exc)
    code = getattr(exc, "sqlite_errorcode", None)
    primary = code & 0xFF if isinstance(code, int) else None
    if primary in (_BUSY, _LOCKED) or "locked" in detail or "busy" in detail:
        return (f"the database is busy: another process kept it locked for more than "
                f"{waited:.3g} s")
    if primary in (_CORRUPT, _NOTADB):
        return damaged(path, detail)
    if primary == _READONLY:
        return read_only(path, detail)
    if primary == _FULL:
        return f"the disk is full: nothing more can be recorded ({detail})"
    if primary == _IOERR:
        return f"cannot read or write the file ({detail})"
    if primary == _CANTOPEN:
        return f"cannot open the database: {detail}"
    return f"database error: {detail}"


_BUSY, _LOCKED, _READONLY, _IOERR, _CORRUPT, _FULL, _CANTOPEN, _NOTADB = 5, 6, 8, 10, 11, 13, 14, 26
"""SQLite's primary result codes (``sqlite3.Error.sqlite_errorcode & 0xFF``)."""
