"""Every syntax form of the schema language (docs/language.md), parsed into the typed AST."""

from __future__ import annotations

import dataclasses
import re
import threading

import pytest
from lark.exceptions import UnexpectedInput

from htnexec import parser
from htnexec.errors import SchemaSyntaxError, TaskError
from htnexec.language import (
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
    Var,
)
from htnexec.parser import parse_call, parse_condition, parse_schemata


def cond(text: str):
    return parse_condition(text)


def ref(base: str, *path: str) -> Ref:
    b = Var(base) if base[0].isupper() else Const(base)
    return Ref(b, path)


def one(text: str) -> Schema:
    (s,) = parse_schemata(text)
    return s


def deep(x):
    """A value with every span in it, to compare two parses position for position."""
    if dataclasses.is_dataclass(x):
        fields = tuple(deep(getattr(x, f.name)) for f in dataclasses.fields(x))
        return (type(x).__name__, *fields)
    if isinstance(x, list | tuple) and not hasattr(x, "_fields"):
        return tuple(deep(i) for i in x)
    return x


def lark_only(text: str, start: str = "start"):
    """lark's own LALR parser with the same transformer (no fast driver)."""
    with parser._LOCK:
        return parser._lark_parse(text, start, "<string>")


# ---------------------------------------------------------------- the paper's file


def test_store_file_parses_into_twelve_schemata(tasks_dir):
    schemata = parse_schemata((tasks_dir / "store.schema").read_text(), "store.schema")
    assert [s.name for s in schemata][:5] == ["store", "take", "check", "query", "leave"]
    assert len(schemata) == 12
    store = schemata[0]
    # store(Box) is abstract with four subtasks; the first is unconditional.
    assert store.head == Call("store", (Var("Box"),))
    assert store.kind == "abstract" and store.params == ("Box",)
    assert store.entries[0] == Entry(Call("take", (Var("Box"),)), BoolLit(True))
    assert store.entries[1].pre == And((ref("Box", "taken"), Not(ref("Box", "known"))))
    assert store.post == ref("Box", "stored")
    # kr60_grasp(Box) is concrete: an empty subtask list.
    grasp = next(s for s in schemata if s.name == "kr60_grasp")
    assert grasp.concrete and grasp.kind == "concrete" and grasp.entries == ()


def test_positions_survive_into_the_ast(tasks_dir):
    store = parse_schemata((tasks_dir / "store.schema").read_text(), "store.schema")[0]
    assert (store.span.file, store.span.line, store.span.column) == ("store.schema", 5, 8)
    check = store.entries[1]
    assert (check.call.span.line, check.call.span.column) == (7, 6)
    taken = check.pre.items[0]
    assert (taken.span.line, taken.span.column) == (7, 18)


# ---------------------------------------------------------------- operators


@pytest.mark.parametrize(
    ("ascii_text", "synonym"),
    [
        ("X.a and X.b", "X.a ∧ X.b"),
        ("X.a and X.b", "X.a & X.b"),
        ("X.a and X.b", "X.a && X.b"),
        ("X.a or X.b", "X.a ∨ X.b"),
        ("X.a or X.b", "X.a | X.b"),
        ("X.a or X.b", "X.a || X.b"),
        ("not X.a", "¬X.a"),
        ("not X.a", "!X.a"),
        ("not X.a", "! X.a"),
        ("not (X.a and X.b)", "¬(X.a∧X.b)"),
        ("X.a and not X.b or X.c", "X.a ∧ ¬X.b ∨ X.c"),
        ("X.a and not X.b or X.c", "X.a&!X.b|X.c"),
    ],
)
def test_unicode_and_symbol_operators_are_synonyms(ascii_text, synonym):
    assert cond(ascii_text) == cond(synonym)


def test_operator_words_need_a_word_boundary():
    # 'android', 'order', 'notable' are names, not operators.
    assert cond("android.x or order.y and notable.z") == Or(
        (ref("android", "x"), And((ref("order", "y"), ref("notable", "z"))))
    )
    assert cond("truex.y") == ref("truex", "y")


def test_angle_brackets_ascii_and_unicode_give_the_same_schema():
    ascii_form = one("schema(a(X), <(b(X), true), (c, X.ok)>, X.done).")
    paper_form = one("schema(a(X), ⟨(b(X), true), (c, X.ok)⟩, X.done).")
    assert ascii_form == paper_form
    assert [e.call.name for e in ascii_form.entries] == ["b", "c"]


@pytest.mark.parametrize("empty", ["<>", "< >", "⟨⟩", "⟨ ⟩", "<\n>", "< % nothing\n>"])
def test_an_empty_subtask_list_is_concrete(empty):
    s = one(f"schema(kr60_pick(Box), {empty}, Box.taken).")
    assert s.concrete and s.entries == ()


# ---------------------------------------------------------------- comparisons


@pytest.mark.parametrize("op", ["==", "!=", "<", "<=", ">", ">="])
@pytest.mark.parametrize(
    ("text", "right"),
    [
        ("3", Const(3)),
        ("-2", Const(-2)),
        ("+7", Const(7)),
        ("2.5", Const(2.5)),
        (".5", Const(0.5)),
        ("1e3", Const(1000.0)),
        ("-1.5E-2", Const(-0.015)),
        ('"trolley 2"', Const("trolley 2", True)),
        ('"a\\"b\\\\c\\n\\u00e9"', Const('a"b\\c\né', True)),
        ("shelf", Const("shelf")),
        ("Y", Var("Y")),
        ("Y.size", ref("Y", "size")),
        ("b2.size.x", ref("b2", "size", "x")),
        ("true", Const(True)),
        ("false", Const(False)),
    ],
)
def test_comparisons_against_every_kind_of_operand(op, text, right):
    assert cond(f"X.v {op} {text}") == Compare(op, ref("X", "v"), right)
    assert cond(f"{text} {op} X.v") == Compare(op, right, ref("X", "v"))


def test_number_literals_keep_their_kind():
    c = cond("X.a == 3 and X.b == 3.0 and X.c == 123456789012345678901234567890")
    values = [i.right.value for i in c.items]
    assert [type(v) for v in values] == [int, float, int]
    assert values[2] == 123456789012345678901234567890


def test_true_in_a_comparison_is_a_boolean_not_a_name():
    assert cond("X.sealed == true").right == Const(True)
    assert type(cond("X.sealed == false").right.value) is bool
    assert cond("X.target == trolley1").right == Const("trolley1")


def test_comparisons_do_not_chain():
    with pytest.raises(SchemaSyntaxError):
        cond("X.a < X.b < X.c")


# ---------------------------------------------------------------- references


def test_nested_references():
    assert cond("Box.pose.position.z") == ref("Box", "pose", "position", "z")
    assert cond("cell.trolley2.free") == ref("cell", "trolley2", "free")
    # Attributes may be capitalised, or even keywords: after a '.', only a name fits.
    assert cond("X.Size.and") == ref("X", "Size", "and")


def test_whitespace_is_free_even_inside_references():
    assert cond("X . a . b") == ref("X", "a", "b")
    assert one("schema(a(X),<(b(X),X.ok)>,X.done).") == one(
        "schema(\n  a( X ) ,\n\t<\n ( b( X ) , X . ok )\n> ,\n X.done\n)\n.\n"
    )


# ---------------------------------------------------------------- comments


def test_percent_and_hash_comments_run_to_the_end_of_the_line():
    text = (
        "% leading comment\n"
        "# another kind\n"
        "schema(a(X), <   % inline after a bracket\n"
        "   (b(X), X.ok)  # after an entry\n"
        ">, X.done).      % trailing\n"
        "% a comment on the last line, with no newline"
    )
    s = one(text)
    assert s.entries[0].pre == ref("X", "ok")
    assert s.span.line == 3


def test_a_percent_sign_inside_a_string_is_not_a_comment():
    assert cond('X.label == "50% off # now"').right == Const("50% off # now", True)


def test_a_file_of_comments_only_holds_no_schema():
    assert parse_schemata("% nothing here\n# nor here\n") == []
    assert parse_schemata("") == []


# ---------------------------------------------------------------- heads and calls


def test_bare_zero_argument_heads_and_calls():
    bare = one("schema(tidy, <(sweep, true)>, cell.tidy).")
    paren = one("schema(tidy(), <(sweep(), true)>, cell.tidy).")
    assert bare == paren
    assert bare.head == Call("tidy") and bare.head.signature == ("tidy", 0)
    assert bare.entries[0].call == Call("sweep")


def test_call_arguments_are_variables_or_constants():
    s = one('schema(move(Box, To), <(go(Box, To, 3, -0.5, "fast", shelf), true)>, Box.at).')
    assert s.entries[0].call.args == (
        Var("Box"), Var("To"), Const(3), Const(-0.5), Const("fast", True), Const("shelf"),
    )


def test_parse_call():
    assert parse_call("store(b1)") == Call("store", (Const("b1"),))
    assert parse_call("  store( b1 ) ") == Call("store", (Const("b1"),))
    assert parse_call("tidy") == parse_call("tidy()") == Call("tidy")
    assert parse_call('put(b1, 3, "a b")').args == (Const("b1"), Const(3), Const("a b", True))


@pytest.mark.parametrize("bad", ["store(B)", "store(b1", "store(b1))", "Store(b1)", "", "1(a)"])
def test_parse_call_rejects_what_is_not_a_task(bad):
    with pytest.raises(TaskError, match="bad task"):
        parse_call(bad)


# ---------------------------------------------------------------- precedence


def test_precedence_not_over_and_over_or():
    a, b, c = ref("a", "x"), ref("b", "y"), ref("c", "z")
    assert cond("not a.x and b.y or c.z") == Or((And((Not(a), b)), c))
    assert cond("a.x or b.y and c.z") == Or((a, And((b, c))))
    assert cond("a.x or not b.y and c.z") == Or((a, And((Not(b), c))))
    assert cond("(a.x or b.y) and c.z") == And((Or((a, b)), c))
    assert cond("not (a.x or b.y)") == Not(Or((a, b)))
    assert cond("not not a.x") == Not(Not(a))
    # A comparison binds tighter than not: 'not X.v == 1' is 'not (X.v == 1)'.
    assert cond("not X.v == 1") == Not(Compare("==", ref("X", "v"), Const(1)))


def test_associative_operators_are_flattened():
    a, b, c, d = (ref(n, "x") for n in "abcd")
    assert cond("a.x and b.x and c.x") == And((a, b, c))
    assert cond("a.x and (b.x and c.x)") == And((a, b, c))
    assert cond("((a.x or b.x)) or (c.x or d.x)") == Or((a, b, c, d))
    assert cond("(((a.x)))") == a


def test_literals():
    assert cond("true") == BoolLit(True)
    assert cond("false") == BoolLit(False)
    assert cond("not false") == Not(BoolLit(False))


# ---------------------------------------------------------------- limits and literals


def test_deep_nesting_is_a_syntax_error_not_a_crash():
    ok = "(" * 60 + "X.a" + ")" * 60
    assert cond(ok) == ref("X", "a")
    assert cond("not " * 100 + "X.a").operand.operand.operand
    with pytest.raises(SchemaSyntaxError, match="too deeply nested") as e:
        parse_schemata("schema(a(X), <>, " + "(" * 5000 + "X.a" + ")" * 5000 + ").")
    assert e.value.line == 1 and e.value.column > 1
    with pytest.raises(SchemaSyntaxError, match="too deeply nested"):
        cond("¬" * 5000 + "X.a")


def test_a_long_flat_condition_is_fine():
    c = cond(" and ".join(f"X.a{i}" for i in range(20_000)))
    assert isinstance(c, And) and len(c.items) == 20_000


@pytest.mark.parametrize(
    ("literal", "message"),
    [
        ('"\\q"', "unknown escape '\\q'"),
        ('"\\u12"', "unknown escape '\\u'"),
        ('"\\ud800"', "half of a surrogate pair"),
        ("1e999", "too large"),
        ("-" + "9" * 5000, "too large"),
    ],
)
def test_bad_literals_are_syntax_errors_with_a_position(literal, message):
    with pytest.raises(SchemaSyntaxError, match=re.escape(message)) as e:
        parse_schemata(f"schema(a(X), <>,\n  X.v == {literal}).", "f.schema")
    d = e.value.diagnostics[0]
    assert (d.file, d.line, d.column) == ("f.schema", 2, 10)


def test_strings_decode_json_escapes():
    assert cond('X.v == "tab\\there \\"q\\" \\u00e9 \\/"').right.value == 'tab\there "q" é /'
    assert cond('X.v == "raw tab\there"').right.value == "raw tab\there"


def test_keywords_are_names_where_no_keyword_can_stand():
    # lark's contextual lexer: a keyword is a keyword only where the grammar allows one.
    s = one("schema(and(X), <(or(not), true)>, X.v == schema and and.x).")
    assert s.head.name == "and"
    assert s.entries[0].call == Call("or", (Const("not"),))
    assert s.post == And((Compare("==", ref("X", "v"), Const("schema")), ref("and", "x")))


# ---------------------------------------------------------------- the fast driver


def test_the_driver_is_built_from_larks_tables():
    assert parser._tables() is not None


def test_the_driver_and_lark_agree_position_for_position(tasks_dir):
    texts = [
        (tasks_dir / "store.schema").read_text(),
        "schema(tidy, ⟨(sweep, ¬cell.clean ∨ cell.v >= -1.5e3)⟩, cell.clean).",
        'schema(a(X, Y), <(b(X, c, 3, "s"), X.p.q == Y.r and not (X.a or X.b) | !X.c)>, X.v).',
        "schema(a(X), <>, X.a == true and false != X.b and and.x or X.and).",
        "schema(a(X), <>, X . taken && X.b || X.c).\n% end",
        "",
    ]
    for text in texts:
        assert deep(parse_schemata(text)) == deep(lark_only(text))
    for text in ["X.a ∧ ¬X.b", "(a.x or b.y) and c.z == 2"]:
        assert deep(parse_condition(text, "<string>")) == deep(lark_only(text, "condition"))


def test_a_syntax_error_late_in_a_long_file_is_found_where_lark_finds_it():
    good = "schema(t{0}(X), <(u{0}(X), X.ready)>, X.done).\nschema(u{0}(X), <>, X.ready).\n"
    text = "".join(good.format(i) for i in range(600)) + "schema(oops(X), <>, X.a = 1).\n"
    with pytest.raises(SchemaSyntaxError) as fast:
        parse_schemata(text, "big.schema")
    with pytest.raises(UnexpectedInput) as raw:
        lark_only(text)
    d = fast.value.diagnostics[0]
    expected = parser._diagnostic(raw.value, text, "big.schema", True)
    assert d == expected
    assert (d.line, d.column) == (1201, 25)


def test_parsing_is_thread_safe():
    results: dict[int, list[str]] = {}

    def work(i: int) -> None:
        files = []
        for _ in range(30):
            (s,) = parse_schemata(f"schema(a{i}(X), <(b(X), X.ok)>, X.done).", f"f{i}")
            files.append(s.entries[0].pre.span.file)
        results[i] = files

    threads = [threading.Thread(target=work, args=(i,)) for i in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert all(files == [f"f{i}"] * 30 for i, files in results.items())


TRICKY = [
    # Concrete schemata in one piece, with every bracket and blank.
    "schema(grasp(Box), <>, Box.taken).",
    "schema(grasp(Box),⟨⟩,Box.taken).",
    "schema( grasp( Box ) ,\n  < > ,\n  Box . taken\n) .",
    "schema(tidy, <>, true). schema(tidy2(), <>, false).",
    "schema(schema(X), <>, X.a).",  # a task called schema
    "schema(true, <>, and.x).",  # a task called true; an entity called and
    # Subtasks in one piece, and openings.
    "schema(a(X), <(b(X), true), (c, false), (d(X, k), X.p.q)>, X.done).",
    "schema(a(X), <(b(X), X . p), (not, or.x), (and(X), X.ok)>, X.done).",
    "schema(a(X), <(b(X), X.ok and X.v > 1), (c(X), not X.ok)>, X.done or X.gone).",
    "schema(a(X), <(b(X), true) % comment\n, (c(X), X. % inside\n ok)>, X.done).",
    "schema(a(X), <(b(X, 3), true), (c(X, \"s\"), X.ok)>, X.done).",
    # Keywords where a call or an operator could be.
    "schema(a(X), <(b, not(true)), (c, X.a and(false)), (d, X.a or(X.b))>, not(X.c)).",
    "schema(a(X), <(b, true)>, X.a == true).",
    "schema(a(X), <(b, (true))>, (X.done)).",
]

TRICKY_ERRORS = [
    "schema(a(X), <(b(X), not.x)>, X.done).",
    "schema(a(X), <(b(X), true.x)>, X.done).",
    "schema(a(X), <>, not.x).",
    "schema(Grasp(Box), <>, Box.taken).",
    "schema(a(X), <(B(X), true)>, true).",
    "schema(a(X), <(b(X), true)> X.done).",
    "schema(a(X), <(b(X), X.a)), true).",
    "schema(a(X), <(b(X), X.a)>, X.done)",
    "schema(a, <>, true).).",
    "take(X).",
    "schema(a(X), <>, X.a).\nschema(b, <>, b.x))",
]


@pytest.mark.parametrize("text", TRICKY)
def test_the_driver_and_lark_agree_on_tricky_text(text):
    assert deep(parse_schemata(text)) == deep(lark_only(text))


@pytest.mark.parametrize("text", TRICKY_ERRORS)
def test_the_driver_and_lark_agree_on_errors(text):
    with pytest.raises(SchemaSyntaxError) as fast:
        parse_schemata(text, "<string>")
    with pytest.raises(UnexpectedInput) as raw:
        lark_only(text)
    assert fast.value.diagnostics[0] == parser._diagnostic(raw.value, text, "<string>", True)
    with parser._LOCK, pytest.raises(parser._Reject):  # and the driver itself says no
        parser._drive(text, parser._tables()["start"], "<string>")


def test_importing_htnexec_does_not_load_lark_until_a_parse():
    import subprocess
    import sys

    code = (
        "import sys, htnexec; before = 'lark' in sys.modules;"
        "htnexec.Repository.from_text('schema(a, <>, true).');"
        "print(before, 'lark' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["False", "True"]
