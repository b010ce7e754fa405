"""The tables of a depal database (docs/logistics.md, "Tables") and its schema version."""

from __future__ import annotations

from depal.logistics.lease import LEASE_TABLE

__all__ = ["ADDED_COLUMNS", "AFTER_COLUMNS", "MANIFEST_COLUMNS", "REQUEST_SOURCES", "SCHEMA",
           "SCHEMA_VERSION", "TABLES"]

SCHEMA_VERSION = 5
"""``PRAGMA user_version`` of a depal database; a newer file is refused, not altered.
3: the manifest's label columns; 4: the ``lease`` table (one run per database); 5: a
request's ``source`` and ``ref``."""

REQUEST_SOURCES = ("db", "broker", "cli")
"""How a request reached the cell: written into the database (``depal request``, the API),
received from the site's broker, or given to the run itself (``depal run --request``)."""

SCHEMA = (
    """CREATE TABLE IF NOT EXISTS products (
        barcode_prefix TEXT PRIMARY KEY CHECK (barcode_prefix <> ''),
        name TEXT NOT NULL DEFAULT '',
        location TEXT NOT NULL
    )""",
    """CREATE TABLE IF NOT EXISTS manifest (
        seq INTEGER PRIMARY KEY,
        id TEXT NOT NULL UNIQUE,
        barcode TEXT,
        weight REAL,
        size_x REAL NOT NULL, size_y REAL NOT NULL, size_z REAL NOT NULL,
        center_x REAL NOT NULL, center_y REAL NOT NULL, center_z REAL NOT NULL,
        yaw REAL NOT NULL DEFAULT 0,
        label_face TEXT,
        label_readable INTEGER NOT NULL DEFAULT 1
    )""",
    "CREATE INDEX IF NOT EXISTS manifest_barcode ON manifest (barcode)",
    """CREATE TABLE IF NOT EXISTS requests (
        n INTEGER PRIMARY KEY,
        box TEXT NOT NULL REFERENCES manifest (id),
        asked TEXT NOT NULL,
        priority REAL NOT NULL CHECK (priority BETWEEN 0 AND 1),
        made REAL,
        met REAL,
        source TEXT NOT NULL DEFAULT 'db',
        ref TEXT
    )""",
    "CREATE INDEX IF NOT EXISTS requests_box ON requests (box)",
    """CREATE TABLE IF NOT EXISTS stored (
        n INTEGER PRIMARY KEY,
        box TEXT NOT NULL UNIQUE REFERENCES manifest (id),
        barcode TEXT,
        location TEXT NOT NULL,
        time REAL NOT NULL
    )""",
    """CREATE TABLE IF NOT EXISTS run (
        key TEXT PRIMARY KEY,
        value TEXT
    )""",
    """CREATE TABLE IF NOT EXISTS notices (
        n INTEGER PRIMARY KEY,
        time REAL NOT NULL,
        kind TEXT NOT NULL,
        location TEXT,
        box TEXT,
        detail TEXT NOT NULL DEFAULT ''
    )""",
    LEASE_TABLE,
)
TABLES = ("products", "manifest", "requests", "stored", "run", "notices", "lease")

MANIFEST_COLUMNS = (
    "id, barcode, weight, size_x, size_y, size_z, center_x, center_y, center_z, yaw, "
    "label_face, label_readable"
)
ADDED_COLUMNS = {
    "manifest": {"label_face": "TEXT", "label_readable": "INTEGER NOT NULL DEFAULT 1"},  # 3
    "requests": {"source": "TEXT NOT NULL DEFAULT 'db'", "ref": "TEXT"},  # 5
}
"""Columns a file of an older depal gains when opened to write, table by table."""
AFTER_COLUMNS = (
    # a request's ref (a broker message's id) is recorded once: a message delivered twice
    # (QoS 1 is at least once) adds no second request
    "CREATE UNIQUE INDEX IF NOT EXISTS requests_ref ON requests (ref) WHERE ref IS NOT NULL",
)
"""Statements that need :data:`ADDED_COLUMNS` in place."""
