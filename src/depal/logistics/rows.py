"""Rows of a depal database that are not what depal wrote, found and named one line each.

Another program, a hand edit with the ``sqlite3`` shell or a damaged disk can leave
text where a number belongs, a NULL, a negative size or a value that is not JSON.
:class:`RowCheck` checks one row column by column and says what is wrong in a
:class:`RowProblem` (``stored row 3 (box 'b1'): time 'soon' is not a number``); the
readers of :class:`~depal.logistics.database.LogisticsDB` use it so that such a row is
reported instead of crashing whoever reads it. :func:`shown` prints a value from a row as
one line of plain text. Standard library only; see docs/logistics.md, "Bad rows".
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

__all__ = ["RUN_KEYS", "RowCheck", "RowProblem", "quoted", "shown"]

_LONGEST = 60
"""Characters of a value quoted in a message before it is cut (``'…'``)."""


def shown(value: object) -> str:
    """``value`` as one line of text: a printable string as it is; a string with control
    characters (a newline…), bytes, a number or NULL repr-like, so it cannot split a line."""
    if isinstance(value, str) and value.isprintable():
        return value
    return quoted(value)


def quoted(value: object) -> str:
    """``value`` for a message: ``'b1'``, ``'b\\n1'``, ``NULL``, ``1.5``, ``b'\\x00'``; long
    values are cut."""
    if value is None:
        return "NULL"
    text = repr(value)
    return text if len(text) <= _LONGEST else text[: _LONGEST - 4] + "...'"


@dataclass(frozen=True, slots=True)
class RowProblem:
    """What is wrong with one row: ``table``, its ``key`` (``3 (box 'b1')``, ``'seed'``) and
    ``what`` (every bad column, ``; `` between them); ``columns`` names those columns."""

    table: str
    key: str
    what: str
    columns: tuple[str, ...] = ()

    def __str__(self) -> str:
        return f"{self.table} row {self.key}: {self.what}"

    def to_json(self) -> dict[str, str]:
        return {"table": self.table, "key": self.key, "problem": self.what}


class RowCheck:
    """Check the columns of one row; :attr:`problem` is None when every one was sound.

    Each check returns the value when it is sound and None when it is not (and notes why),
    so a reader can keep the sound columns of a damaged row.
    """

    def __init__(self, table: str, key: str) -> None:
        self.table = table
        self.key = key
        self._bad: list[tuple[str, str]] = []

    def bad(self, column: str, what: str) -> None:
        self._bad.append((column, what))

    @property
    def columns(self) -> set[str]:
        return {column for column, _ in self._bad}

    @property
    def problem(self) -> RowProblem | None:
        if not self._bad:
            return None
        return RowProblem(self.table, self.key, "; ".join(what for _, what in self._bad),
                          tuple(column for column, _ in self._bad))

    def text(self, column: str, value: Any, *, null: bool = False,
             printable: bool = True) -> str | None:
        """A string (non-empty when ``printable``: a case id, a location); NULL only if
        ``null``."""
        if value is None:
            if not null:
                self.bad(column, f"{column} is NULL")
            return None
        if not isinstance(value, str):
            self.bad(column, f"{column} {quoted(value)} is not text")
            return None
        if printable and (not value or not value.isprintable()):
            what = "empty" if not value else "not printable text (control characters)"
            self.bad(column, f"{column} {quoted(value)} is {what}")
            return None
        return value

    def number(self, column: str, value: Any, *, null: bool = False, low: float | None = None,
               high: float | None = None, above: float | None = None) -> float | None:
        """A finite number within [low, high] (and > ``above``); NULL only if ``null``."""
        if value is None:
            if not null:
                self.bad(column, f"{column} is NULL")
            return None
        if isinstance(value, bool) or not isinstance(value, int | float):
            self.bad(column, f"{column} {quoted(value)} is not a number")
            return None
        number = float(value)
        if not math.isfinite(number):
            self.bad(column, f"{column} {quoted(value)} is not a finite number")
        elif above is not None and not number > above:
            self.bad(column, f"{column} {value!r} must be > {above:g}")
        elif low is not None and number < low:
            self.bad(column, f"{column} {value!r} must be >= {low:g}")
        elif high is not None and number > high:
            self.bad(column, f"{column} {value!r} must be <= {high:g}")
        else:
            return number
        return None


def _whole(value: object) -> bool:
    return isinstance(value, int) and not isinstance(value, bool) and value >= 0


def _number_in(low: float, high: float, *, low_open: bool = False) -> Any:
    def ok(value: object) -> bool:
        if isinstance(value, bool) or not isinstance(value, int | float):
            return False
        number = float(value)
        return math.isfinite(number) and (number > low if low_open else number >= low) and (
            number <= high)
    return ok


def _text(value: object) -> bool:
    return isinstance(value, str) and value.isprintable()


RUN_KEYS: dict[str, tuple[str, Any, bool]] = {
    "seed": ("a whole number", lambda v: isinstance(v, int) and not isinstance(v, bool), False),
    "speed": ("a number in (0, 1]", _number_in(0.0, 1.0, low_open=True), False),
    "w": ("a number in [0, 1]", _number_in(0.0, 1.0), False),
    "fault_drop": ("a number in [0, 1]", _number_in(0.0, 1.0), False),
    "read_chance": ("a number in [0, 1]", _number_in(0.0, 1.0), False),
    "sim_time": ("a time >= 0 s", _number_in(0.0, math.inf), False),
    "boxes": ("a whole number >= 0", _whole, True),
    "pallet": ("printable text", _text, True),
    "status": ("printable text", _text, True),
}
"""The ``run`` table's keys depal writes → (what the value must be, its test, null allowed).
Other keys are kept as they are, any JSON."""
