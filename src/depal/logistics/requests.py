"""The requests for cases: made by id or barcode, stamped, met, listed (docs/logistics.md).

:class:`RequestBook` is :class:`~depal.logistics.database.LogisticsDB`'s part that keeps the
``requests`` table; the paper's asynchronous, prioritised requests from management or
staff arrive here from ``depal request``, the API, a run's own ``--request`` or a site's
broker (``source``), once each (``ref``).
"""

from __future__ import annotations

import math
import sqlite3
from typing import Any

from depal.logistics.errors import LogisticsError
from depal.logistics.reading import seconds_text
from depal.logistics.rows import quoted, shown
from depal.logistics.schema import REQUEST_SOURCES
from depal.selection.limits import MAX_TEXT, safe_text

__all__ = ["NO_PALLET", "RequestBook", "seconds"]

NO_PALLET = "no pallet recorded (import one with 'depal db import-manifest')"


def seconds(value: float, what: str) -> float:
    """``value`` as a time of the run, or :class:`LogisticsError` naming ``what``."""
    number = float(value)
    if not math.isfinite(number) or number < 0:
        raise LogisticsError(f"{what}: {value!r} must be a time >= 0 s")
    return number


class RequestBook:
    """The request methods (the database provides ``_read()``, ``_write()`` and
    ``_requests_have``, the columns its ``requests`` table has)."""

    _requests_have: set[str]
    _read: Any
    _write: Any

    def request(
        self, box_or_barcode: str, priority: float, made: float | None = None, *,
        source: str = "db", ref: str | None = None,
    ) -> str:
        """Request a case by id, or by barcode (the first such case not stored, preferring
        one not requested yet); returns the case's id.

        ``made`` is the run's simulated time, or None outside a run (the run stamps it with
        :meth:`stamp_requests`). ``source`` is how the request came (one of
        :data:`~depal.logistics.schema.REQUEST_SOURCES`); ``ref`` names it once for all:
        a second request with the same ref (a broker message delivered twice) adds nothing
        and returns the first one's case. Refused for a priority outside [0, 1], a case
        not on the pallet, or one already stored.
        """
        if not safe_text(box_or_barcode):
            raise LogisticsError(f"request {quoted(box_or_barcode)}: a case id or barcode is "
                                 f"printable text of 1 to {MAX_TEXT} characters")
        value = float(priority)
        if not 0.0 <= value <= 1.0:  # also refuses NaN
            raise LogisticsError(
                f"request {box_or_barcode}: priority {priority!r} must be in [0, 1]"
            )
        if source not in REQUEST_SOURCES:
            raise ValueError(f"source must be one of {', '.join(REQUEST_SOURCES)}, "
                             f"not {source!r}")
        if ref is not None and not safe_text(ref):
            raise LogisticsError(f"request {box_or_barcode}: ref {quoted(ref)} must be "
                                 f"printable text of 1 to {MAX_TEXT} characters")
        when = None if made is None else seconds(made, f"request {box_or_barcode}: made")
        with self._write() as cur:
            if ref is not None and (seen := cur.execute(
                    "SELECT box FROM requests WHERE ref = ?", (ref,)).fetchone()):
                return str(seen[0])
            box = self._resolve(cur, box_or_barcode)
            if "source" in self._requests_have:
                cur.execute(
                    "INSERT INTO requests (box, asked, priority, made, source, ref) "
                    "VALUES (?, ?, ?, ?, ?, ?)",
                    (box, box_or_barcode, value, when, source, ref),
                )
            else:  # a file of schema 4 opened to write only ("write" keeps its schema)
                cur.execute(
                    "INSERT INTO requests (box, asked, priority, made) VALUES (?, ?, ?, ?)",
                    (box, box_or_barcode, value, when),
                )
        return box

    def requested_as(self, ref: str) -> str | None:
        """The case of the request made with ``ref``, or None: has this message been seen?"""
        if "ref" not in self._requests_have:
            return None
        with self._read() as cur:
            row = cur.execute("SELECT box FROM requests WHERE ref = ?", (ref,)).fetchone()
        return None if row is None else str(row[0])

    def request_log(self, box: str | None = None) -> list[dict[str, Any]]:
        """Every request (for ``box``, when given) in the order made: ``box``, ``asked``,
        ``priority``, ``source``, ``ref``, ``made``, ``met`` (SUMMARY.json's ``requests``)."""
        extra = ("source, ref" if "source" in self._requests_have else "'db', NULL")
        where, args = ("WHERE box = ? ", (box,)) if box is not None else ("", ())
        with self._read() as cur:
            rows = cur.execute(
                f"SELECT box, asked, priority, {extra}, made, met FROM requests {where}"
                "ORDER BY n", args).fetchall()
        keys = ("box", "asked", "priority", "source", "ref", "made", "met")
        return [dict(zip(keys, r, strict=True)) for r in rows]

    @staticmethod
    def _resolve(cur: sqlite3.Cursor, text: str) -> str:
        if cur.execute("SELECT 1 FROM manifest LIMIT 1").fetchone() is None:
            raise LogisticsError(NO_PALLET)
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
        when = seconds(now, "stamp_requests")
        with self._write() as cur:
            cur.execute("UPDATE requests SET made = ? WHERE made IS NULL", (when,))

    def meet_request(self, box: str, time: float) -> None:
        """Mark the open requests for ``box`` met at ``time``; none open: nothing to do."""
        when = seconds(time, f"box {box}: met")
        with self._write() as cur:
            self._meet(cur, box, when)

    @staticmethod
    def _meet(cur: sqlite3.Cursor, box: str, when: float) -> None:
        cur.execute(
            "UPDATE requests SET met = ?, made = COALESCE(made, ?) WHERE box = ? AND met IS NULL",
            (when, when, box),
        )
