"""One run per database: the ``lease`` row a run holds while it lives, and its heartbeat.

A ``depal run --db FILE`` takes the lease (one row: process id, host, start time,
heartbeat, a random token) in a ``BEGIN IMMEDIATE`` transaction before it writes
anything, keeps it fresh from a :class:`Heartbeat` thread, and deletes it when it ends.
A lease whose process is gone from this host, or whose heartbeat is older than
:data:`STALE_S`, is stale: the next run takes it over. Every write of the run checks in
its own transaction that the lease is still its own, so a run that lost it (stopped for
longer than :data:`STALE_S`, then taken over) fails loudly instead of writing beside
another run. :class:`LeaseHolding` gives the database its lease methods. See
docs/logistics.md, "One run per database".
"""

from __future__ import annotations

import os
import secrets
import socket
import sqlite3
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from depal.logistics.errors import DatabaseInUse, LeaseLost, LogisticsError

__all__ = ["HEARTBEAT_S", "STALE_S", "Heartbeat", "Lease", "LeaseHolding", "pid_alive",
           "read_lease"]

HEARTBEAT_S = 2.0
"""Wall seconds between two heartbeats of a live run."""
STALE_S = 30.0
"""A lease whose last heartbeat is older than this (wall seconds) is stale."""

LEASE_TABLE = """CREATE TABLE IF NOT EXISTS lease (
        id INTEGER PRIMARY KEY CHECK (id = 1),
        token TEXT NOT NULL,
        pid INTEGER NOT NULL,
        host TEXT NOT NULL,
        command TEXT NOT NULL,
        started REAL NOT NULL,
        heartbeat REAL NOT NULL
    )"""


def this_host() -> str:
    return socket.gethostname()


def pid_alive(pid: int) -> bool:
    """Whether process ``pid`` runs on this host (a zombie, ended but not reaped, does not)."""
    if pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:  # another user's process: it exists
        return True
    if sys.platform.startswith("linux"):
        try:
            with open(f"/proc/{pid}/stat", "rb") as stat:
                state = stat.read().rpartition(b")")[2].split()[0]
        except (OSError, IndexError):
            return True
        return state not in (b"Z", b"X")
    return True


@dataclass(frozen=True, slots=True)
class Lease:
    """The lease row: who holds the database (``bad`` says why a damaged row is unusable)."""

    token: str
    pid: int
    host: str
    command: str
    started: float
    heartbeat: float
    bad: str | None = None

    def stale(self, now: float | None = None, stale_after: float | None = None) -> str | None:
        """Why the lease no longer holds (its process is gone from this host, no heartbeat
        for ``stale_after`` s, default :data:`STALE_S`), or None while its run lives."""
        now = time.time() if now is None else now
        stale_after = STALE_S if stale_after is None else stale_after
        if self.bad is not None:
            return f"its row is damaged ({self.bad})"
        age = now - self.heartbeat
        if age > stale_after:
            return f"no heartbeat for {age:.0f} s"
        if self.host == this_host() and not pid_alive(self.pid):
            return f"process {self.pid} is gone"
        return None

    def describe(self, now: float | None = None) -> str:
        """``depal run (pid 1234 on host h, since 12:03:04, last heartbeat 1 s ago)``."""
        now = time.time() if now is None else now
        started = time.localtime(self.started)
        since = time.strftime(
            "%H:%M:%S" if started[:3] == time.localtime(now)[:3] else "%Y-%m-%d %H:%M:%S",
            started)
        age = max(0.0, now - self.heartbeat)
        return (f"{self.command} (pid {self.pid} on host {self.host}, since {since}, "
                f"last heartbeat {age:.0f} s ago)")


def read_lease(cur: sqlite3.Cursor) -> Lease | None:
    """The lease row, or None when no run holds the database (or the file has no lease
    table: a database of an older depal)."""
    try:
        row = cur.execute(
            "SELECT token, pid, host, command, started, heartbeat FROM lease WHERE id = 1"
        ).fetchone()
    except sqlite3.OperationalError as exc:
        if "no such table" in str(exc):
            return None
        raise
    if row is None:
        return None
    token, pid, host, command, started, heartbeat = row
    values = {"token": token, "pid": pid, "host": host, "command": command,
              "started": started, "heartbeat": heartbeat}
    kinds = {"token": str, "pid": int, "host": str, "command": str, "started": (int, float),
             "heartbeat": (int, float)}
    bad = [f"{name} {value!r}" for name, value in values.items()
           if isinstance(value, bool) or not isinstance(value, kinds[name])]
    if bad:
        return Lease(str(token), pid if isinstance(pid, int) else -1, str(host), "a run",
                     0.0, 0.0, bad=", ".join(bad))
    return Lease(token, pid, _printable(host), _printable(command), float(started),
                 float(heartbeat))


def _printable(text: str) -> str:
    return text if text.isprintable() else repr(text)


class Heartbeat(threading.Thread):
    """Refreshes the lease every ``interval`` wall seconds, on a connection of its own.

    A thread, not the run loop: one step of the loop (a motion plan, a long simulated
    motion) may take longer than a heartbeat, and the lease must say whether the process
    lives, not whether the loop is between two steps. ``on_lost(why)`` is called once
    when the row is no longer this run's (another run took the lease over).
    """

    def __init__(self, path: str, token: str, on_lost: Callable[[str], None],
                 interval: float | None = None) -> None:
        super().__init__(name="depal-lease-heartbeat", daemon=True)
        self.path = path
        self.token = token
        self.on_lost = on_lost
        self.interval = HEARTBEAT_S if interval is None else interval
        self._stopping = threading.Event()

    def run(self) -> None:
        try:
            conn = sqlite3.connect(self.path, timeout=min(self.interval, 1.0),
                                   isolation_level=None, check_same_thread=False)
        except sqlite3.Error:
            return  # the run's own writes still check the lease
        try:
            while not self._stopping.wait(self.interval):
                try:
                    cur = conn.execute(
                        "UPDATE lease SET heartbeat = ? WHERE id = 1 AND token = ?",
                        (time.time(), self.token))
                except sqlite3.Error:
                    continue  # busy for a moment: the next beat tries again
                if cur.rowcount == 0:
                    try:
                        lease = read_lease(conn.cursor())
                    except sqlite3.Error:
                        lease = None
                    self.on_lost("taken over by " + lease.describe() if lease is not None
                                 else "its lease row was deleted")
                    return
        finally:
            conn.close()

    def stop(self) -> None:
        self._stopping.set()
        if self.is_alive() and threading.current_thread() is not self:
            self.join(5.0)


class LeaseHolding:
    """:class:`~depal.logistics.database.LogisticsDB`'s lease methods (it provides ``path``,
    ``in_memory``, ``_tables``, ``_read()`` and ``_write()``)."""

    path: str
    in_memory: bool
    _tables: set[str]
    _lease_token: str | None
    _heartbeat: Heartbeat | None
    lease_lost: str | None
    _read: Any
    _write: Any

    def lease(self) -> Lease | None:
        """The lease row: who runs on this database (it may be stale), or None."""
        if "lease" not in self._tables:
            return None
        with self._read() as cur:
            return read_lease(cur)

    def acquire_lease(self, command: str = "depal run") -> Lease | None:
        """Hold the database for this run: take the lease row, start the heartbeat.

        Raises :class:`DatabaseInUse` when a live run holds it, before anything is
        written; returns the stale lease it took over (its run ended without releasing
        it: killed, or stopped for longer than :data:`~depal.logistics.lease.STALE_S`),
        or None. A database in memory needs no lease (no other process can open it).
        """
        if self.in_memory or self._lease_token is not None:
            return None
        with self._read() as cur:  # a look first: a live run's write lock must not stall us
            current = read_lease(cur)
        if current is not None and current.stale() is None:
            raise DatabaseInUse(self.path, current)
        token = secrets.token_hex(16)
        with self._write() as cur:
            current = read_lease(cur)
            if current is not None and current.stale() is None:
                raise DatabaseInUse(self.path, current)
            now = time.time()
            cur.execute(
                "INSERT OR REPLACE INTO lease (id, token, pid, host, command, started, heartbeat)"
                " VALUES (1, ?, ?, ?, ?, ?, ?)",
                (token, os.getpid(), this_host(), command, now, now),
            )
        self._lease_token = token
        self.lease_lost = None
        self._heartbeat = Heartbeat(self.path, token, self._lost)
        self._heartbeat.start()
        return current

    def _lost(self, why: str) -> None:
        self.lease_lost = self.lease_lost or why

    def release_lease(self) -> None:
        """Stop the heartbeat and delete this run's lease row (a no-op without a lease)."""
        heartbeat, self._heartbeat = self._heartbeat, None
        if heartbeat is not None:
            heartbeat.stop()
        token, self._lease_token = self._lease_token, None
        if token is None:
            return
        try:
            with self._write() as cur:
                cur.execute("DELETE FROM lease WHERE id = 1 AND token = ?", (token,))
        except LogisticsError:  # busy past the timeout: stale once we are gone
            pass

    def _holds_lease(self, cur: sqlite3.Cursor) -> None:
        """In a write transaction: this run's lease is still its own, or :class:`LeaseLost`."""
        lease = read_lease(cur)
        if lease is None or lease.token != self._lease_token:
            why = ("taken over by " + lease.describe()) if lease is not None else (
                "its lease row was deleted")
            self._lost(why)
            raise LeaseLost(f"{self.path}: this run no longer holds the database ({why})")

    def _no_live_run(self, cur: sqlite3.Cursor) -> None:
        """In a write transaction: no other live run holds the database (or DatabaseInUse)."""
        if self._lease_token is not None or "lease" not in self._tables:
            return
        lease = read_lease(cur)
        if lease is not None and lease.stale() is None:
            raise DatabaseInUse(self.path, lease)
