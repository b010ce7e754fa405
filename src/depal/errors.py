"""depal's exceptions: one base, and the error that carries a list of data problems.

A person who hands depal a bad pallet or request wants every problem at once, one
line each, naming the box and the field; :class:`DataError` carries that list so the
CLI can print it without a traceback.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from htnexec.jsonfile import MAX_BYTES, JsonInputError
from htnexec.jsonfile import read_json as _read_json

__all__ = ["MAX_BYTES", "DataError", "DepalError", "read_json"]


class DepalError(Exception):
    """Base of every error depal raises on purpose."""


class DataError(DepalError, ValueError):
    """Input data (a pallet, requests, a weight) is wrong; ``problems`` lists why, one per line.

    Each problem reads ``box b3: size[2] must be > 0``: subject first, then what is wrong.
    """

    def __init__(self, problems: list[str] | str) -> None:
        self.problems = [problems] if isinstance(problems, str) else list(problems)
        super().__init__("; ".join(self.problems))

    def format(self, source: str | None = None) -> str:
        """One line per problem, each prefixed by ``source: `` when given (a file name)."""
        prefix = f"{source}: " if source else ""
        return "\n".join(prefix + p for p in self.problems)


def read_json(path: str | Path) -> Any:
    """The decoded JSON of a file; :class:`DataError` (without the file name) when it cannot
    be read or is not UTF-8 JSON within bounds, saying where (htnexec's one JSON reader)."""
    try:
        return _read_json(path)
    except JsonInputError as exc:
        raise DataError(exc.detail) from None
