"""depal's exceptions: one base, and the error that carries a list of data problems.

A person who hands depal a bad pallet or request wants every problem at once, one
line each, naming the box and the field; :class:`DataError` carries that list so the
CLI can print it without a traceback.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

__all__ = ["DataError", "DepalError", "read_json"]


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
    be read or is not UTF-8 JSON, saying where."""
    try:
        text = Path(path).read_text(encoding="utf-8")
    except OSError as exc:
        raise DataError(f"cannot read: {exc.strerror or exc}") from None
    except UnicodeDecodeError:
        raise DataError("not UTF-8 text") from None
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise DataError(
            f"not valid JSON: {exc.msg} (line {exc.lineno}, column {exc.colno})"
        ) from None
