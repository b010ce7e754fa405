"""The library's one exception hierarchy.

Every error a person can cause (a bad task file, a bad world, a missing backend)
is an :class:`HtnError` carrying where it happened, so the CLI can print
``FILE:LINE:COL: error: MESSAGE`` with a caret line and never a traceback.
"""

from __future__ import annotations

from dataclasses import dataclass, field

__all__ = [
    "BackendError",
    "ConfigurationError",
    "Diagnostic",
    "ExecutionError",
    "HtnError",
    "SchemaError",
    "SchemaSemanticError",
    "SchemaSyntaxError",
    "TaskError",
    "WorldError",
]


@dataclass(frozen=True, slots=True)
class Diagnostic:
    """One message about a place in a task file: an error or a warning."""

    severity: str  # "error" | "warning"
    message: str
    file: str = "<string>"
    line: int = 0
    column: int = 0
    source_line: str | None = field(default=None, compare=False)
    hint: str | None = None

    def format(self, caret: bool = True) -> str:
        """``FILE:LINE:COL: severity: message`` and, for people, the caret line."""
        where = f"{self.file}:{self.line}:{self.column}" if self.line else self.file
        text = f"{where}: {self.severity}: {_clip(self.message, MESSAGE_CHARS)}"
        if self.hint:
            text += f"\n  hint: {_clip(self.hint, MESSAGE_CHARS)}"
        if caret and self.source_line is not None and self.line:
            src, col = _window(self.source_line.rstrip("\n").expandtabs(1), self.column)
            text += f"\n  {src}\n  {' ' * max(col - 1, 0)}^"
        return text


MESSAGE_CHARS = 300
WINDOW_CHARS = 100
"""How much of a source line a caret quotes: a one-line 50 MB file is not echoed."""


def _clip(text: str, limit: int) -> str:
    return text if len(text) <= limit else text[: limit - 1] + "…"


def _window(line: str, column: int) -> tuple[str, int]:
    """At most WINDOW_CHARS of ``line`` around ``column``, and the column within it."""
    if len(line) <= WINDOW_CHARS:
        return line, column
    start = max(0, min(column - 1 - WINDOW_CHARS // 2, len(line) - WINDOW_CHARS))
    piece = line[start:start + WINDOW_CHARS]
    col = column - start
    if start > 0:
        piece, col = "…" + piece, col + 1
    if start + WINDOW_CHARS < len(line):
        piece += "…"
    return piece, col


class HtnError(Exception):
    """Base of every error htnexec raises on purpose."""


class SchemaError(HtnError):
    """A task file is wrong; carries one or more diagnostics."""

    def __init__(self, diagnostics: list[Diagnostic] | Diagnostic) -> None:
        if isinstance(diagnostics, Diagnostic):
            diagnostics = [diagnostics]
        self.diagnostics = diagnostics
        first = diagnostics[0]
        self.file, self.line, self.column = first.file, first.line, first.column
        super().__init__("\n".join(d.format(caret=False) for d in diagnostics))

    def format(self, caret: bool = True) -> str:
        return "\n".join(d.format(caret) for d in self.diagnostics)


class SchemaSyntaxError(SchemaError):
    """The text does not follow the grammar."""


class SchemaSemanticError(SchemaError):
    """The text parses but means nothing runnable (unknown subtask, arity, unbound variable...)."""


class TaskError(HtnError):
    """A task string given to ``allocate``/``show`` is wrong (unknown task, arity, syntax)."""


class ConfigurationError(HtnError):
    """The way the library was set up is wrong (options, files, world JSON)."""


class WorldError(ConfigurationError):
    """A world file or value has the wrong shape."""


class BackendError(ConfigurationError):
    """A backend cannot be loaded or does not provide what a task needs."""


class ExecutionError(HtnError):
    """Something went wrong while running (used for events, never to crash the loop)."""
