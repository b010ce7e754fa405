"""The errors of the logistics database: a refusal, a database in use, a lease lost."""

from __future__ import annotations

from typing import Any

from depal.errors import DepalError

__all__ = ["DatabaseInUse", "LeaseLost", "LogisticsError"]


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
