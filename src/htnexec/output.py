"""Output helpers shared by the command-line tools (``htnexec`` and ``depal``).

Both write JSON, text and rich tables to standard output or to files; doing it in
one place keeps them alike: the same encoding, trailing newline, width off a
terminal, and the same error (never a traceback) when a file cannot be written.
"""

from __future__ import annotations

import json
import sys
from typing import TYPE_CHECKING, Any

from .errors import ConfigurationError

if TYPE_CHECKING:
    from rich.console import Console

__all__ = ["console", "write_json", "write_text"]


def console(stderr: bool = False) -> Console:
    """A rich console on stdout (or stderr), 120 columns wide when not a terminal.

    Off a terminal (a file, a pipe) the width is fixed so that tables do not wrap;
    ``highlight`` is off so that numbers and paths keep the colours given. rich is
    imported here, so importing this module stays cheap.
    """
    from rich.console import Console

    c = Console(stderr=stderr, highlight=False)
    if not c.is_terminal:
        c.width = 120
    return c


def write_json(data: Any, target: str) -> None:
    """``data`` as indented JSON to ``target``: a file path, or ``"-"`` for stdout."""
    text = json.dumps(data, indent=2) + "\n"
    if target == "-":
        sys.stdout.write(text)
    else:
        _write_file(text, target)


def write_text(text: str, out: str | None) -> None:
    """``text`` to the file ``out`` with one trailing newline, or printed when ``out`` is None."""
    if out:
        _write_file(text if text.endswith("\n") else text + "\n", out)
    else:
        print(text.rstrip("\n"))


def _write_file(text: str, path: str) -> None:
    try:
        with open(path, "w", encoding="utf-8") as f:
            f.write(text)
    except OSError as e:
        raise ConfigurationError(f"{path}: cannot write ({e.strerror})") from None
