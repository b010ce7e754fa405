"""Reading rows that may be damaged (docs/logistics.md, "Bad rows").

One function per table checks a row with :class:`~depal.logistics.rows.RowCheck` and
returns what is sound in it and a :class:`~depal.logistics.rows.RowProblem` (or None);
:class:`RowReading` gives :class:`~depal.logistics.database.LogisticsDB` the readers built
on them: :meth:`~RowReading.problems`, :meth:`~RowReading.view` (``depal db show``) and
:meth:`~RowReading.show` (its JSON).
"""

from __future__ import annotations

import math
import sqlite3
from typing import Any

from pydantic import ValidationError

from depal.logistics.lease import read_lease
from depal.logistics.rows import RUN_KEYS, RowCheck, RowProblem, quoted
from depal.logistics.schema import ADDED_COLUMNS, MANIFEST_COLUMNS
from depal.selection.cases import Box
from htnexec.jsonfile import JsonInputError, parse_json

__all__ = ["RowReading", "manifest_row", "notice_row", "product_row", "request_row",
           "run_row", "seconds_text", "stored_row"]


class RowReading:
    """The readers of damaged rows (it provides ``_tables``, ``_manifest_has``, ``_read()``
    and ``product_model``, the catalogue line's pydantic model)."""

    _tables: set[str]
    _manifest_has: set[str]
    _read: Any
    product_model: Any

    def _manifest_rows(self, cur: sqlite3.Cursor) -> list[tuple[Box | None, RowProblem | None]]:
        """Each manifest row as a case, or None and what is wrong with it."""
        columns = ", ".join(c if c in self._manifest_has or c not in ADDED_COLUMNS["manifest"] else
                            ("NULL" if c == "label_face" else "1")  # a file of schema 2
                            for c in MANIFEST_COLUMNS.split(", "))
        rows = cur.execute(f"SELECT seq, {columns} FROM manifest ORDER BY seq").fetchall()
        return [manifest_row(r) for r in rows]

    def problems(self) -> list[RowProblem]:
        """Every row depal cannot use as it is, table by table (docs/logistics.md, "Bad
        rows"); [] for a sound database."""
        with self._read() as cur:
            return self._problems(cur)

    def _problems(self, cur: sqlite3.Cursor) -> list[RowProblem]:
        found: list[RowProblem | None] = []
        if "products" in self._tables:
            found += [product_row(r, self.product_model)[1] for r in cur.execute(
                "SELECT barcode_prefix, name, location FROM products ORDER BY rowid")]
        if "manifest" in self._tables:
            found += [problem for _, problem in self._manifest_rows(cur)]
        if "requests" in self._tables:
            found += [request_row(r)[1] for r in cur.execute(
                "SELECT n, box, asked, priority, made, met FROM requests ORDER BY n")]
        if "stored" in self._tables:
            found += [stored_row(r)[1] for r in cur.execute(
                "SELECT n, box, barcode, location, time FROM stored ORDER BY n")]
        if "run" in self._tables:
            found += [run_row(k, v)[1] for k, v in cur.execute(
                "SELECT key, value FROM run ORDER BY rowid")]
        if "notices" in self._tables:
            found += [notice_row(r) for r in cur.execute(
                "SELECT n, time, kind, location, box, detail FROM notices ORDER BY n")]
        return [p for p in found if p is not None]

    def view(self) -> dict[str, Any]:
        """Everything ``depal db show`` prints, from one snapshot, damaged rows included.

        ``stored`` and ``requests``: ``(row, raw, problem)`` with ``row`` as in
        :meth:`show` (a damaged value None), ``raw`` the values as read; ``pending``: ids;
        ``total``: cases on the manifest; ``targets``: pending id → location; ``run``:
        ``(key, value, problem)``; ``problems``: every :class:`RowProblem`; ``lease``.
        """
        with self._read() as cur:
            stored = [(*stored_row(r), r) for r in cur.execute(
                "SELECT n, box, barcode, location, time FROM stored ORDER BY n")]
            requests = [(*request_row(r), r) for r in cur.execute(
                "SELECT n, box, asked, priority, made, met FROM requests ORDER BY n")]
            manifest = cur.execute(
                "SELECT id, barcode, id IN (SELECT box FROM stored) FROM manifest ORDER BY seq"
            ).fetchall()
            run = [(k, *run_row(k, v)) for k, v in cur.execute(
                "SELECT key, value FROM run ORDER BY rowid")]
            products = cur.execute(
                "SELECT barcode_prefix, location FROM products ORDER BY length(barcode_prefix) "
                "DESC").fetchall()
            problems = self._problems(cur)
            lease = read_lease(cur) if "lease" in self._tables else None
        pending = [box for box, _, done in manifest if not done and isinstance(box, str)]
        barcodes = {box: code for box, code, _ in manifest}
        targets = {}
        for box in pending:
            code = barcodes.get(box)
            targets[box] = next((loc for prefix, loc in products if isinstance(code, str)
                                 and isinstance(prefix, str) and prefix and
                                 code.startswith(prefix)), None)
        return {
            "stored": [(row, raw, problem) for row, problem, raw in stored],
            "requests": [(row, raw, problem) for row, problem, raw in requests],
            "pending": pending, "total": len(manifest), "targets": targets,
            "run": run, "problems": problems, "lease": lease,
        }

    def show(self, view: dict[str, Any] | None = None) -> dict[str, Any]:
        """``depal db show --json`` (docs/logistics.md): stored (first stored first), requests,
        pending; and ``problems`` when some rows are damaged (a value that is damaged is
        null in its row; a row whose case id is damaged is left out). ``view``: from
        :meth:`view`, to show that snapshot."""
        view = self.view() if view is None else view
        out: dict[str, Any] = {
            "stored": [row for row, _, _ in view["stored"] if row["id"] is not None],
            "requests": [row for row, _, _ in view["requests"] if row["box"] is not None],
            "pending": view["pending"],
        }
        if view["problems"]:
            out["problems"] = [p.to_json() for p in view["problems"]]
        return out


# -- reading rows that may be damaged (docs/logistics.md, "Bad rows") -------------------------


def _what(error: Any) -> str:
    """A pydantic error's complaint, without where: ``must be > 0``."""
    ctx = error.get("ctx") or {}
    if error["type"] == "string_pattern_mismatch":
        return {"^[0-9]{1,14}$": "must be 1 to 14 digits"}.get(
            str(ctx.get("pattern")), "must be like 'trolley2/2'" if "/" in str(
                ctx.get("pattern")) else "has characters it may not have")
    for bound, sign in (("gt", ">"), ("ge", ">="), ("lt", "<"), ("le", "<=")):
        if bound in ctx and error["type"].startswith(("greater", "less")):
            return f"must be {sign} {ctx[bound]:g}"
    message = str(error.get("msg", "is not valid"))
    return message[:1].lower() + message[1:]


_BOX_COLUMNS = {("size", 0): "size_x", ("size", 1): "size_y", ("size", 2): "size_z",
                ("center", 0): "center_x", ("center", 1): "center_y", ("center", 2): "center_z"}


def _model_problems(check: RowCheck, exc: ValidationError, columns: dict[Any, str]) -> None:
    for error in exc.errors():
        loc = tuple(error["loc"])
        column = columns.get(loc[:2]) or columns.get(loc[:1]) or ".".join(map(str, loc))
        if column not in check.columns:
            check.bad(column, f"{column} {quoted(error.get('input'))} {_what(error)}")


def product_row(row: tuple[Any, ...], model: Any) -> tuple[Any, RowProblem | None]:
    prefix, name, location = row
    check = RowCheck("products", quoted(prefix))
    check.text("barcode_prefix", prefix)
    check.text("name", name, printable=False)
    check.text("location", location)
    if check.problem is None:
        try:
            return model(barcode_prefix=prefix, name=name, location=location), None
        except ValidationError as exc:
            _model_problems(check, exc, {("barcode_prefix",): "barcode_prefix",
                                         ("name",): "name", ("location",): "location"})
    return None, check.problem


def manifest_row(row: tuple[Any, ...]) -> tuple[Box | None, RowProblem | None]:
    seq, box_id, barcode, weight, *rest = row
    check = RowCheck("manifest", f"{seq} (id {quoted(box_id)})" if isinstance(box_id, str)
                     else f"{seq}")
    check.text("id", box_id)
    check.text("barcode", barcode, null=True)
    check.number("weight", weight, null=True)
    names = ("size_x", "size_y", "size_z", "center_x", "center_y", "center_z", "yaw")
    for column, value in zip(names, rest[:7], strict=True):
        check.number(column, value)
    label_face, readable = rest[7:9]
    check.text("label_face", label_face, null=True)
    if readable not in (0, 1) or isinstance(readable, float):
        check.bad("label_readable", f"label_readable {quoted(readable)} must be 0 or 1")
    if check.problem is None:
        try:
            return Box(id=box_id, barcode=barcode, weight=weight, size=rest[0:3],
                       center=rest[3:6], yaw=rest[6], label_face=label_face,
                       label_readable=bool(readable)), None
        except ValidationError as exc:
            _model_problems(check, exc, {**_BOX_COLUMNS, ("id",): "id", ("barcode",): "barcode",
                                         ("weight",): "weight", ("yaw",): "yaw",
                                         ("label_face",): "label_face"})
    return None, check.problem


def stored_row(row: tuple[Any, ...]) -> tuple[dict[str, Any], RowProblem | None]:
    n, box, barcode, location, when = row
    check = RowCheck("stored", f"{n} (box {quoted(box)})")
    clean = {"id": check.text("box", box), "barcode": check.text("barcode", barcode, null=True),
             "location": check.text("location", location),
             "time": check.number("time", when, low=0.0)}
    return clean, check.problem


def request_row(row: tuple[Any, ...]) -> tuple[dict[str, Any], RowProblem | None]:
    n, box, asked, priority, made, met = row
    check = RowCheck("requests", f"{n} (box {quoted(box)})")
    check.text("asked", asked)
    clean = {"box": check.text("box", box),
             "priority": check.number("priority", priority, low=0.0, high=1.0),
             "made": check.number("made", made, null=True, low=0.0),
             "met": check.number("met", met, null=True, low=0.0)}
    return clean, check.problem


def run_row(key: Any, value: Any) -> tuple[Any, RowProblem | None]:
    check = RowCheck("run", quoted(key))
    if check.text("key", key) is None:
        return None, check.problem
    if value is None:
        check.bad("value", "value is NULL (JSON text belongs there)")
        return None, check.problem
    if not isinstance(value, str):
        check.bad("value", f"value {quoted(value)} is not JSON text")
        return None, check.problem
    try:
        decoded = parse_json(value)
    except JsonInputError as exc:
        check.bad("value", f"value {quoted(value)} is {exc.problem}" if exc.problem.startswith(
            "not ") else f"value {quoted(value)}: {exc.problem}")
        return None, check.problem
    if key in RUN_KEYS:
        what, ok, nullable = RUN_KEYS[key]
        if not (ok(decoded) or (decoded is None and nullable)):
            check.bad("value", f"value {quoted(value)} must be {what}")
            return None, check.problem
    return decoded, None


def notice_row(row: tuple[Any, ...]) -> RowProblem | None:
    n, when, kind, location, box, detail = row
    check = RowCheck("notices", f"{n}")
    check.number("time", when, low=0.0)
    check.text("kind", kind)
    check.text("location", location, null=True)
    check.text("box", box, null=True)
    check.text("detail", detail, printable=False)
    return check.problem


def seconds_text(value: Any) -> str:
    """A time from a row for a message: ``12.4`` or the bad value as it is."""
    if isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value):
        return f"{value:g}"
    return quoted(value)
