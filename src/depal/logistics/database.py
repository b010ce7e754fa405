"""The supermarket's side of the cell: products, manifest, requests, store log.

:class:`LogisticsDB` is an SQLite database — a file in WAL mode, so that ``depal
request`` in another process can add requests while a run reads and writes, or
``:memory:`` for a run without ``--db``. Every write is one transaction committed at
once, so a killed run loses nothing it had recorded and a resumed one stores no case
twice. A run holds the file alone through its lease (:mod:`depal.logistics.lease`); a file
that is not a depal database is refused before anything is written
(:mod:`depal.logistics.opening`); damaged rows are named, not crashed on
(:mod:`depal.logistics.reading`). Imports only the standard library and depal's models; see
docs/logistics.md.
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

from depal.errors import DataError
from depal.errors import read_json as _read_json
from depal.logistics.errors import DatabaseInUse, LeaseLost, LogisticsError
from depal.logistics.lease import Heartbeat, Lease, LeaseHolding
from depal.logistics.opening import MODES, inspect, refusal
from depal.logistics.reading import RowReading, product_row, run_row, seconds_text
from depal.logistics.rows import RowProblem, quoted, shown
from depal.logistics.schema import (
    ADDED_COLUMNS,
    MANIFEST_COLUMNS,
    SCHEMA,
    SCHEMA_VERSION,
    TABLES,
)
from depal.selection.limits import MAX_TEXT, safe_text
from depal.selection.pallet import Pallet
from htnexec.jsonfile import JsonInputError, parse_json

__all__ = [
    "SCHEMA_VERSION", "Catalogue", "DatabaseInUse", "Lease", "LeaseLost", "LogisticsDB",
    "LogisticsError", "Product", "RowProblem", "read_catalogue",
]


class Product(BaseModel):
    """One line of the catalogue: the cases whose barcode starts with the prefix go there."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    barcode_prefix: str = Field(pattern=r"^[0-9]{1,14}$")
    name: str = Field(default="", max_length=MAX_TEXT, pattern=r"^[^\x00-\x1f\x7f-\x9f]*$")
    location: str = Field(
        max_length=MAX_TEXT, pattern=r"^[A-Za-z0-9_-]+/[1-9][0-9]*$",
        description="a compartment: unit/number",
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
            what = {"barcode_prefix": "digits only", "name": "printable text (no control "
                    "characters such as newlines)"}.get(field, "like 'trolley2/2'")
            problems.append(f"{subject}: {field} {quoted(error['input'])} must be {what}")
        elif error["type"] == "string_too_long":
            problems.append(f"{subject}: {field} must be at most {MAX_TEXT} characters")
        elif error["type"] == "missing":
            problems.append(f"{subject}: missing field '{field}'")
        elif error["type"] == "extra_forbidden":
            problems.append(f"{subject}: unknown field '{field}'")
        else:
            where = f"{field} " if field else ""
            problems.append(f"{subject}: {where}{error['msg'][0].lower()}{error['msg'][1:]}")
    return problems


def _seconds(value: float, what: str) -> float:
    number = float(value)
    if not math.isfinite(number) or number < 0:
        raise LogisticsError(f"{what}: {value!r} must be a time >= 0 s")
    return number


def read_catalogue(path: str | os.PathLike[str] | None = None) -> Catalogue:
    """The catalogue of ``path`` (default: depal's), checked; :class:`DataError` with one line
    per problem. Reads no database (``depal db init`` checks the file before it makes one).
    """
    if path is None:
        packaged = files("depal").joinpath("data/products.json").read_bytes()
        try:
            data = parse_json(packaged, "products.json")
        except JsonInputError as exc:
            raise DataError(exc.problem) from None
    else:
        data = _read_json(path)
    try:
        catalogue = Catalogue.model_validate(data)
    except ValidationError as exc:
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
    return catalogue


class LogisticsDB(LeaseHolding, RowReading):
    """The supermarket's database; one connection, safe to share between threads.

    ``path`` is a file or ``":memory:"``. ``mode`` says what the file may be (see
    :data:`depal.logistics.opening.MODES` and docs/logistics.md, "What opens a database"):
    ``"create"`` (the default; ``create=False`` means ``"write"``) makes a missing or
    empty file a depal database, ``"existing"`` and ``"write"`` need a depal database
    (``"write"`` leaves its schema as it is), ``"read"`` opens one read-only. A file that
    is not a depal database (another application's SQLite file, a text file) is refused
    with a :class:`LogisticsError` in every mode, before anything is written. ``timeout``
    bounds how long a write waits for another process's transaction before it gives up.

    >>> with LogisticsDB() as db:
    ...     db.load_catalogue()
    ...     db.target_for("8001234567804")
    27
    'trolley1/2'
    """

    product_model = Product
    """The model a ``products`` row is checked against (:class:`RowReading`)."""

    def __init__(
        self, path: str | os.PathLike[str] = ":memory:", *, create: bool = True,
        mode: str | None = None, timeout: float = 10.0,
    ) -> None:
        self.path = os.fspath(path)
        self.in_memory = self.path in ("", ":memory:")
        self.mode = mode or ("create" if create else "write")
        if self.mode not in MODES:
            raise ValueError(f"mode must be one of {', '.join(MODES)}, not {self.mode!r}")
        self.timeout = timeout
        self._lock = threading.RLock()
        self._lease_token: str | None = None
        self._heartbeat: Heartbeat | None = None
        self.lease_lost: str | None = None
        """Why this run's lease is no longer its own (None while it holds it)."""
        if self.in_memory:
            target, uri = ":memory:", False
            self.mode = "create"
        else:
            why = refusal(inspect(Path(self.path), SCHEMA_VERSION), self.path, self.mode,
                          SCHEMA_VERSION)
            if why is not None:
                raise LogisticsError(why)
            if self.mode == "create":
                target, uri = self.path, False
            else:  # never makes a file; "read" is query_only below
                target, uri = Path(self.path).resolve().as_uri() + "?mode=rw", True
        try:
            self._conn = sqlite3.connect(
                target, timeout=timeout, isolation_level=None, check_same_thread=False, uri=uri
            )
        except sqlite3.Error as exc:
            raise LogisticsError(f"cannot open the database: {exc}") from None
        try:
            self._conn.execute(f"PRAGMA busy_timeout = {int(timeout * 1000)}")
            if not self.in_memory and self.mode in ("create", "existing"):
                journal = self._conn.execute("PRAGMA journal_mode = WAL").fetchone()[0]
                if str(journal).lower() != "wal":
                    raise LogisticsError(f"cannot switch the database to WAL mode ({journal})")
            if self.mode == "read":
                # reads only (SQLite refuses any write on it); opened read-write all the same
                # (read-only if the file is), so that the last connection to close removes
                # the -wal and -shm files as usual instead of leaving them
                self._conn.execute("PRAGMA query_only = ON")
            else:
                self._conn.execute("PRAGMA synchronous = FULL")
            self._conn.execute("PRAGMA foreign_keys = ON")
            if self.mode in ("create", "existing"):
                self._create_schema()
            else:
                self._schema_version()
            self._tables = {name for (name,) in self._conn.execute(
                "SELECT name FROM sqlite_master WHERE type = 'table'")}
            self._manifest_has = {r[1] for r in self._conn.execute("PRAGMA table_info(manifest)")}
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
        if self._schema_version() == SCHEMA_VERSION and not self._missing_tables():
            return
        with self._write() as cur:
            if self._schema_version() < SCHEMA_VERSION or self._missing_tables():
                for statement in SCHEMA:
                    cur.execute(statement)
                have = {r[1] for r in cur.execute("PRAGMA table_info(manifest)")}
                for column, kind in ADDED_COLUMNS.items():  # a file of an older depal
                    if column not in have:
                        cur.execute(f"ALTER TABLE manifest ADD COLUMN {column} {kind}")
                cur.execute(f"PRAGMA user_version = {SCHEMA_VERSION}")

    def _missing_tables(self) -> set[str]:
        have = {name for (name,) in self._conn.execute(
            "SELECT name FROM sqlite_master WHERE type = 'table'")}
        return set(TABLES) - have

    def _schema_version(self) -> int:
        version = int(self._conn.execute("PRAGMA user_version").fetchone()[0])
        if version > SCHEMA_VERSION:
            raise LogisticsError(
                f"made by a newer depal (schema {version}; this one knows {SCHEMA_VERSION})"
            )
        return version

    # -- lifecycle ---------------------------------------------------------------------------

    def close(self) -> None:
        """Release the lease if this run holds it, then close the connection."""
        with self._lock:
            try:
                self.release_lease()
            finally:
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
        """One write transaction, taken at once (BEGIN IMMEDIATE) and committed at the end;
        a run's write first checks, in the same transaction, that its lease is its own."""
        with self._lock, self._translated():
            cur = self._conn.cursor()
            cur.execute("BEGIN IMMEDIATE")
            try:
                if self._lease_token is not None:
                    self._holds_lease(cur)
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
        catalogue = read_catalogue(path)
        with self._write() as cur:
            self._no_live_run(cur)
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
        # a prefix is 1 to 14 digits (Product): only the barcode's first 14 characters count
        prefixes = [barcode[:k] for k in range(1, min(len(barcode), _MAX_PREFIX) + 1)]
        marks = ", ".join("?" * len(prefixes))
        with self._read() as cur:
            row = cur.execute(
                f"SELECT barcode_prefix, name, location FROM products "
                f"WHERE barcode_prefix IN ({marks}) ORDER BY length(barcode_prefix) DESC LIMIT 1",
                prefixes,
            ).fetchone()
        if row is None:
            return None
        product, problem = product_row(row, Product)
        if problem is not None:
            raise LogisticsError(str(problem))
        return product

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
            self._no_live_run(cur)  # a run's pallet is not replaced under it
            rows = self._manifest_rows(cur)
            recorded = [b for b, _ in rows]  # a damaged row (None) makes it another pallet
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
                    f"INSERT INTO manifest (seq, {MANIFEST_COLUMNS}) "
                    "VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
                    [(k, b.id, b.barcode, b.weight, *b.size, *b.center, b.yaw, b.label_face,
                      int(b.label_readable)) for k, b in enumerate(pallet.boxes)],
                )
        warnings = []
        for b in pallet.boxes:
            if not b.barcode:
                warnings.append(f"box {shown(b.id)}: no barcode, so no target location")
                continue
            try:
                target = self.target_for(b.barcode)
            except LogisticsError as exc:  # a damaged product line
                warnings.append(f"box {shown(b.id)}: no target: {exc}")
                continue
            if target is None:
                warnings.append(f"box {shown(b.id)}: barcode {shown(b.barcode)} has no product "
                                "(no target)")
        return warnings

    def manifest(self) -> Pallet:
        """The recorded pallet, as imported; :class:`LogisticsError` when none is, or when a
        row is damaged (naming it: a pallet with a case left out is not the pallet)."""
        with self._read() as cur:
            rows = self._manifest_rows(cur)
        if not rows:
            raise LogisticsError(_NO_PALLET)
        bad = [problem for _, problem in rows if problem is not None]
        if bad:
            more = f" (and {len(bad) - 1} more damaged rows)" if len(bad) > 1 else ""
            raise LogisticsError(f"{bad[0]}{more}")
        return Pallet(boxes=[b for b, _ in rows if b is not None])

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
        if not safe_text(box_or_barcode):
            raise LogisticsError(f"request {quoted(box_or_barcode)}: a case id or barcode is "
                                 f"printable text of 1 to {MAX_TEXT} characters")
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
                raise LogisticsError(f"box {shown(row[0])}: already stored in {shown(row[1])} "
                                     f"at {seconds_text(row[2])} s")
            return str(row[0])
        cases = cur.execute(
            "SELECT m.id, s.location, s.time, "
            "(SELECT COUNT(*) FROM requests r WHERE r.box = m.id AND r.met IS NULL) "
            "FROM manifest m LEFT JOIN stored s ON s.box = m.id "
            "WHERE m.barcode = ? ORDER BY m.seq",
            (text,),
        ).fetchall()
        if not cases:
            raise LogisticsError(
                f"box {shown(text)}: not on the pallet (no case has this id or barcode)")
        free = [c for c in cases if c[1] is None]
        if not free:
            if len(cases) == 1:
                box, location, when = cases[0][:3]
                raise LogisticsError(
                    f"barcode {shown(text)}: its case {shown(box)} is already stored in "
                    f"{shown(location)} at {seconds_text(when)} s"
                )
            ids = ", ".join(shown(c[0]) for c in cases)
            raise LogisticsError(
                f"barcode {shown(text)}: all its {len(cases)} cases ({ids}) are stored")
        unrequested = [c for c in free if c[3] == 0]
        return str((unrequested or free)[0][0])

    def open_requests(self) -> dict[str, float]:
        """Requested cases not met and not stored → their priority (the highest of several)."""
        with self._read() as cur:
            rows = cur.execute(
                "SELECT box, MAX(priority) FROM requests "
                "WHERE met IS NULL AND box NOT IN (SELECT box FROM stored) "
                "AND typeof(box) = 'text' AND typeof(priority) IN ('integer', 'real') "
                "AND priority BETWEEN 0 AND 1 "
                "GROUP BY box ORDER BY MIN(n)"
            ).fetchall()
        return {r[0]: float(r[1]) for r in rows if r[0].isprintable()}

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

    def run_info(self, problems: list[RowProblem] | None = None) -> dict[str, Any]:
        """What :meth:`set_run` recorded, in the order first recorded ({} for no run).

        A damaged row (a value that is not JSON, NULL, a seed that is not a whole number…)
        raises :class:`LogisticsError` naming it; given a ``problems`` list, such rows are
        left out and their :class:`RowProblem` appended to it instead.
        """
        with self._read() as cur:
            rows = cur.execute("SELECT key, value FROM run ORDER BY rowid").fetchall()
        info = {}
        for key, value in rows:
            decoded, problem = run_row(key, value)
            if problem is None:
                info[key] = decoded
            elif problems is None:
                raise LogisticsError(f"{problem} (the run's record is damaged)")
            else:
                problems.append(problem)
        return info

    # -- damaged rows and the db show view ---------------------------------------------------




_NO_PALLET = "no pallet recorded (import one with 'depal db import-manifest')"
_MAX_PREFIX = 14
"""The longest barcode prefix a product has (``Product.barcode_prefix``)."""
