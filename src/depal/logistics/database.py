"""The supermarket's side of the cell: products, manifest, requests, store log.

:class:`LogisticsDB` is an SQLite database — a file in WAL mode, so that ``depal
request`` in another process can add requests while a run reads and writes, or
``:memory:`` for a run without ``--db``. Every write is one transaction committed at
once, so a killed run loses nothing it had recorded and a resumed one stores no case
twice. Imports only the standard library and depal's models; see docs/logistics.md.
"""

from __future__ import annotations

import json
import math
import os
import sqlite3
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from importlib.resources import files
from pathlib import Path
from types import TracebackType
from typing import Any

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from depal.errors import DataError, DepalError
from depal.selection.cases import Box
from depal.selection.pallet import Pallet

__all__ = ["SCHEMA_VERSION", "Catalogue", "LogisticsDB", "LogisticsError", "Product"]

SCHEMA_VERSION = 3
"""``PRAGMA user_version`` of a depal database; a newer file is refused, not altered."""

_SCHEMA = (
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
        met REAL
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
)

_MANIFEST_COLUMNS = (
    "id, barcode, weight, size_x, size_y, size_z, center_x, center_y, center_z, yaw, "
    "label_face, label_readable"
)
_ADDED_COLUMNS = {  # schema 3: the manifest's labels
    "label_face": "TEXT", "label_readable": "INTEGER NOT NULL DEFAULT 1"}


class LogisticsError(DepalError):
    """An operation the database refuses; the message is one line saying why.

    It reads like the rest of depal's messages, subject first: ``box b3: already
    stored in trolley2/2 at 12.4 s``.
    """


class Product(BaseModel):
    """One line of the catalogue: the cases whose barcode starts with the prefix go there."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    barcode_prefix: str = Field(pattern=r"^[0-9]{1,14}$")
    name: str = ""
    location: str = Field(
        pattern=r"^[A-Za-z0-9_-]+/[1-9][0-9]*$", description="a compartment: unit/number"
    )


class Catalogue(BaseModel):
    """``products.json``: the product lines, each prefix once."""

    model_config = ConfigDict(extra="forbid", populate_by_name=True)

    comment: str | None = Field(default=None, alias="_comment")
    products: list[Product]


def _catalogue_problems(exc: ValidationError) -> list[str]:
    problems = []
    for error in exc.errors():
        loc = list(error["loc"])
        if len(loc) >= 2 and loc[0] == "products" and isinstance(loc[1], int):
            subject, field = f"product #{loc[1] + 1}", ".".join(map(str, loc[2:]))
        else:
            subject, field = "catalogue", ".".join(map(str, loc))
        if error["type"] == "string_pattern_mismatch":
            what = "digits only" if field == "barcode_prefix" else "like 'trolley2/2'"
            problems.append(f"{subject}: {field} {error['input']!r} must be {what}")
        elif error["type"] == "missing":
            problems.append(f"{subject}: missing field '{field}'")
        elif error["type"] == "extra_forbidden":
            problems.append(f"{subject}: unknown field '{field}'")
        else:
            problems.append(f"{subject}: {field} {error['msg'][0].lower()}{error['msg'][1:]}")
    return problems


def _seconds(value: float, what: str) -> float:
    number = float(value)
    if not math.isfinite(number) or number < 0:
        raise LogisticsError(f"{what}: {value!r} must be a time >= 0 s")
    return number


class LogisticsDB:
    """The supermarket's database; one connection, safe to share between threads.

    ``path`` is a file (created with the schema when missing, unless ``create`` is
    false) or ``":memory:"``. ``timeout`` bounds how long a write waits for another
    process's transaction before it gives up with a :class:`LogisticsError`.

    >>> with LogisticsDB() as db:
    ...     db.load_catalogue()
    ...     db.target_for("8001234567804")
    27
    'trolley1/2'
    """

    def __init__(
        self, path: str | os.PathLike[str] = ":memory:", *, create: bool = True,
        timeout: float = 10.0,
    ) -> None:
        self.path = os.fspath(path)
        self.in_memory = self.path in ("", ":memory:")
        self._lock = threading.RLock()
        if self.in_memory:
            target, uri = ":memory:", False
        elif create:
            target, uri = self.path, False
        else:
            if not Path(self.path).is_file():
                raise LogisticsError(
                    f"no such database (create it with 'depal db init --db {self.path}')"
                )
            target, uri = Path(self.path).resolve().as_uri() + "?mode=rw", True
        try:
            self._conn = sqlite3.connect(
                target, timeout=timeout, isolation_level=None, check_same_thread=False, uri=uri
            )
        except sqlite3.Error as exc:
            raise LogisticsError(f"cannot open the database: {exc}") from None
        try:
            self._conn.execute(f"PRAGMA busy_timeout = {int(timeout * 1000)}")
            if not self.in_memory:
                mode = self._conn.execute("PRAGMA journal_mode = WAL").fetchone()[0]
                if str(mode).lower() != "wal":
                    raise LogisticsError(f"cannot switch the database to WAL mode ({mode})")
            self._conn.execute("PRAGMA synchronous = FULL")
            self._conn.execute("PRAGMA foreign_keys = ON")
            self._create_schema()
        except sqlite3.OperationalError as exc:
            self._conn.close()
            raise LogisticsError(f"cannot open the database: {exc}") from None
        except sqlite3.DatabaseError as exc:
            self._conn.close()
            raise LogisticsError(f"not a depal database ({exc})") from None
        except BaseException:
            self._conn.close()
            raise

    def _create_schema(self) -> None:
        """Create the tables unless they are there; opening a ready file takes no write lock
        (a second process may open the database while a run holds a write transaction)."""
        if self._schema_version() == SCHEMA_VERSION:
            return
        with self._write() as cur:
            if self._schema_version() < SCHEMA_VERSION:
                for statement in _SCHEMA:
                    cur.execute(statement)
                have = {r[1] for r in cur.execute("PRAGMA table_info(manifest)")}
                for column, kind in _ADDED_COLUMNS.items():  # a file of an older depal
                    if column not in have:
                        cur.execute(f"ALTER TABLE manifest ADD COLUMN {column} {kind}")
                cur.execute(f"PRAGMA user_version = {SCHEMA_VERSION}")

    def _schema_version(self) -> int:
        version = int(self._conn.execute("PRAGMA user_version").fetchone()[0])
        if version > SCHEMA_VERSION:
            raise LogisticsError(
                f"made by a newer depal (schema {version}; this one knows {SCHEMA_VERSION})"
            )
        return version

    # -- lifecycle ---------------------------------------------------------------------------

    def close(self) -> None:
        with self._lock:
            self._conn.close()

    def __enter__(self) -> LogisticsDB:
        return self

    def __exit__(
        self, kind: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()

    def __repr__(self) -> str:
        return f"LogisticsDB({self.path!r})"

    # -- transactions ------------------------------------------------------------------------

    @contextmanager
    def _write(self) -> Iterator[sqlite3.Cursor]:
        """One write transaction, taken at once (BEGIN IMMEDIATE) and committed at the end."""
        with self._lock, self._translated():
            cur = self._conn.cursor()
            cur.execute("BEGIN IMMEDIATE")
            try:
                yield cur
            except BaseException:
                if self._conn.in_transaction:
                    self._conn.execute("ROLLBACK")
                raise
            cur.execute("COMMIT")

    @contextmanager
    def _read(self) -> Iterator[sqlite3.Cursor]:
        """A read transaction: every query in it sees the same committed snapshot."""
        with self._lock, self._translated():
            cur = self._conn.cursor()
            cur.execute("BEGIN")
            try:
                yield cur
            finally:
                if self._conn.in_transaction:
                    self._conn.execute("COMMIT")

    @contextmanager
    def _translated(self) -> Iterator[None]:
        try:
            yield
        except sqlite3.OperationalError as exc:
            if "locked" in str(exc) or "busy" in str(exc):
                raise LogisticsError(
                    "the database is busy: another process kept it locked too long"
                ) from exc
            raise LogisticsError(f"database error: {exc}") from exc
        except sqlite3.Error as exc:
            raise LogisticsError(f"database error: {exc}") from exc

    # -- products ----------------------------------------------------------------------------

    def load_catalogue(self, path: str | os.PathLike[str] | None = None) -> int:
        """Add or replace the product lines of ``path`` (default: depal's catalogue).

        Lines already in the database with other prefixes stay. Returns how many lines
        were loaded; a bad file raises :class:`DataError` with one line per problem.
        """
        if path is None:
            text = files("depal").joinpath("data/products.json").read_text(encoding="utf-8")
        else:
            try:
                text = Path(path).read_text(encoding="utf-8")
            except OSError as exc:
                raise DataError(f"cannot read: {exc.strerror or exc}") from None
        try:
            catalogue = Catalogue.model_validate_json(text)
        except ValidationError as exc:
            if any(e["type"] == "json_invalid" for e in exc.errors()):
                raise DataError("not valid JSON") from None
            raise DataError(_catalogue_problems(exc)) from None
        seen: dict[str, int] = {}
        problems = []
        for k, product in enumerate(catalogue.products, 1):
            if product.barcode_prefix in seen:
                problems.append(
                    f"product #{k}: barcode_prefix {product.barcode_prefix} is already "
                    f"product #{seen[product.barcode_prefix]}"
                )
            seen.setdefault(product.barcode_prefix, k)
        if problems:
            raise DataError(problems)
        with self._write() as cur:
            cur.executemany(
                "INSERT INTO products (barcode_prefix, name, location) VALUES (?, ?, ?) "
                "ON CONFLICT (barcode_prefix) DO UPDATE "
                "SET name = excluded.name, location = excluded.location",
                [(p.barcode_prefix, p.name, p.location) for p in catalogue.products],
            )
        return len(catalogue.products)

    def product_for(self, barcode: str) -> Product | None:
        """The product line of ``barcode``: the longest prefix that starts it, or None."""
        if not barcode:
            return None
        prefixes = [barcode[:k] for k in range(1, len(barcode) + 1)]
        marks = ", ".join("?" * len(prefixes))
        with self._read() as cur:
            row = cur.execute(
                f"SELECT barcode_prefix, name, location FROM products "
                f"WHERE barcode_prefix IN ({marks}) ORDER BY length(barcode_prefix) DESC LIMIT 1",
                prefixes,
            ).fetchone()
        return None if row is None else Product(barcode_prefix=row[0], name=row[1], location=row[2])

    def target_for(self, barcode: str) -> str | None:
        """Where the cases of ``barcode`` are stored (``trolley2/2``), or None when unknown."""
        product = self.product_for(barcode)
        return product.location if product is not None else None

    def product_count(self) -> int:
        with self._read() as cur:
            return int(cur.execute("SELECT COUNT(*) FROM products").fetchone()[0])

    # -- the manifest ------------------------------------------------------------------------

    def import_manifest(self, pallet: Pallet, *, replace: bool = False) -> list[str]:
        """Record the pallet's cases B_pall, in order; returns warnings (cases with no target).

        Importing the pallet already recorded changes nothing. A different pallet takes
        the place of the recorded one only when nothing was requested or stored yet, or
        with ``replace=True``, which also clears the requests, the store log and the run.
        """
        if not pallet.boxes:
            raise LogisticsError("the pallet has no cases")
        with self._write() as cur:
            recorded = self._boxes(cur)
            if recorded and recorded != list(pallet.boxes):
                busy = cur.execute(
                    "SELECT (SELECT COUNT(*) FROM stored), (SELECT COUNT(*) FROM requests)"
                ).fetchone()
                if any(busy) and not replace:
                    raise LogisticsError(
                        f"another pallet is recorded ({len(recorded)} cases, {busy[0]} stored, "
                        f"{busy[1]} requests); use a new database, or replace it (--replace)"
                    )
                for table in ("stored", "requests", "run", "manifest"):
                    cur.execute(f"DELETE FROM {table}")
                recorded = []
            if not recorded:
                cur.executemany(
                    f"INSERT INTO manifest (seq, {_MANIFEST_COLUMNS}) "
                    "VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
                    [(k, b.id, b.barcode, b.weight, *b.size, *b.center, b.yaw, b.label_face,
                      int(b.label_readable)) for k, b in enumerate(pallet.boxes)],
                )
        warnings = []
        for b in pallet.boxes:
            if not b.barcode:
                warnings.append(f"box {b.id}: no barcode, so no target location")
            elif self.target_for(b.barcode) is None:
                warnings.append(f"box {b.id}: barcode {b.barcode} has no product (no target)")
        return warnings

    @staticmethod
    def _boxes(cur: sqlite3.Cursor) -> list[Box]:
        rows = cur.execute(f"SELECT {_MANIFEST_COLUMNS} FROM manifest ORDER BY seq").fetchall()
        return [
            Box(id=r[0], barcode=r[1], weight=r[2], size=r[3:6], center=r[6:9], yaw=r[9],
                label_face=r[10], label_readable=bool(r[11]))
            for r in rows
        ]

    def manifest(self) -> Pallet:
        """The recorded pallet, as imported; :class:`LogisticsError` when none is."""
        with self._read() as cur:
            boxes = self._boxes(cur)
        if not boxes:
            raise LogisticsError(_NO_PALLET)
        return Pallet(boxes=boxes)

    def has_manifest(self) -> bool:
        with self._read() as cur:
            return cur.execute("SELECT 1 FROM manifest LIMIT 1").fetchone() is not None

    def pending(self) -> list[str]:
        """The manifest's cases not stored yet, in manifest order."""
        with self._read() as cur:
            rows = cur.execute(
                "SELECT id FROM manifest WHERE id NOT IN (SELECT box FROM stored) ORDER BY seq"
            ).fetchall()
        return [r[0] for r in rows]

    # -- requests ----------------------------------------------------------------------------

    def request(self, box_or_barcode: str, priority: float, made: float | None = None) -> str:
        """Request a case by id, or by barcode (the first such case not stored, preferring
        one not requested yet); returns the case's id.

        ``made`` is the run's simulated time, or None outside a run (the run stamps it with
        :meth:`stamp_requests`). Refused for a priority outside [0, 1], a case not on the
        pallet, or one already stored.
        """
        value = float(priority)
        if not 0.0 <= value <= 1.0:  # also refuses NaN
            raise LogisticsError(
                f"request {box_or_barcode}: priority {priority!r} must be in [0, 1]"
            )
        when = None if made is None else _seconds(made, f"request {box_or_barcode}: made")
        with self._write() as cur:
            box = self._resolve(cur, box_or_barcode)
            cur.execute(
                "INSERT INTO requests (box, asked, priority, made) VALUES (?, ?, ?, ?)",
                (box, box_or_barcode, value, when),
            )
        return box

    @staticmethod
    def _resolve(cur: sqlite3.Cursor, text: str) -> str:
        if cur.execute("SELECT 1 FROM manifest LIMIT 1").fetchone() is None:
            raise LogisticsError(_NO_PALLET)
        row = cur.execute(
            "SELECT m.id, s.location, s.time FROM manifest m "
            "LEFT JOIN stored s ON s.box = m.id WHERE m.id = ?",
            (text,),
        ).fetchone()
        if row is not None:
            if row[1] is not None:
                raise LogisticsError(f"box {row[0]}: already stored in {row[1]} at {row[2]:g} s")
            return str(row[0])
        cases = cur.execute(
            "SELECT m.id, s.location, s.time, "
            "(SELECT COUNT(*) FROM requests r WHERE r.box = m.id AND r.met IS NULL) "
            "FROM manifest m LEFT JOIN stored s ON s.box = m.id "
            "WHERE m.barcode = ? ORDER BY m.seq",
            (text,),
        ).fetchall()
        if not cases:
            raise LogisticsError(f"box {text}: not on the pallet (no case has this id or barcode)")
        free = [c for c in cases if c[1] is None]
        if not free:
            if len(cases) == 1:
                box, location, time = cases[0][:3]
                raise LogisticsError(
                    f"barcode {text}: its case {box} is already stored in {location} at {time:g} s"
                )
            ids = ", ".join(c[0] for c in cases)
            raise LogisticsError(f"barcode {text}: all its {len(cases)} cases ({ids}) are stored")
        unrequested = [c for c in free if c[3] == 0]
        return str((unrequested or free)[0][0])

    def open_requests(self) -> dict[str, float]:
        """Requested cases not met and not stored → their priority (the highest of several)."""
        with self._read() as cur:
            rows = cur.execute(
                "SELECT box, MAX(priority) FROM requests "
                "WHERE met IS NULL AND box NOT IN (SELECT box FROM stored) "
                "GROUP BY box ORDER BY MIN(n)"
            ).fetchall()
        return {r[0]: float(r[1]) for r in rows}

    def stamp_requests(self, now: float) -> None:
        """Give ``made = now`` (the run's simulated time) to requests made outside the run."""
        when = _seconds(now, "stamp_requests")
        with self._write() as cur:
            cur.execute("UPDATE requests SET made = ? WHERE made IS NULL", (when,))

    def meet_request(self, box: str, time: float) -> None:
        """Mark the open requests for ``box`` met at ``time``; none open: nothing to do."""
        when = _seconds(time, f"box {box}: met")
        with self._write() as cur:
            self._meet(cur, box, when)

    @staticmethod
    def _meet(cur: sqlite3.Cursor, box: str, when: float) -> None:
        cur.execute(
            "UPDATE requests SET met = ?, made = COALESCE(made, ?) WHERE box = ? AND met IS NULL",
            (when, when, box),
        )

    # -- the store log -----------------------------------------------------------------------

    def record_stored(self, box: str, barcode: str | None, location: str, time: float) -> None:
        """Log that ``box`` was stored in ``location`` at ``time``, and meet its open requests.

        Once per case: recording a case already logged changes nothing (a resumed run
        may repeat the last record). Refused for a case not on the pallet.
        """
        when = _seconds(time, f"box {box}: time")
        with self._write() as cur:
            if cur.execute("SELECT 1 FROM manifest WHERE id = ?", (box,)).fetchone() is None:
                raise LogisticsError(f"box {box}: not on the pallet")
            cur.execute(
                "INSERT INTO stored (box, barcode, location, time) VALUES (?, ?, ?, ?) "
                "ON CONFLICT (box) DO NOTHING",
                (box, barcode, location, when),
            )
            if cur.rowcount:
                self._meet(cur, box, when)

    def notice(
        self, kind: str, time: float, *, location: str | None = None, box: str | None = None,
        detail: str = "",
    ) -> None:
        """Tell the logistics side something the cell cannot settle alone.

        ``kind`` is ``location_full`` (a compartment has no room left: exchange the
        trolley), ``exchanged`` (an empty trolley stands in its place again),
        ``unknown_product`` (a barcode no product has: the case went to the exception
        location), ``exception`` (a case unread, or too large for its location, went
        there) or ``operator`` (a case the arm cannot reach, e.g. dropped on the floor).
        """
        when = _seconds(time, f"notice {kind}: time")
        with self._write() as cur:
            cur.execute(
                "INSERT INTO notices (time, kind, location, box, detail) VALUES (?, ?, ?, ?, ?)",
                (when, kind, location, box, detail),
            )

    def notices(self) -> list[dict[str, Any]]:
        """Every :meth:`notice`, oldest first."""
        with self._read() as cur:
            rows = cur.execute(
                "SELECT time, kind, location, box, detail FROM notices ORDER BY n").fetchall()
        return [{"time": t, "kind": k, "location": loc, "box": b, "detail": d}
                for t, k, loc, b, d in rows]

    def locations(self) -> set[str]:
        """Every location the catalogue names."""
        with self._read() as cur:
            return {r[0] for r in cur.execute("SELECT DISTINCT location FROM products")}

    def stored_ids(self) -> set[str]:
        with self._read() as cur:
            return {r[0] for r in cur.execute("SELECT box FROM stored")}

    # -- the run -----------------------------------------------------------------------------

    def set_run(self, **kv: str | float | int | None) -> None:
        """Record facts about the run (``seed``, ``speed``, ``pallet``, ``status`` …)."""
        for key, value in kv.items():
            if value is not None and not isinstance(value, str | int | float):
                raise TypeError(f"set_run: {key} must be a str, number or None, not {value!r}")
        with self._write() as cur:
            cur.executemany(
                "INSERT INTO run (key, value) VALUES (?, ?) "
                "ON CONFLICT (key) DO UPDATE SET value = excluded.value",
                [(key, json.dumps(value)) for key, value in kv.items()],
            )

    def run_info(self) -> dict[str, Any]:
        """What :meth:`set_run` recorded, in the order first recorded ({} for no run)."""
        with self._read() as cur:
            rows = cur.execute("SELECT key, value FROM run ORDER BY rowid").fetchall()
        return {key: json.loads(value) for key, value in rows}

    # -- the db show view --------------------------------------------------------------------

    def show(self) -> dict[str, Any]:
        """``depal db show --json`` (docs/logistics.md): stored (first stored first), requests,
        pending."""
        with self._read() as cur:
            stored = cur.execute(
                "SELECT box, barcode, location, time FROM stored ORDER BY n"
            ).fetchall()
            requests = cur.execute(
                "SELECT box, priority, made, met FROM requests ORDER BY n"
            ).fetchall()
            pending = cur.execute(
                "SELECT id FROM manifest WHERE id NOT IN (SELECT box FROM stored) ORDER BY seq"
            ).fetchall()
        return {
            "stored": [
                {"id": b, "barcode": code, "location": loc, "time": t}
                for b, code, loc, t in stored
            ],
            "requests": [
                {"box": b, "priority": p, "made": made, "met": met}
                for b, p, made, met in requests
            ],
            "pending": [r[0] for r in pending],
        }


_NO_PALLET = "no pallet recorded (import one with 'depal db import-manifest')"
