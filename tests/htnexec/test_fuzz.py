"""Fuzzing the language: whatever the text, only htnexec's own errors come out.

10,200 cases in a few seconds: random text, mutations (characters and tokens
inserted, deleted, replaced) of valid files and conditions, and random token soups. Every case
also checks the fast LALR driver against lark's own parser on the same tables,
and that whatever parses prints and parses back to the same trees.
"""

from __future__ import annotations

import dataclasses
import random
import re
from pathlib import Path

from hypothesis import given, settings
from hypothesis import strategies as st
from lark.exceptions import UnexpectedInput

from htnexec import parser
from htnexec.cli import main
from htnexec.errors import HtnError, SchemaSyntaxError, TaskError
from htnexec.language import format_schemata
from htnexec.parser import parse_call, parse_condition, parse_schemata
from htnexec.repository import Repository

TASKS = Path(__file__).resolve().parents[2] / "tasks"

SNIPPETS = [
    "schema(tidy, ⟨(sweep, ¬cell.clean ∨ cell.dust >= -1.5e3)⟩, cell.clean).\n"
    "schema(sweep(), <>, cell.clean).\n",
    '# every operand\nschema(put(Box, To), <\n  (go(Box, To, 3, "fast \\"now\\"", shelf), '
    "Box.w <= 2.5 && !(Box.x != To) || Box.y == true)\n>, Box.at.z > .5).\n"
    "schema(go(A, B, N, S, C), <>, A.at == B).\n",
    "schema(a(X), <(b(X), X.p.q.r == Y.s)>, X.done). % unbound Y\nschema(b(Z), <>, Z.ok).\n",
    "schema(loop(X), <(loop(X), true), (loop(X), not X.done)>, X.done).\n",
]
CORPUS = [*(f.read_text(encoding="utf-8") for f in sorted(TASKS.glob("*.schema"))), *SNIPPETS]
# Mutations start from one or two whole schemata (with their comments): small texts
# keep each case quick, and most mutants of a whole schema are near misses.
PIECES = [p for text in CORPUS for p in re.split(r"(?m)^(?=\S*schema\()", text) if p.strip()]
CONDITIONS = [
    "Box.taken and not Box.known", "(a.x ∨ ¬a.y) ∧ a.z", "X.v >= -1.5e3 or X.t == \"s\"",
    "not (X.a || X.b) && X.p.q != Y", "X.sealed == true", "((X.a))",
]

ALPHABET = (
    "schema()<>⟨⟩,.%#\n\t \"\\'=!&|¬∧∨<>-+.0123456789eEaAbBXYZ_truefalsnotr"
    "\x00\x0b\r\u2028€≠é"
)
TOKENS = [
    "schema", "(", ")", ",", ".", "<", ">", "⟨", "⟩", "<>", "and", "or", "not", "∧", "∨", "¬",
    "&", "&&", "|", "||", "!", "==", "!=", "<=", ">=", "=", "true", "false", "X", "Box", "b1",
    "take", "X.taken", "b1.pose.z", "3", "-2.5", "1e999", ".5", '"s"', '"\\q"', '"\\u12"',
    '"open', "%c\n", "#c\n", "\n", " ", "_x", "9a", "(" * 30, "not " * 30, "Take",
]
WORD = re.compile(r"[A-Za-z0-9_]+|\s+|.", re.S)


def deep(x):
    if dataclasses.is_dataclass(x):
        return (type(x).__name__, *(deep(getattr(x, f.name)) for f in dataclasses.fields(x)))
    if isinstance(x, list | tuple) and not hasattr(x, "_fields"):
        return tuple(deep(i) for i in x)
    return x


def outcome(fn, *args):
    """("ok", value) or ("error", exception); anything else escapes and fails the test."""
    try:
        return ("ok", fn(*args))
    except (UnexpectedInput, parser._BadLiteral, parser._Reject, SchemaSyntaxError) as e:
        return ("error", e)


def check_text(text: str, start: str = "start") -> None:
    # 1. The public function: a result or a SchemaSyntaxError with a position.
    try:
        result = parse_schemata(text, "fuzz.schema") if start == "start" else parse_condition(text)
    except SchemaSyntaxError as e:
        result = None
        for d in e.diagnostics:
            assert d.line >= 1 and d.column >= 1, (text, d)
            assert d.format()
    # 2. The fast driver and lark's parser agree, position for position. (When the
    #    public function failed, lark's parser has already said no: the driver must too.)
    tables = parser._tables()[start]
    with parser._LOCK:
        parser._parser()[1].file = "f"
        fast = outcome(parser._drive, text, tables, "f")
        if result is None:
            assert fast[0] == "error", text
            return
        slow = outcome(parser._lark_parse, text, start, "f")
    assert slow[0] == "ok", (text, slow)
    if fast[0] == "error":
        # The one valid text the driver leaves to lark: a comment inside a reference.
        assert "%" in text or "#" in text, (text, fast)
    else:
        assert deep(fast[1]) == deep(slow[1]), text
    # 3. What parses prints canonically and parses back to the same trees; and a
    #    repository made of it reports only diagnostics, with positions.
    if start == "start":
        printed = format_schemata(result) if result else ""
        assert parse_schemata(printed) == result, text
        for d in Repository._from_sources({"fuzz.schema": text}).diagnostics:
            assert d.line >= 1 and d.column >= 1 and d.format()


def mutate(rnd: random.Random, text: str, times: int) -> str:
    for _ in range(times):
        kind = rnd.randrange(6)
        if kind < 3:  # characters
            i = rnd.randrange(len(text) + 1)
            ch = rnd.choice(ALPHABET)
            if kind == 0:
                text = text[:i] + ch + text[i:]
            elif kind == 1:
                text = text[:i] + text[i + 1:]
            else:
                text = text[:i] + ch + text[i + 1:]
        else:  # tokens
            toks = WORD.findall(text)
            if not toks:
                toks = [""]
            i = rnd.randrange(len(toks))
            if kind == 3:
                del toks[i]
            elif kind == 4:
                toks.insert(i, rnd.choice(TOKENS + toks))
            else:
                toks[i] = rnd.choice(TOKENS)
            text = "".join(toks)
    return text


SETTINGS = {"deadline": None, "derandomize": True, "database": None}


@settings(max_examples=1200, **SETTINGS)
@given(st.text(alphabet=ALPHABET, max_size=60))
def test_random_text(text):  # 1,200 cases
    check_text(text)
    check_text(text, "condition")
    try:
        parse_call(text)
    except TaskError:
        pass


# Hypothesis drives the seeds; each example runs a small batch of cases, since the
# engine's own cost per example is about that of a parse.


@settings(max_examples=900, **SETTINGS)
@given(st.integers(0, 2**32 - 1))
def test_mutated_files(seed):  # 4,500 cases
    rnd = random.Random(seed)
    for _ in range(5):
        i = rnd.randrange(len(PIECES))
        text = "".join(PIECES[i:i + rnd.choice((1, 1, 2))])
        check_text(mutate(rnd, text, rnd.randint(1, 4)))


@settings(max_examples=500, **SETTINGS)
@given(st.integers(0, 2**32 - 1))
def test_token_soup(seed):  # 2,500 cases
    rnd = random.Random(seed)
    for _ in range(5):
        toks = [rnd.choice(TOKENS) for _ in range(rnd.randint(1, 30))]
        if rnd.random() < 0.5:  # a well-formed opening reaches deeper parser states
            toks = ["schema", "(", "a", "(", "X", ")", ",", "<", *toks]
        check_text("".join(t + rnd.choice(["", " ", "\n"]) for t in toks))


@settings(max_examples=250, **SETTINGS)
@given(st.integers(0, 2**32 - 1))
def test_mutated_conditions(seed):  # 1,000 cases
    rnd = random.Random(seed)
    for _ in range(4):
        check_text(mutate(rnd, rnd.choice(CONDITIONS), rnd.randint(1, 3)), "condition")


@settings(max_examples=250, **SETTINGS)
@given(st.integers(0, 2**32 - 1))
def test_mutated_task_strings(seed):  # 1,000 cases
    rnd = random.Random(seed)
    for _ in range(4):
        text = mutate(rnd, rnd.choice(["store(b1)", "tidy", 'put(b1, 3, "x y")', "go()"]),
                      rnd.randint(1, 3))
        try:
            call = parse_call(text)
        except TaskError as e:
            assert str(e).startswith("bad task ")
        else:
            assert call.name and not any(isinstance(a, parser.Var) for a in call.args)


def test_htnexec_check_on_bad_files_prints_diagnostics_not_tracebacks(tmp_path, capsys):
    rnd = random.Random(7)
    bad = [
        "schema(a, <>, true)",
        'schema(a, <>, b.x == "\\q").',
        "schema(a(X), <(b, X.v = 1)>, true).",
        "\x00\x01",
        "schema(" + "(" * 3000,
        "schema(a, <>, " + "not " * 3000 + "b.x).",
        "schema(a, <(b, true)>, c.x).",
        *(mutate(rnd, CORPUS[0], 3) for _ in range(12)),
    ]
    for i, text in enumerate(bad):
        f = tmp_path / f"bad{i}.schema"
        f.write_text(text, encoding="utf-8")
        code = main(["check", str(f)])
        out = capsys.readouterr()
        assert "Traceback" not in out.err and "Traceback" not in out.out
        assert code in (0, 1)
        if code == 1:
            assert re.search(rf"^{re.escape(str(f))}:\d+:\d+: error: ", out.err, re.M), out.err
        code = main(["show", str(f), "--task", "store(b1)"])
        out = capsys.readouterr()
        assert "Traceback" not in out.err and code == 1
    (tmp_path / "latin1.schema").write_bytes(b"% caf\xe9\n")
    assert main(["check", str(tmp_path / "latin1.schema")]) == 1
    assert "not UTF-8" in capsys.readouterr().err


def test_errors_are_htnexec_errors():
    assert issubclass(SchemaSyntaxError, HtnError) and issubclass(TaskError, HtnError)
