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
import os
import random
import sqlite3
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from importlib.resources import files
from pathlib import Path
from types import TracebackType
from typing import Any

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from depal.errors import DataError
from depal.errors import read_json as _read_json
from depal.logistics.errors import (
    DatabaseInUse,
    LeaseLost,
    LogisticsError,
    sqlite_problem,
)
from depal.logistics.lease import Heartbeat, Lease, LeaseHolding
from depal.logistics.opening import MODES, closed, inspect, opened, refusal
from depal.logistics.reading import RowReading, product_row, run_row
from depal.logistics.requests import NO_PALLET as _NO_PALLET
from depal.logistics.requests import RequestBook
from depal.logistics.requests import seconds as _seconds
from depal.logistics.rows import RowProblem, quoted, shown
from depal.logistics.schema import (
    ADDED_COLUMNS,
    AFTER_COLUMNS,
    MANIFEST_COLUMNS,
    SCHEMA,
    SCHEMA_VERSION,
    TABLES,
)
from depal.selection.limits import MAX_TEXT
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


class LogisticsDB(LeaseHolding, RequestBook, RowReading):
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
        self.on_notice: Callable[..., Any] | None = None
        """Called as ``on_notice(kind, time, location=, box=, detail=)`` after each
        :meth:`notice` is recorded (a site's broker link tells the site)."""
        self.patience = RUN_PATIENCE_S
        """How long a write of the run holding the lease waits for another process's lock
        (other writers wait ``timeout``): a run's record is not given up lightly."""
        self.on_busy: Callable[[float], Any] | None = None
        """Called as ``on_busy(seconds)`` each ``timeout`` a write of the run has waited."""
        self.write_failed: str | None = None
        """What a write of the run holding the lease could not record, and why (the first
        such write; None while every write went in). The run checks it between two ticks:
        a primitive's exception alone would only fail that primitive."""
        if self.in_memory:
            target, uri = ":memory:", False
            self.mode = "create"
        else:
            state = inspect(Path(self.path), SCHEMA_VERSION, timeout=timeout)
            why = refusal(state, self.path, self.mode, SCHEMA_VERSION)
            if why is not None:
                raise LogisticsError(why)
            if self.mode == "create":
                target, uri = self.path, False
            else:  # never makes a file; "read" is query_only below
                target, uri = Path(self.path).resolve().as_uri() + "?mode=rw", True
                if self.mode == "read" and not (state.writable and state.folder_writable) \
                        and not Path(f"{self.path}-wal").exists():
                    # a read-only file or folder (no -wal and -shm to be removed, or made)
                    # and no -wal beside it: all of it is in the file, read as it is
                    target = Path(self.path).resolve().as_uri() + "?mode=ro&immutable=1"
        try:
            self._conn = sqlite3.connect(
                target, timeout=timeout, isolation_level=None, check_same_thread=False, uri=uri
            )
        except sqlite3.Error as exc:
            raise LogisticsError(self._problem(exc, "cannot open the database")) from None
        self._live = None if self.in_memory else opened(self.path)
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
            self._requests_have = {
                r[1] for r in self._conn.execute("PRAGMA table_info(requests)")}
        except sqlite3.Error as exc:
            self._close_connection()
            raise LogisticsError(self._problem(exc, "cannot open the database")) from None
        except BaseException:
            self._close_connection()
            raise

    def _close_connection(self) -> None:
        try:
            self._conn.close()
        finally:
            closed(self._live)
            self._live = None

    def _problem(self, exc: sqlite3.Error, opening: str = "", waited: float | None = None
                 ) -> str:
        """SQLite's error as one line (:func:`~depal.logistics.errors.sqlite_problem`);
        ``opening``: what to say before an error with no plainer meaning."""
        why = sqlite_problem(exc, self.path, self.timeout if waited is None else waited)
        if opening and why.startswith("database error: "):
            return f"{opening}: {why.removeprefix('database error: ')}"
        return why

    def _create_schema(self) -> None:
        """Create the tables unless they are there; opening a ready file takes no write lock
        (a second process may open the database while a run holds a write transaction)."""
        if self._schema_version() == SCHEMA_VERSION and not self._missing_tables():
            return
        with self._write() as cur:
            if self._schema_version() < SCHEMA_VERSION or self._missing_tables():
                for statement in SCHEMA:
                    cur.execute(statement)
                for table, added in ADDED_COLUMNS.items():  # a file of an older depal
                    have = {r[1] for r in cur.execute(f"PRAGMA table_info({table})")}
                    for column, kind in added.items():
                        if column not in have:
                            cur.execute(f"ALTER TABLE {table} ADD COLUMN {column} {kind}")
                for statement in AFTER_COLUMNS:
                    cur.execute(statement)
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

    def data_version(self) -> int:
        """SQLite's ``PRAGMA data_version``: it differs from the last call's when another
        connection committed in between. One statement, no transaction: cheap to poll."""
        with self._lock, self._translated():
            return int(self._conn.execute("PRAGMA data_version").fetchone()[0])

    # -- lifecycle ---------------------------------------------------------------------------

    def close(self) -> None:
        """Release the lease if this run holds it, then close the connection."""
        with self._lock:
            try:
                self.release_lease()
            finally:
                self._close_connection()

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
    def _write(self, what: str | None = None) -> Iterator[sqlite3.Cursor]:
        """One write transaction, taken at once (BEGIN IMMEDIATE) and committed at the end;
        a run's write first checks, in the same transaction, that its lease is its own.
        ``what`` says what the write records, for :attr:`write_failed`."""
        with self._lock, self._translated(writing=True, what=what):
            cur = self._conn.cursor()
            self._begin_immediate(cur)
            try:
                if self._lease_token is not None:
                    self._holds_lease(cur)
                yield cur
                cur.execute("COMMIT")
            except BaseException:
                if self._conn.in_transaction:  # also a COMMIT that failed: nothing written
                    self._conn.execute("ROLLBACK")
                raise

    def _begin_immediate(self, cur: sqlite3.Cursor) -> None:
        """Take the write lock, trying again every millisecond or so for up to ``timeout``
        (:attr:`patience` for the run holding the lease), else :class:`_Busy`.

        SQLite's own busy handler sleeps 100 ms between tries once it has waited 0.3 s, so
        that under a stream of writers one of them kept missing the lock, for seconds at
        1,000 requests a second (docs/benchmarks.md, "The logistics link under load"); here
        each try waits at most :data:`_BUSY_TRY_MS` in SQLite, then sleeps a moment."""
        if self.in_memory:
            cur.execute("BEGIN IMMEDIATE")
            return
        run = self._lease_token is not None
        limit = max(self.timeout, self.patience) if run else self.timeout
        start = time.monotonic()
        told = 1
        cur.execute(f"PRAGMA busy_timeout = {_BUSY_TRY_MS}")
        try:
            while True:
                try:
                    cur.execute("BEGIN IMMEDIATE")
                    return
                except sqlite3.OperationalError as exc:
                    waited = time.monotonic() - start
                    if not _is_busy(exc):
                        raise
                    if waited >= limit:
                        raise _Busy(limit) from exc
                if run and self.on_busy is not None and waited >= told * self.timeout:
                    told += 1
                    self.on_busy(waited)
                time.sleep(random.uniform(0.0002, 0.002))
        finally:
            cur.execute(f"PRAGMA busy_timeout = {int(self.timeout * 1000)}")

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
    def _translated(self, *, writing: bool = False, what: str | None = None
                    ) -> Iterator[None]:
        """SQLite's errors as :class:`LogisticsError` (:meth:`_problem`); a failed write of
        the run holding the lease is kept in :attr:`write_failed`."""
        try:
            yield
        except sqlite3.Error as exc:
            why = self._problem(exc, waited=exc.waited if isinstance(exc, _Busy) else None)
            if writing and self._lease_token is not None and self.write_failed is None:
                self.write_failed = f"{what}: {why}" if what else why
            raise LogisticsError(why) from exc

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

    # -- the store log -----------------------------------------------------------------------

    def record_stored(self, box: str, barcode: str | None, location: str, time: float) -> None:
        """Log that ``box`` was stored in ``location`` at ``time``, and meet its open requests.

        Once per case: recording a case already logged changes nothing (a resumed run
        may repeat the last record). Refused for a case not on the pallet.
        """
        when = _seconds(time, f"box {box}: time")
        unrecorded = f"box {box}: let go in {location} at {when:.1f} s, not recorded"
        with self._write(unrecorded) as cur:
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
        with self._write(f"notice {kind} at {when:.1f} s, not recorded") as cur:
            cur.execute(
                "INSERT INTO notices (time, kind, location, box, detail) VALUES (?, ?, ?, ?, ?)",
                (when, kind, location, box, detail),
            )
        if self.on_notice is not None:  # recorded first: what is told is in the database
            self.on_notice(kind, when, location=location, box=box, detail=detail)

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
        with self._write(f"the run's {', '.join(kv)}, not recorded") as cur:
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




def _is_busy(exc: sqlite3.OperationalError) -> bool:
    """Whether SQLite gave up waiting for another connection's lock."""
    return "locked" in str(exc) or "busy" in str(exc)


class _Busy(sqlite3.OperationalError):
    """The write lock was not had within the time allowed (``waited``, in seconds)."""

    def __init__(self, waited: float) -> None:
        super().__init__("database is locked")
        self.waited = waited


_BUSY_TRY_MS = 5
"""How long one try for the write lock waits inside SQLite (see ``_begin_immediate``)."""
RUN_PATIENCE_S = 60.0
"""How long a write of the run holding the lease waits for another process's lock
(:attr:`LogisticsDB.patience`): long enough for a backup or a person's short
transaction, short enough that a forgotten one does not hold the cell up unseen."""

_MAX_PREFIX = 14
"""The longest barcode prefix a product has (``Product.barcode_prefix``)."""
