"""The supermarket's side of the cell: products and their targets, the pallet's manifest,
requests, and the log of what was stored where (SQLite by default; see docs/logistics.md)."""

from depal.logistics.database import LogisticsDB, LogisticsError

__all__ = ["LogisticsDB", "LogisticsError"]
