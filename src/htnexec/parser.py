"""Text → syntax tree for ``.schema`` files, with errors a person can act on.

The grammar is ``schema.lark``; lark builds its LALR(1) tables once per process
(on the first parse: importing htnexec does not import lark). Valid text is
parsed by a lean driver over those very tables: a one-regex lexer that picks, per
token, the terminal the current LALR state accepts (what lark's contextual lexer
does), whole calls and references read as one lexeme each, lark's rule shapes
mapped onto the same transformer, and the cyclic garbage collector paused. Text
the driver rejects is handed to lark's own parser, from the last complete schema
before the trouble, so every syntax error is lark's ``UnexpectedInput``, turned
into a message by a table of typical mistakes (:data:`SYNTAX_ERRORS`), the way
lark's grammar loader does it. The driver is five to six times faster than
lark's own parse (docs/benchmarks.md); a differential fuzz test keeps it equal to
lark, tree for tree and position for position.

Imports only the language, the errors and (lazily) lark.
"""

from __future__ import annotations

import dataclasses
import functools
import gc
import json
import re
import threading
from bisect import bisect_right
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from importlib import resources
from itertools import accumulate
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from lark import Lark
    from lark.exceptions import UnexpectedInput

from .errors import Diagnostic, SchemaSyntaxError, TaskError
from .language import (
    And,
    Arith,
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

__all__ = ["MAX_NESTING", "SYNTAX_ERRORS", "parse_call", "parse_condition", "parse_schemata"]

# Typical mistakes → the message a person needs. Each sample must fail in the parser
# state the message describes; tests/htnexec/test_syntax_errors.py walks every row.
SYNTAX_ERRORS: dict[str, list[str]] = {
    "missing '.' at the end of the schema (every schema ends with a full stop)": [
        "schema(a, <>, true)",
        "schema(a, <>, true)\nschema(b, <>, true).",
        "schema(a(X), <>, X.done)\nschema(b, <>, true).",
        "schema(a(X), <>, X.v == 1)\nschema(b, <>, true).",
    ],
    "a schema starts with the word 'schema': schema(head, <subtasks>, postcondition).": [
        "shema(a, <>, true).",
        "schema(a, <>, true).\nshema(b, <>, true).",
        "Schema(a, <>, true).",
        "schema(a, <>, true).\nSchema(b, <>, true).",
        "(a, <>, true).",
        "schema(a, <>, true).\n(b, <>, true).",
    ],
    "a schema has three parts: schema(head, <subtasks>, postcondition)": [
        "schema(a, <>).",
        "schema(a).",
        "schema(a(X), <>).",
        "schema(a, <(b, true)>).",
    ],
    "the parts of a schema are separated by ','": [
        "schema(a <>, true).",
        "schema(a() <>, true).",
        "schema(a(X) <>, true).",
        "schema(a, <> true).",
        "schema(a, <(b, true)> true).",
    ],
    "the subtask list must be written between '<' and '>' (or '⟨' and '⟩')": [
        "schema(a, (b, true), true).",
        "schema(a, [(b, true)], true).",
    ],
    "each subtask is a pair '(subtask, precondition)'": [
        "schema(a, <b>, true).",
        "schema(a, <(b)>, true).",
        "schema(a, <(b(X))>, true).",
        "schema(a, <(b())>, true).",
    ],
    "subtask entries must be separated by ','": [
        "schema(a, <(b, true) (c, true)>, true).",
    ],
    "no ',' after the last subtask: close the list with '>'": [
        "schema(a, <(b, true),>, true).",
        "schema(a, <(b, true),⟩, true).",
    ],
    "a task name starts with a lower-case letter (upper-case names are variables)": [
        "schema(Take(X), <>, true).",
        "schema(a, <(Take(X), true)>, true).",
    ],
    "a condition is missing here (write 'true' for none)": [
        "schema(a, <(b, )>, true).",
        "schema(a, <>, ).",
        "schema(a(X), <>, not).",
        "schema(a(X), <>, X.a and).",
        "schema(a(X), <>, X.a or).",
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
    "one ')' too many": [
        "schema(a(X), <>, X.a)).",
        "schema(a, <>, true)).",
    ],
    "missing ')' before the final '.': the schema's parentheses are not closed": [
        "schema(a, <>, true.",
        "schema(a, <>, false.",
        "schema(a(X), <>, X.v == 1.",
        "schema(a(X), <>, X.v == Y.",
        "schema(a(X), <>, X.done.",
        "schema(a(X), <>, X.done.\nschema(b, <>, true).",
    ],
    "use '==' to compare values (a single '=' is not an operator)": [
        "schema(a(X), <>, X.a = 1).",
        "schema(a(X), <(b, X.a = 1)>, true).",
    ],
    "a string must close with '\"' on the same line": [
        'schema(a(X), <>, X.a == "abc).',
        'schema(a(X), <>, X.a == "abc\n").',
    ],
    "a condition is true, false, a reference like 'Box.taken' or a comparison; "
    "a bare name is none of these": [
        "schema(a(X), <>, X).",
        "schema(a(X), <>, X and X.b).",
        "schema(a, <>, done).",
        "schema(a, <>, done and b.x).",
        "schema(a, <(b, ready)>, true).",
        "schema(a(X), <(b, X)>, true).",
        "schema(a, <>, tru e).",
        "schema(a, <>, 3).",
        "schema(a, <>, \"s\").",
    ],
    "names start with a letter: lower-case for tasks and constants, upper-case for variables": [
        "schema(_a, <>, true).",
        "schema(a(_X), <>, true).",
        "schema(9a, <>, true).",
    ],
}

# Mistakes recognised by the character where lexing stopped, whatever the parser state.
_CHAR_HINTS: dict[str, str] = {
    "=": "use '==' to compare values (a single '=' is not an operator)",
    '"': "a string must close with '\"' on the same line",
    "_": "names start with a letter: lower-case for tasks and constants, upper-case for variables",
}

# Deeper nesting than this is refused as a syntax error: the tree walkers (printer,
# grounding, compiling) recurse once per level, and Python's stack is finite.
MAX_NESTING = 200

_TERMINALS = {
    "SCHEMA": "'schema'",
    "LPAR": "'('",
    "RPAR": "')'",
    "COMMA": "','",
    "DOT": "'.'",
    "LANGLE": "'<' (or '⟨')",
    "RANGLE": "'>' (or '⟩')",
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
    "PLUS": "'+'",
    "MINUS": "'-'",
    "STAR": "'*'",
    "SLASH": "'/'",
    "$END": "the end of the file",
}

_SIMPLE_ESCAPES = frozenset('"\\/bfnrt')
_ESCAPE_RE = re.compile(r"\\(u[0-9A-Fa-f]{4}|u|.)")


_INF = float("inf")
_new_span = tuple.__new__  # Span(...) without the keyword-argument machinery
_new = object.__new__


def _maker(cls: type) -> Callable[..., Any]:
    """A constructor for a frozen AST dataclass that skips its generated __init__.

    A frozen dataclass sets each field through ``object.__setattr__``, which costs
    more than parsing the name it holds; the slot descriptors set them directly.
    Every field is given, in order (no defaults, and these classes have no
    ``__post_init__``). The parser makes millions of nodes: this halves their cost.
    """
    setters = [cls.__dict__[f.name].__set__ for f in dataclasses.fields(cls)]
    if len(setters) == 2:
        a, b = setters

        def make2(x: Any, y: Any) -> Any:
            node = _new(cls)
            a(node, x)
            b(node, y)
            return node

        return make2
    if len(setters) == 3:
        a, b, c = setters

        def make3(x: Any, y: Any, z: Any) -> Any:
            node = _new(cls)
            a(node, x)
            b(node, y)
            c(node, z)
            return node

        return make3
    a, b, c, d = setters

    def make4(w: Any, x: Any, y: Any, z: Any) -> Any:
        node = _new(cls)
        a(node, w)
        b(node, x)
        c(node, y)
        d(node, z)
        return node

    return make4


_Var, _Const, _BoolLit, _Ref = _maker(Var), _maker(Const), _maker(BoolLit), _maker(Ref)
_Compare, _Not, _And, _Or = _maker(Compare), _maker(Not), _maker(And), _maker(Or)
_Call, _Entry, _Schema = _maker(Call), _maker(Entry), _maker(Schema)


class _BadLiteral(Exception):
    """A token that lexes but means nothing (a string with a bad escape)."""

    def __init__(self, tok: Any, message: str, hint: str) -> None:
        super().__init__(message)
        self.tok, self.message, self.hint = tok, message, hint


class _Build:
    """Inline LALR callbacks: tokens in, typed AST out (used by both parse paths).

    A plain class rather than a lark ``Transformer`` (lark only looks its methods up
    by rule name), so that importing htnexec does not import lark.
    """

    file = "<string>"

    def _span(self, tok: Any) -> Span:
        return _new_span(Span, (self.file, tok.line, tok.column, tok.end_line, tok.end_column))

    # terms / operands
    def var(self, c: list[Any]) -> Var:
        return _Var(str(c[0]), self._span(c[0]))

    def name(self, c: list[Any]) -> Const:
        return _Const(str(c[0]), False, self._span(c[0]))

    def number(self, c: list[Any]) -> Const:
        text = str(c[0])
        value: int | float
        try:
            value = int(text)
        except ValueError:  # a fraction or an exponent (or past int's digit limit)
            value = float(text)
            if value in (_INF, -_INF):
                raise _BadLiteral(
                    c[0], f"number {text[:20]}{'...' if len(text) > 20 else ''} is too large",
                    "numbers must fit a 64-bit float (about 1.8e308)",
                ) from None
        return _Const(value, False, self._span(c[0]))

    def string(self, c: list[Any]) -> Const:
        text = str(c[0])
        body = text[1:-1]
        if "\\" not in body:
            return _Const(body, True, self._span(c[0]))
        for m in _ESCAPE_RE.finditer(body):
            if len(m.group(1)) != 5 and m.group(1) not in _SIMPLE_ESCAPES:
                raise _BadLiteral(
                    c[0], f"unknown escape '{m.group(0)}' in a string",
                    "the escapes are \\\" \\\\ \\/ \\b \\f \\n \\r \\t and \\uXXXX (4 hex digits)",
                )
        value = json.loads(text, strict=False)
        try:
            value.encode("utf-8")
        except UnicodeEncodeError:
            raise _BadLiteral(
                c[0], "a \\u escape in this string is half of a surrogate pair",
                "write the character itself, or both halves (\\ud83d\\ude00)",
            ) from None
        return _Const(value, True, self._span(c[0]))

    def boolean(self, c: list[Any]) -> Const:
        return _Const(c[0].type == "TRUE", False, self._span(c[0]))

    def terms(self, c: list[Any]) -> tuple[Any, ...]:
        return tuple(c)

    def attr(self, c: list[Any]) -> str:
        return str(c[0])

    def ref(self, c: list[Any]) -> Ref:
        tok = c[0]
        span = self._span(tok)
        base = _Var(str(tok), span) if tok.type == "VAR" else _Const(str(tok), False, span)
        return _Ref(base, tuple(c[1:]), span)

    # conditions
    eref = ref
    eattr = attr

    def true(self, c: list[Any]) -> BoolLit:
        return _BoolLit(True, self._span(c[0]))

    def false(self, c: list[Any]) -> BoolLit:
        return _BoolLit(False, self._span(c[0]))

    def comparison(self, c: list[Any]) -> Compare:
        left, op, right = c
        return _Compare(str(op), left, right, left.span)

    def negation(self, c: list[Any]) -> Not:
        return _Not(c[1], self._span(c[0]))

    @staticmethod
    def _flat(cls: type, make: Callable[[Any, Any], Any], c: list[Any]) -> Any:
        items: list[Any] = []
        for x in c[::2]:  # operands sit between the operator tokens
            if type(x) is cls:  # a parenthesised ``(a and b)`` inside an ``and``
                items.extend(x.items)
            else:
                items.append(x)
        return make(tuple(items), items[0].span)

    def conjunction(self, c: list[Any]) -> And:
        return self._flat(And, _And, c)  # type: ignore[no-any-return]

    def disjunction(self, c: list[Any]) -> Or:
        return self._flat(Or, _Or, c)  # type: ignore[no-any-return]

    # structure
    def call(self, c: list[Any]) -> Call:
        args = c[1] if len(c) > 1 else ()
        return _Call(str(c[0]), args, self._span(c[0]))

    head = call

    def entry(self, c: list[Any]) -> Entry:
        return _Entry(c[0], c[1], c[0].span, c[2] if len(c) > 2 else None)

    def arith(self, c: list[Any]) -> Arith:
        left, op, right = c
        return Arith(str(op), left, right, self._span(op))

    def minus(self, c: list[Any]) -> Arith:
        op, operand = c
        return Arith("-", Const(0), operand, self._span(op))

    def subtasks(self, c: list[Any]) -> tuple[Entry, ...]:
        return tuple([x for x in c if type(x) is Entry])

    def schema(self, c: list[Any]) -> Schema:
        _kw, head, entries, post, _dot = c
        return _Schema(head, entries, post, head.span)

    def start(self, c: list[Schema]) -> list[Schema]:
        return c


_STARTS = ("start", "call", "condition")
# One lock for the shared transformer (it carries the file name being parsed).
_LOCK = threading.RLock()


@functools.cache
def _grammar() -> str:
    return resources.files("htnexec").joinpath("schema.lark").read_text(encoding="utf-8")


@functools.cache
def _parser() -> tuple[Lark, _Build]:
    from lark import Lark

    build = _Build()
    lark = Lark(
        _grammar(),
        parser="lalr",
        lexer="contextual",
        start=list(_STARTS),
        transformer=build,
        maybe_placeholders=False,
        cache=False,
    )
    return lark, build


# ---------------------------------------------------------------- the fast driver

# One regex for every token, skipping the blanks and comments before it; a word or
# an operator may stand for several terminals, and the LALR state decides which
# (keywords first, as lark's priorities say).
#
# Two lexemes are bigger than lark's tokens, because they are most of a task file:
# a call written in one piece, ``take(Box, b1)`` (not one named like a keyword:
# ``not(true)`` is a negation), and a reference, ``Box.pose.z``. Where the state can
# start one, the driver shifts the Call or Ref that lark's reductions would make of
# the same small tokens and goes on from the goto state; anywhere else they are an
# error that lark's parser reports. The one valid text the driver hands to lark is
# a comment inside a reference (``Box. % x``), which breaks it into small tokens.
# (Fusing more, whole subtasks or schema openings, was measured: no faster.)
#
# A number before an operator, so that '.5' is a number (a '.' that ends a schema
# or starts an attribute is never followed by a digit). Possessive blanks: a comment
# is never given back to be read as tokens ('%0' is no number).
_SKIP = r"(?:[ \t\f\r\n]++|[%#][^\n]*+)*+"
_IDENT = r"[A-Za-z][A-Za-z0-9_]*"
_ARGS = rf"\((?:[ \t]*{_IDENT}(?:[ \t]*,[ \t]*{_IDENT})*)?[ \t]*\)"
_B = r"[ \t\f\r\n]*"  # blanks inside a reference (no comments)
_TOKEN_RE = re.compile(
    _SKIP
    + rf"""(?:
     (?P<call>(?!(?:and|or|not|true|false|schema)\()[a-z][A-Za-z0-9_]*{_ARGS})
    |(?P<word>{_IDENT}(?:{_B}\.{_B}{_IDENT})*)
    |(?P<number>[+-]?(?:\d+(?:\.\d+)?|\.\d+)(?:[eE][+-]?\d+)?)
    |(?P<op>==|!=|<=|>=|&&|\|\||[(),.<>&|!∧∨¬⟨⟩+\-*/])
    |(?P<string>"(?:\\.|[^"\\\n])*")
    )""",
    re.VERBOSE,
)
_TRAILER_RE = re.compile(_SKIP + r"\Z")
_PLUS_ONE = (1).__add__  # a line's length, with its "\n"
_IDENT_RE = re.compile(_IDENT)
_KEYWORDS = {
    kw: (kw.upper(), "NAME") for kw in ("schema", "and", "or", "not", "true", "false")
}
_OPERATORS: dict[str, tuple[str, ...]] = {
    "==": ("COMPARE",), "!=": ("COMPARE",), "<=": ("COMPARE",), ">=": ("COMPARE",),
    "<": ("COMPARE", "LANGLE"), ">": ("COMPARE", "RANGLE"), "⟨": ("LANGLE",), "⟩": ("RANGLE",),
    "(": ("LPAR",), ")": ("RPAR",), ",": ("COMMA",), ".": ("DOT",),
    "&": ("AND",), "&&": ("AND",), "∧": ("AND",),
    "|": ("OR",), "||": ("OR",), "∨": ("OR",),
    "!": ("NOT",), "¬": ("NOT",),
    "+": ("PLUS",), "-": ("MINUS",), "*": ("STAR",), "/": ("SLASH",),
}


_ARITH_TERMS = frozenset({"PLUS", "MINUS", "STAR", "SLASH"})


class _Tok:
    """What lark's ``Token`` offers the transformer, at a fraction of its cost.

    Only the terminals whose text or position the transformer uses (VAR, NAME,
    NUMBER, STRING, TRUE, FALSE, NOT, COMPARE and the arithmetic operators) shift as
    tokens; the rest as None.
    """

    __slots__ = ("column", "end_column", "end_line", "line", "type", "value")

    def __init__(self, type_: str, value: str, line: int, column: int) -> None:
        self.type = type_
        self.value = value
        self.line = self.end_line = line
        self.column = column
        self.end_column = column + len(value)

    def __str__(self) -> str:
        return self.value


class _Reject(Exception):
    """The driver met something it does not accept; lark's parser takes over."""

    def __init__(self, cut: int) -> None:
        self.cut = cut  # where lark may start re-parsing without changing its verdict


class _Tables:
    """lark's LALR tables, re-indexed for the driver.

    Each state is a dict terminal-or-rule-name → the next state's dict (a shift or a
    goto) or a reduction ``(size, rule name, handler)``; a ``None`` handler keeps the
    one value on top of the stack (lark's ``?rule`` with one child).
    """

    __slots__ = ("end", "start", "units")

    def __init__(self, start: dict[str, Any], end: dict[str, Any]) -> None:
        self.start, self.end = start, end
        # (below, top, token) → the top state after a chain of one-child reductions.
        self.units: dict[tuple[int, int, str], dict[str, Any]] = {}


def _handler(rule: Any, build: _Build) -> Callable[[list[Any]], Any] | None:
    """The reduction of one rule, as lark's parse-tree builder would do it."""
    keep = [
        (i, not sym.is_term and sym.name.startswith("_"))
        for i, sym in enumerate(rule.expansion)
        if not (sym.is_term and sym.filter_out)
    ]
    name = rule.alias or rule.origin.name
    fn = None if name.startswith("_") else getattr(build, name, None)
    expand1 = rule.options.expand1 and not rule.alias
    size = len(rule.expansion)
    spliced = any(e for _, e in keep)
    if expand1 and len(keep) == 1 and not spliced:
        if size == 1:
            return None
        j = keep[0][0]
        return lambda kids: kids[j]
    if fn is None and not name.startswith("_"):
        raise LookupError(f"no transformer method for rule {name}")
    if not spliced:
        idx = [i for i, _ in keep]
        if fn is None:  # the first round of an inlined repetition: a plain list
            return lambda kids: [kids[i] for i in idx]
        if len(keep) == size:
            return fn  # type: ignore[no-any-return]
        return lambda kids: fn([kids[i] for i in idx])

    if fn is None and keep[0] == (0, True) and not any(e for _, e in keep[1:]):
        # Another round of an inlined repetition, ``__x: __x "," item``: grow the list.
        more = [i for i, _ in keep[1:]]
        if len(more) == 1:
            (j,) = more

            def grow(kids: list[Any]) -> Any:
                out = kids[0]
                out.append(kids[j])
                return out

            return grow

        def grow_many(kids: list[Any]) -> Any:
            out = kids[0]
            out.extend([kids[i] for i in more])
            return out

        return grow_many

    def reduce(kids: list[Any]) -> Any:
        out: list[Any] | None = None
        for i, expand in keep:
            if expand:
                if out is None:
                    out = kids[i]  # left recursion: grow the list in place
                else:
                    out.extend(kids[i])
            elif out is None:
                out = [kids[i]]
            else:
                out.append(kids[i])
        if out is None:
            out = []
        if expand1 and len(out) == 1:
            return out[0]
        return out if fn is None else fn(out)

    return reduce


@functools.cache
def _tables() -> dict[str, _Tables] | None:
    """The driver's tables for every start symbol, or None if lark's internals differ."""
    lark, build = _parser()
    try:
        from lark.parsers.lalr_analysis import Shift

        table = lark.parser.parser.parser.parse_table
        handlers = {rule: _handler(rule, build) for rule in lark.rules}
        states: dict[Any, dict[str, Any]] = {s: {} for s in table.states}
        for s, actions in table.states.items():
            row = states[s]
            for term, (action, arg) in actions.items():
                if action is Shift:
                    row[str(term)] = states[arg]
                else:
                    row[str(term)] = (len(arg.expansion), str(arg.origin.name), handlers[arg])
        # Each operator's text → the terminal it is in that state (the lexer's choice)
        # and that terminal's action there.
        for row in states.values():
            for op, cands in _OPERATORS.items():
                term = next((t for t in cands if t in row), None)
                if term is not None:
                    row[op] = (term, row[term])
        return {
            start: _Tables(states[table.start_states[start]], states[table.end_states[start]])
            for start in _STARTS
        }
    except Exception:  # an unknown lark version: lark's own parser does all the work
        return None


def _term(word: str, span: Span) -> Var | Const:
    """``Var(word, span)`` or ``Const(word, False, span)``, as the parser makes them."""
    return _Var(word, span) if word < "a" else _Const(word, False, span)  # type: ignore[no-any-return]


def _call(text: str, start: int, end: int, line_starts: list[int], file: str) -> Call:
    """The Call that lark's reductions make of ``name(Arg, arg)`` (on one line)."""
    line = bisect_right(line_starts, start)
    offset = line_starts[line - 1] - 1
    open_at = text.index("(", start)
    args = []
    for w in _IDENT_RE.finditer(text, open_at, end):
        a, b = w.span()
        args.append(_term(w.group(), _new_span(Span, (file, line, a - offset, line, b - offset))))
    span = _new_span(Span, (file, line, start - offset, line, open_at - offset))
    return _Call(text[start:open_at], tuple(args), span)  # type: ignore[no-any-return]


def _ref(value: str, pos: int, line_starts: list[int], file: str) -> Ref:
    """The Ref that lark's reductions make of ``Box.pose.z`` (maybe with blanks)."""
    path = value.split(".")
    if " " in value or "\n" in value or "\t" in value or "\r" in value or "\f" in value:
        path = [part.strip() for part in path]
    base = path.pop(0)
    line = bisect_right(line_starts, pos)
    column = pos - line_starts[line - 1] + 1
    span = _new_span(Span, (file, line, column, line, column + len(base)))
    return _Ref(_term(base, span), tuple(path), span)  # type: ignore[no-any-return]


def _drive(text: str, tables: _Tables, file: str) -> Any:
    """Parse valid text fast; raise :class:`_Reject` on anything else."""
    stack: list[dict[str, Any]] = [tables.start]
    values: list[Any] = []
    push_state, push_value = stack.append, values.append
    # Line numbers only for the tokens that keep a position: bisect the line starts.
    line_starts = list(accumulate(map(_PLUS_ONE, map(len, text.split("\n"))), initial=0))
    schema_starts = [0, 0]  # the last two 'schema' keywords: where lark can resume
    keywords, units = _KEYWORDS, tables.units
    m = None
    scanner = _TOKEN_RE.scanner(text)
    for m in iter(scanner.match, None):
        kind = m.lastgroup
        acts = stack[-1]
        if kind == "op":  # its text is a key of each state that takes it
            value = m.group(kind)
            known = acts.get(value)
            if known is None:
                raise _Reject(schema_starts[0])
            term, act = known
            if term == "COMPARE" or term == "NOT" or term in _ARITH_TERMS:
                pos = m.start(kind)
                line = bisect_right(line_starts, pos)
                tok = _Tok(term, value, line, pos - line_starts[line - 1] + 1)
            elif act.__class__ is dict:  # punctuation that shifts at once: most of it
                push_state(act)
                push_value(None)
                continue
            else:
                tok = None
        elif kind == "word":
            value = m.group(kind)
            if "." in value:  # a reference: Box.taken, cell.t2.free
                goto = acts.get("ref") or acts.get("eref")
                base = value[:value.index(".")].strip()
                kw = keywords.get(base)
                if goto is None or (kw is not None and kw[0] in acts):
                    raise _Reject(schema_starts[0])
                push_state(goto)
                push_value(_ref(value, m.start(kind), line_starts, file))
                continue
            cands = keywords.get(value)
            if cands is None:
                term = "VAR" if value < "a" else "NAME"
                if term not in acts:
                    raise _Reject(schema_starts[0])
            else:
                for term in cands:
                    if term in acts:
                        break
                else:
                    raise _Reject(schema_starts[0])
                if term == "SCHEMA":
                    schema_starts[0], schema_starts[1] = schema_starts[1], m.start(kind)
            if term == "SCHEMA" or term == "AND" or term == "OR":
                tok = None
            else:
                pos = m.start(kind)
                line = bisect_right(line_starts, pos)
                tok = _Tok(term, value, line, pos - line_starts[line - 1] + 1)
        elif kind == "call":  # take(Box), put(Box, shelf)
            goto = acts.get("call") or acts.get("head")
            if goto is None:  # a call where none can be: an error
                raise _Reject(schema_starts[0])
            push_state(goto)
            push_value(_call(text, *m.span(kind), line_starts, file))
            continue
        else:
            term = "NUMBER" if kind == "number" else "STRING"
            if term not in acts:
                raise _Reject(schema_starts[0])
            value = m.group(kind)  # type: ignore[arg-type]
            pos = m.start(kind)  # type: ignore[arg-type]
            line = bisect_right(line_starts, pos)
            tok = _Tok(term, value, line, pos - line_starts[line - 1] + 1)
        while True:
            act = acts.get(term)
            if act is None:  # a reduction led where the token is an error after all
                raise _Reject(schema_starts[0])
            if act.__class__ is dict:
                push_state(act)
                push_value(tok)
                break
            size, origin, fn = act
            if fn is None:
                # A chain of one-child reductions (atom → negation → conjunction ...)
                # replaces only the top state, and where it ends depends on nothing but
                # the state below, the top state and the token: remember it.
                below = stack[-2]
                key = (id(below), id(acts), term)
                top = units.get(key)
                if top is None:
                    top = below[origin]
                    nxt = top.get(term)
                    while nxt.__class__ is tuple and nxt[2] is None:
                        top = below[nxt[1]]
                        nxt = top.get(term)
                    units[key] = top
                stack[-1] = acts = top
                continue
            if size:
                kids = values[-size:]
                del stack[-size:]
                del values[-size:]
                push_value(fn(kids))
            else:
                push_value(fn([]))
            push_state(stack[-1][origin])
            # Every deep nest (parentheses, nots) ends in reductions: check here, not on
            # each token.
            if len(stack) > MAX_NESTING:
                _too_deep(text, file, m.start(kind), line_starts)  # type: ignore[arg-type]
            acts = stack[-1]
    last_end = 0 if m is None else m.end()
    if len(stack) > MAX_NESTING:  # say so before the reductions at the end build it
        _too_deep(text, file, last_end, line_starts)
    if (last_end != len(text) and not _TRAILER_RE.match(text, last_end)) or not _finish(
        stack, values, tables.end
    ):
        raise _Reject(schema_starts[0])
    return values[-1]


def _too_deep(text: str, file: str, pos: int, line_starts: list[int]) -> None:
    line = bisect_right(line_starts, pos)
    raise SchemaSyntaxError(Diagnostic(
        "error", f"too deeply nested (more than {MAX_NESTING} levels)", file,
        line, pos - line_starts[line - 1] + 1, _line_of(text, line),
        "split the condition, or write it with fewer parentheses",
    ))


def _finish(stack: list[dict[str, Any]], values: list[Any], end: dict[str, Any]) -> bool:
    """Feed the end of input: reduce until the start symbol is complete."""
    acts = stack[-1]
    while True:
        act = acts.get("$END")
        if act is None or act.__class__ is dict:
            return False
        size, origin, fn = act
        if fn is None:
            del stack[-1]
        elif size:
            kids = values[-size:]
            del stack[-size:]
            del values[-size:]
            values.append(fn(kids))
        else:
            values.append(fn([]))
        stack.append(stack[-1][origin])
        if stack[-1] is end:
            return True
        acts = stack[-1]


# ---------------------------------------------------------------- errors


def _describe(expected: set[str] | frozenset[str]) -> str:
    names = sorted({_TERMINALS.get(e, e.lower()) for e in expected})
    if not names:
        return "something else"
    if len(names) == 1:
        return names[0]
    return ", ".join(names[:-1]) + " or " + names[-1]


def _found(err: UnexpectedInput, text: str) -> str:
    from lark.exceptions import UnexpectedCharacters, UnexpectedEOF, UnexpectedToken

    if isinstance(err, UnexpectedToken):
        if err.token.type == "$END":
            return "end of file"
        return repr(str(err.token))
    if isinstance(err, UnexpectedCharacters):
        return repr(text[err.pos_in_stream]) if err.pos_in_stream < len(text) else "end of file"
    return "end of file" if isinstance(err, UnexpectedEOF) else "something unexpected"


def _line_of(text: str, line: int) -> str | None:
    """Line ``line`` (1-based) as lark counts lines: only ``\\n`` ends one."""
    if line < 1:
        return None
    start = 0
    for _ in range(line - 1):
        start = text.find("\n", start) + 1
        if start == 0:
            return None
    end = text.find("\n", start)
    return text[start:] if end < 0 else text[start:end]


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
    from lark.exceptions import UnexpectedCharacters

    tok = getattr(err, "token", None)
    state = getattr(err, "state", None)
    state = getattr(state, "position", state)
    try:
        hash(state)
    except TypeError:
        state = repr(state)
    if isinstance(err, UnexpectedCharacters):  # which character matters, not just where
        return (state, "char " + str(getattr(err, "char", "")))
    return (state, getattr(tok, "type", type(err).__name__))


def _raw_error(text: str, start: str = "start") -> UnexpectedInput | None:
    """The error lark's own parser reports for a text, if any."""
    from lark.exceptions import UnexpectedInput

    lark, build = _parser()
    with _LOCK:
        build.file = "<example>"
        try:
            lark.parse(text, start=start)
        except UnexpectedInput as e:
            return e
        except _BadLiteral:
            return None
    return None


def _diagnostic(
    err: UnexpectedInput, text: str, file: str, use_table: bool, parsed: str | None = None
) -> Diagnostic:
    """A person's message for lark's error in ``text`` (``parsed``: what lark read,
    the same text with a blanked beginning, so that offsets into it differ)."""
    from lark.exceptions import UnexpectedCharacters, UnexpectedEOF, UnexpectedToken

    parsed = text if parsed is None else parsed
    line = getattr(err, "line", 0) or 0
    column = getattr(err, "column", 0) or 0
    if isinstance(err, UnexpectedToken) and err.token.type == "$END":
        # Point just past the last token rather than at a place that is not there.
        end_line = getattr(err.token, "end_line", None)
        end_column = getattr(err.token, "end_column", None)
        if end_line and end_column and text.strip():
            line, column = end_line, end_column
        else:
            stripped = text.rstrip()
            line = stripped.count("\n") + 1
            column = len(stripped) - (stripped.rfind("\n") + 1) + 1
    line, column = max(line, 1), max(column, 1)
    found = _found(err, parsed)
    expected: set[str] = set()
    if isinstance(err, UnexpectedToken):
        expected = set(err.accepts or err.expected)
    elif isinstance(err, UnexpectedCharacters):
        expected = set(err.allowed or ())
    elif isinstance(err, UnexpectedEOF):
        expected = set(err.expected)
    message = f"unexpected {found}; expected {_describe(expected)}"
    hint = _example_table().get(_key(err)) if use_table else None
    if isinstance(err, UnexpectedCharacters):
        ch = parsed[err.pos_in_stream] if err.pos_in_stream < len(parsed) else ""
        if ch in _CHAR_HINTS:
            hint = _CHAR_HINTS[ch]
        elif ch.isdigit():
            hint = _CHAR_HINTS["_"]
        elif not hint:
            hint = f"{ch!r} is not part of the language"
    return Diagnostic("error", message, file, line, column, _line_of(text, line), hint)


@contextmanager
def _no_gc() -> Iterator[None]:
    """Pause the cyclic collector: a parse allocates many small objects and no cycles.

    What a parse makes lives as long as its repository, so on the way out it goes
    straight to the oldest generation (``freeze`` + ``unfreeze``, both O(1)) instead
    of being walked, all of it, by the next young-generation collection; a process
    that froze objects itself (before forking, say) keeps them frozen.
    """
    enabled = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if enabled:
            if gc.get_freeze_count() == 0:
                gc.freeze()
                gc.unfreeze()
            gc.enable()


def _check_depth(result: Any, text: str, file: str) -> None:
    """Refuse what lark accepted but is nested deeper than MAX_NESTING (no recursion)."""
    stack: list[tuple[Any, int]] = [(result, 0)]
    while stack:
        node, depth = stack.pop()
        t = type(node)
        if t is list or t is tuple:
            stack.extend((x, depth) for x in node)
        elif t is Schema:
            stack.extend(((node.post, 0), *((e.pre, 0) for e in node.entries)))
        elif t is Not or t is And or t is Or:
            if depth >= MAX_NESTING // 2:
                span = node.span
                raise SchemaSyntaxError(Diagnostic(
                    "error", f"too deeply nested (more than {MAX_NESTING} levels)", file,
                    span.line, span.column, _line_of(text, span.line),
                    "split the condition, or write it with fewer parentheses",
                ))
            kids = (node.operand,) if t is Not else node.items
            stack.extend((k, depth + 1) for k in kids)


def _lark_parse(text: str, start: str, file: str) -> Any:
    lark, build = _parser()
    build.file = file
    return lark.parse(text, start=start)


def _blank_before(text: str, cut: int) -> str:
    """``text`` with everything before ``cut`` blanked, keeping every position."""
    if cut <= 0:
        return text
    head = text[:cut]
    newlines = head.count("\n")
    return "\n" * newlines + " " * (cut - (head.rfind("\n") + 1)) + text[cut:]


def _parse(text: str, start: str, file: str, use_table: bool = True) -> Any:
    from lark.exceptions import UnexpectedInput

    with _LOCK, _no_gc():
        _parser()[1].file = file
        try:
            tables = _tables()
            if tables is not None:
                try:
                    return _drive(text, tables[start], file)
                except _Reject as r:
                    cut = r.cut
            else:
                cut = 0
            # lark's parser decides, from the last complete schema before the trouble
            # on (the error it finds there is the one it would find from the start).
            parsed = _blank_before(text, cut)
            try:
                if parsed is not text:
                    _lark_parse(parsed, start, file)
                    parsed = text  # lark accepts it: then it must see the whole text
                result = _lark_parse(text, start, file)
                _check_depth(result, text, file)
                return result
            except UnexpectedInput as err:
                raise SchemaSyntaxError(_diagnostic(err, text, file, use_table, parsed)) from None
        except _BadLiteral as bad:
            tok = bad.tok
            raise SchemaSyntaxError(Diagnostic(
                "error", bad.message, file, tok.line, tok.column, _line_of(text, tok.line),
                bad.hint,
            )) from None


def parse_schemata(text: str, file: str = "<string>") -> list[Schema]:
    """Every schema in a file's text; raises :class:`SchemaSyntaxError` with a position.

    >>> [str(s.head) for s in parse_schemata("schema(tidy, <>, true). schema(a(X), <>, X.ok).")]
    ['tidy', 'a(X)']
    """
    result: list[Schema] = _parse(text, "start", file)
    return result


def parse_condition(text: str, file: str = "<condition>") -> Any:
    """One condition on its own, e.g. for tests or a CLI ``--when`` option.

    >>> from htnexec.language import format_condition
    >>> format_condition(parse_condition("(Box.taken ∧ ¬Box.known) | Box.v >= 2"))
    'Box.taken and not Box.known or Box.v >= 2'
    """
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
