"""Text → syntax tree for ``.schema`` files, with errors a person can act on.

The LALR parser is built once per process from ``schema.lark`` and runs with an
inline transformer (no intermediate parse tree), which is what makes 100k-line
files cheap. Raw lark errors are turned into messages by a table of typical
mistakes (:data:`SYNTAX_ERRORS`), the way lark's own grammar loader does it.
"""

from __future__ import annotations

import functools
from importlib import resources
from typing import Any

from lark import Lark, Token, Transformer
from lark.exceptions import UnexpectedCharacters, UnexpectedEOF, UnexpectedInput, UnexpectedToken

from .errors import Diagnostic, SchemaSyntaxError, TaskError
from .language import (
    And,
    BoolLit,
    Call,
    Compare,
    Const,
    Entry,
    Not,
    Or,
    Ref,
    Schema,
    Span,
    Var,
)

__all__ = ["SYNTAX_ERRORS", "parse_call", "parse_condition", "parse_schemata"]

# Typical mistakes → the message a person needs. Each sample must fail in the parser
# state the message describes; tests/test_syntax_errors.py walks every row.
SYNTAX_ERRORS: dict[str, list[str]] = {
    "missing '.' at the end of the schema (every schema ends with a full stop)": [
        "schema(a, <>, true)",
        "schema(a, <>, true)\nschema(b, <>, true).",
        "schema(a(X), <>, X.done)\nschema(b, <>, true).",
        "schema(a(X), <>, X.v == 1)\nschema(b, <>, true).",
    ],
    "a schema has three parts: schema(head, <subtasks>, postcondition)": [
        "schema(a, <>).",
        "schema(a).",
        "schema(a(X), <>).",
    ],
    "the subtask list must be written between '<' and '>' (or '⟨' and '⟩')": [
        "schema(a, (b, true), true).",
        "schema(a, [(b, true)], true).",
    ],
    "each subtask is a pair '(subtask, precondition)'": [
        "schema(a, <b>, true).",
        "schema(a, <(b)>, true).",
        "schema(a, <(b(X))>, true).",
    ],
    "subtask entries must be separated by ','": [
        "schema(a, <(b, true) (c, true)>, true).",
    ],
    "a task name starts with a lower-case letter (upper-case names are variables)": [
        "schema(Take(X), <>, true).",
        "schema(a, <(Take(X), true)>, true).",
    ],
    "a condition is missing here (write 'true' for none)": [
        "schema(a, <(b, )>, true).",
        "schema(a, <>, ).",
    ],
    "an attribute reference needs a name after the '.' (like 'Box.taken')": [
        "schema(a(X), <>, X.).",
    ],
    "comparisons do not chain: write 'a < b and b < c'": [
        "schema(a(X), <>, X.a < X.b < X.c).",
    ],
    "unbalanced parentheses in a condition": [
        "schema(a(X), <>, (X.a and X.b).",
        "schema(a(X), <(b, (X.a)), X.c).",
    ],
}

_TERMINALS = {
    "SCHEMA": "'schema'",
    "LPAR": "'('",
    "RPAR": "')'",
    "COMMA": "','",
    "DOT": "'.'",
    "LANGLE": "'<'",
    "RANGLE": "'>'",
    "NAME": "a name",
    "VAR": "a variable",
    "NUMBER": "a number",
    "STRING": "a string",
    "AND": "'and'",
    "OR": "'or'",
    "NOT": "'not'",
    "TRUE": "'true'",
    "FALSE": "'false'",
    "COMPARE": "a comparison",
    "$END": "the end of the file",
}


def _sp(tok: Token, file: str) -> Span:
    return Span(file, tok.line or 0, tok.column or 0, tok.end_line or 0, tok.end_column or 0)


class _Build(Transformer):  # type: ignore[type-arg]
    """Inline LALR callbacks: tokens in, typed AST out."""

    file = "<string>"

    def _span(self, tok: Token) -> Span:
        return _sp(tok, self.file)

    # terms / operands
    def var(self, c: list[Token]) -> Var:
        return Var(str(c[0]), self._span(c[0]))

    def name(self, c: list[Token]) -> Const:
        return Const(str(c[0]), False, self._span(c[0]))

    def number(self, c: list[Token]) -> Const:
        text = str(c[0])
        value: int | float
        try:
            value = int(text)
        except ValueError:
            value = float(text)
        return Const(value, False, self._span(c[0]))

    def string(self, c: list[Token]) -> Const:
        import json

        return Const(json.loads(str(c[0])), True, self._span(c[0]))

    def terms(self, c: list[Any]) -> tuple[Any, ...]:
        return tuple(c)

    def attr(self, c: list[Token]) -> str:
        return str(c[0])

    def ref(self, c: list[Any]) -> Ref:
        tok = c[0]
        span = self._span(tok)
        base = Var(str(tok), span) if tok.type == "VAR" else Const(str(tok), False, span)
        return Ref(base, tuple(c[1:]), span)

    # conditions
    def true(self, c: list[Token]) -> BoolLit:
        return BoolLit(True, self._span(c[0]))

    def false(self, c: list[Token]) -> BoolLit:
        return BoolLit(False, self._span(c[0]))

    def comparison(self, c: list[Any]) -> Compare:
        left, op, right = c
        return Compare(str(op), left, right, getattr(left, "span", self._span(op)))

    def negation(self, c: list[Any]) -> Not:
        return Not(c[1], self._span(c[0]))

    def _flat(self, cls: type, c: list[Any]) -> Any:
        items: list[Any] = []
        for x in c[::2]:  # operands sit between the operator tokens
            items.extend(x.items if type(x) is cls else (x,))
        return cls(tuple(items), getattr(items[0], "span", None) or Span(self.file))

    def conjunction(self, c: list[Any]) -> And:
        return self._flat(And, c)  # type: ignore[no-any-return]

    def disjunction(self, c: list[Any]) -> Or:
        return self._flat(Or, c)  # type: ignore[no-any-return]

    # structure
    def call(self, c: list[Any]) -> Call:
        args = c[1] if len(c) > 1 else ()
        return Call(str(c[0]), args, self._span(c[0]))

    head = call

    def entry(self, c: list[Any]) -> Entry:
        return Entry(c[0], c[1], c[0].span)

    def subtasks(self, c: list[Any]) -> tuple[Entry, ...]:
        return tuple(x for x in c if isinstance(x, Entry))

    def schema(self, c: list[Any]) -> Schema:
        _kw, head, entries, post, _dot = c
        return Schema(head, entries, post, head.span)

    def start(self, c: list[Schema]) -> list[Schema]:
        return c


@functools.cache
def _grammar() -> str:
    return resources.files("htnexec").joinpath("schema.lark").read_text(encoding="utf-8")


@functools.cache
def _parser() -> tuple[Lark, _Build]:
    build = _Build()
    lark = Lark(
        _grammar(),
        parser="lalr",
        lexer="contextual",
        start=["start", "call", "condition"],
        transformer=build,
        maybe_placeholders=False,
        cache=False,
    )
    return lark, build


def _describe(expected: set[str] | frozenset[str]) -> str:
    names = sorted({_TERMINALS.get(e, e.lower()) for e in expected})
    if not names:
        return "something else"
    if len(names) == 1:
        return names[0]
    return ", ".join(names[:-1]) + " or " + names[-1]


def _found(err: UnexpectedInput, text: str) -> str:
    if isinstance(err, UnexpectedEOF):
        return "end of file"
    if isinstance(err, UnexpectedToken):
        if err.token.type == "$END":
            return "end of file"
        return repr(str(err.token))
    if isinstance(err, UnexpectedCharacters):
        return repr(text[err.pos_in_stream]) if err.pos_in_stream < len(text) else "end"
    return "something unexpected"


def _line_of(text: str, line: int) -> str | None:
    lines = text.splitlines()
    return lines[line - 1] if 0 < line <= len(lines) else None


@functools.cache
def _example_table() -> dict[tuple[Any, str], str]:
    """(parser state, token type) → message, learned once from SYNTAX_ERRORS."""
    table: dict[tuple[Any, str], str] = {}
    for message, samples in SYNTAX_ERRORS.items():
        for sample in samples:
            err = _raw_error(sample)
            if err is not None:
                table.setdefault(_key(err), message)
    return table


def _key(err: UnexpectedInput) -> tuple[Any, str]:
    tok = getattr(err, "token", None)
    state = getattr(err, "state", None)
    state = getattr(state, "position", state)
    try:
        hash(state)
    except TypeError:
        state = repr(state)
    return (state, getattr(tok, "type", type(err).__name__))


def _raw_error(text: str, start: str = "start") -> UnexpectedInput | None:
    lark, build = _parser()
    build.file = "<example>"
    try:
        lark.parse(text, start=start)
    except UnexpectedInput as e:
        return e
    return None


def _diagnostic(err: UnexpectedInput, text: str, file: str, use_table: bool) -> Diagnostic:
    line = getattr(err, "line", 0) or 0
    column = getattr(err, "column", 0) or 0
    if isinstance(err, UnexpectedToken) and err.token.type == "$END":
        # Point just past the last character rather than at a line that is not there.
        stripped = text.rstrip()
        line = stripped.count("\n") + 1
        column = len(stripped) - (stripped.rfind("\n") + 1) + 1
    found = _found(err, text)
    expected: set[str] = set()
    if isinstance(err, UnexpectedToken):
        expected = set(err.accepts or err.expected)
    elif isinstance(err, UnexpectedCharacters):
        expected = set(err.allowed or ())
    elif isinstance(err, UnexpectedEOF):
        expected = set(err.expected)
    message = f"unexpected {found}; expected {_describe(expected)}"
    hint = None
    if use_table:
        hint = _example_table().get(_key(err))
    if isinstance(err, UnexpectedCharacters):
        ch = text[err.pos_in_stream] if err.pos_in_stream < len(text) else ""
        if ch == "=":
            hint = "use '==' to compare values"
        elif ch == '"':
            hint = "a string must close with '\"' on the same line"
        elif ch == "_" or ch.isdigit():
            hint = "names start with a letter: lower-case for tasks and constants, upper-case for variables"
        elif not hint:
            hint = f"{ch!r} is not part of the language"
    return Diagnostic("error", message, file, line, column, _line_of(text, line), hint)


def _parse(text: str, start: str, file: str, use_table: bool = True) -> Any:
    lark, build = _parser()
    build.file = file
    try:
        return lark.parse(text, start=start)
    except UnexpectedInput as err:
        raise SchemaSyntaxError(_diagnostic(err, text, file, use_table)) from None
    except RecursionError:
        raise SchemaSyntaxError(
            Diagnostic("error", "expression nested too deeply", file, 1, 1, _line_of(text, 1))
        ) from None


def parse_schemata(text: str, file: str = "<string>") -> list[Schema]:
    """Every schema in a file's text; raises :class:`SchemaSyntaxError` with a position."""
    result: list[Schema] = _parse(text, "start", file)
    return result


def parse_condition(text: str, file: str = "<condition>") -> Any:
    """One condition on its own, e.g. for tests or a CLI ``--when`` option."""
    return _parse(text, "condition", file, use_table=False)


def parse_call(text: str) -> Call:
    """A task string like ``store(b1)``; its arguments must be constants."""
    try:
        call: Call = _parse(text.strip(), "call", "<task>", use_table=False)
    except SchemaSyntaxError as e:
        d = e.diagnostics[0]
        raise TaskError(
            f"bad task {text!r}: {d.message} at column {d.column}; "
            "write it like store(b1) or tidy"
        ) from None
    for a in call.args:
        if isinstance(a, Var):
            raise TaskError(
                f"bad task {text!r}: argument {a.name} is a variable; "
                "a task to run takes constants (lower-case names, numbers or strings)"
            )
    return call
