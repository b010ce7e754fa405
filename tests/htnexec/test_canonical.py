"""The canonical printer (docs/language.md): exact text, and parse(print(ast)) == ast."""

from __future__ import annotations

import itertools

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from htnexec.conditions import CompiledCondition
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
    format_call,
    format_condition,
    format_schema,
    format_schemata,
    format_term,
    format_value,
    ground,
)
from htnexec.parser import parse_condition, parse_schemata

KEYWORDS = {"schema", "and", "or", "not", "true", "false"}


def canon(text: str) -> str:
    return format_condition(parse_condition(text))


# ---------------------------------------------------------------- exact examples


@pytest.mark.parametrize(
    ("source", "canonical"),
    [
        ("b1.taken and not b1.known", "b1.taken and not b1.known"),
        ("b1.taken ∧ ¬b1.known", "b1.taken and not b1.known"),
        ("b1.taken&!b1.known", "b1.taken and not b1.known"),
        ("(a.x or a.y) and a.z", "(a.x or a.y) and a.z"),
        ("(a.x ∨ a.y) ∧ a.z", "(a.x or a.y) and a.z"),
        ("not (a.x and a.y)", "not (a.x and a.y)"),
        ("¬(a.x ∧ a.y)", "not (a.x and a.y)"),
        ("a.x or (a.y and a.z)", "a.x or a.y and a.z"),
        ("(a.x and a.y) or a.z", "a.x and a.y or a.z"),
        ("a.x and (a.y and a.z)", "a.x and a.y and a.z"),
        ("(a.x or a.y) or (a.z)", "a.x or a.y or a.z"),
        ("((a.x))", "a.x"),
        ("not not a.x", "not not a.x"),
        ("not (not a.x)", "not not a.x"),
        ("(not a.x) and a.y", "not a.x and a.y"),
        ("not (a.x or a.y) and a.z", "not (a.x or a.y) and a.z"),
        ("not (a.x == 1)", "not a.x == 1"),
        ("a.x==1", "a.x == 1"),
        ("a.x  !=  b.y", "a.x != b.y"),
        ("X.v>=-2.5", "X.v >= -2.5"),
        ("X.v <= +3", "X.v <= 3"),
        ("X.v < 1e3", "X.v < 1000.0"),
        ("X.v > 3.0", "X.v > 3.0"),
        ("X.v > 1e16", "X.v > 1e+16"),
        ('X.v == "trolley 2"', 'X.v == "trolley 2"'),
        ('X.v == "b1"', 'X.v == "b1"'),
        ("X.v == trolley2", "X.v == trolley2"),
        ("X.v == Y", "X.v == Y"),
        ("X.v == true", "X.v == true"),
        ("X.pose.position.z > 0.5", "X.pose.position.z > 0.5"),
        ("true", "true"),
        ("¬false", "not false"),
        ("(a.x ∨ ¬a.y) ∧ ¬(a.z ∨ a.w) ∨ b.q", "(a.x or not a.y) and not (a.z or a.w) or b.q"),
    ],
)
def test_canonical_text(source, canonical):
    assert canon(source) == canonical
    assert canon(canonical) == canonical  # a fixpoint


def test_grounded_text_replaces_variables_by_their_values():
    # The store task's check precondition, as show and run print it for store(b1).
    pre = parse_condition("Box.taken and not Box.known")
    assert CompiledCondition(pre, ("Box",)).text(("Box",), ("b1",)) == (
        "b1.taken and not b1.known"
    )
    assert format_condition(ground(pre, {"Box": Const("b7")})) == "b7.taken and not b7.known"
    cmp = parse_condition("Box.target == To and Box.n > N")
    assert CompiledCondition(cmp, ("Box", "To", "N")).text(
        ("Box", "To", "N"), ("b1", "trolley 2", 3)
    ) == 'b1.target == "trolley 2" and b1.n > 3'


def test_printing_calls_and_values():
    assert format_call(Call("tidy")) == "tidy"
    assert format_call(Call("put", (Var("Box"), Const(3), Const("a b", True), Const("x")))) == (
        'put(Box, 3, "a b", x)'
    )
    assert format_value("b1") == "b1"
    assert format_value("and") == '"and"'  # an entity called 'and' must be quoted alone
    assert format_value("Box") == '"Box"'
    assert format_value(2.0) == "2.0"
    assert format_value(True) == "true"


def test_canonical_schema_text(tasks_dir):
    schemata = parse_schemata((tasks_dir / "store.schema").read_text())
    assert format_schema(schemata[0]) == (
        "schema(store(Box), <\n"
        "    (take(Box), true),\n"
        "    (check(Box), Box.taken and not Box.known),\n"
        "    (query(Box), Box.known and not Box.target),\n"
        "    (leave(Box), Box.taken and Box.target)\n"
        ">, Box.stored)."
    )
    assert format_schema(schemata[-1]) == "schema(kr60_release(Box), <>, Box.stored)."
    text = format_schemata(schemata)
    assert parse_schemata(text) == schemata
    assert format_schemata(parse_schemata(text)) == text


def test_hand_built_trees_print_so_that_they_parse_back_flat():
    a, b, c = (Ref(Const(n), ("x",)) for n in "abc")
    nested = And((a, And((b, c))))
    assert format_condition(nested) == "a.x and b.x and c.x"
    assert parse_condition(format_condition(nested)) == And((a, b, c))
    assert format_condition(And(())) == "true" and format_condition(Or(())) == "false"


# ---------------------------------------------------------------- generated trees

# Names from small pools (cheap to draw), chosen to include the awkward cases:
# keyword-like prefixes, capitalised attributes, keywords where only a name fits.
var_names = st.sampled_from(["X", "Box", "To", "N", "A1", "B_2", "Zz"])
plain_names = st.sampled_from(
    ["b1", "a", "shelf", "trolley_2", "x9", "android", "order", "notable", "truex", "schemas"]
)
attr_names = st.sampled_from(["taken", "known", "x", "Size", "and", "not", "true", "or2", "p_q"])
numbers = st.integers(-(10**30), 10**30) | st.floats(allow_nan=False, allow_infinity=False)
strings = st.text(max_size=8).map(lambda s: Const(s, True))
arg_consts = plain_names.map(Const) | numbers.map(Const) | strings
terms = var_names.map(Var) | arg_consts
refs = st.builds(
    Ref,
    var_names.map(Var) | plain_names.map(Const),
    st.lists(attr_names, min_size=1, max_size=3).map(tuple),
)
operands = refs | terms | st.booleans().map(Const)
compares = st.builds(Compare, st.sampled_from(["==", "!=", "<", "<=", ">", ">="]), operands, operands)


def _flat(cls, items):
    """An and/or in normal form: the parser flattens ``a and (b and c)``."""
    out = []
    for item in items:
        out.extend(item.items if type(item) is cls else (item,))
    return cls(tuple(out))


def _extend(inner):
    many = st.lists(inner, min_size=2, max_size=4)
    return inner.map(Not) | many.map(lambda i: _flat(And, i)) | many.map(lambda i: _flat(Or, i))


conditions = st.recursive(st.booleans().map(BoolLit) | refs | compares, _extend, max_leaves=10)
calls = st.builds(Call, plain_names, st.lists(terms, max_size=3).map(tuple))
heads = st.builds(Call, plain_names, st.lists(var_names.map(Var), max_size=3).map(tuple))
schemata = st.builds(
    Schema, heads, st.lists(st.builds(Entry, calls, conditions), max_size=3).map(tuple), conditions
)


@settings(max_examples=250, deadline=None, derandomize=True)
@given(conditions)
def test_printed_conditions_parse_back_to_the_same_tree(c):
    text = format_condition(c)
    assert parse_condition(text) == c
    assert format_condition(parse_condition(text)) == text


@settings(max_examples=80, deadline=None, derandomize=True)
@given(st.lists(schemata, max_size=3))
def test_printed_schemata_parse_back_to_the_same_trees(ss):
    text = format_schemata(ss) if ss else ""
    assert parse_schemata(text) == ss
    if ss:
        assert format_schemata(parse_schemata(text)) == text


# ---------------------------------------------------------------- generated source text

AND_WORDS = ["and", "∧", "&", "&&"]
OR_WORDS = ["or", "∨", "|", "||"]
NOT_WORDS = ["not", "¬", "!"]
BLANKS = [" ", "  ", "\n", "\t", " % a comment\n", " # another\n", "\r\n"]


def _is_word(ch: str) -> bool:
    return ch.isalnum() or ch in "_\"+-"


def source_of(rnd, node, prec=0):
    """Text for a tree, with random synonyms, blanks, comments and extra brackets."""
    tokens: list[str] = []

    def term(t):
        if isinstance(t, Var):
            tokens.append(t.name)
        else:
            tokens.append(format_term(t))

    def operand(o):
        if isinstance(o, Ref):
            term(o.base)
            for a in o.path:
                tokens.extend((".", a))
        else:
            term(o)

    def cond(c, prec):
        mine = {Or: 1, And: 2, Not: 3}.get(type(c), 4)
        paren = mine < prec or rnd.randrange(10) == 0
        if paren:
            tokens.append("(")
        if isinstance(c, BoolLit):
            tokens.append("true" if c.value else "false")
        elif isinstance(c, Ref):
            operand(c)
        elif isinstance(c, Compare):
            operand(c.left)
            tokens.append(c.op)
            operand(c.right)
        elif isinstance(c, Not):
            tokens.append(rnd.choice(NOT_WORDS))
            cond(c.operand, 3)
        else:
            words = AND_WORDS if isinstance(c, And) else OR_WORDS
            for i, item in enumerate(c.items):
                if i:
                    tokens.append(rnd.choice(words))
                cond(item, mine + 1)
        if paren:
            tokens.append(")")

    def call(c, bare_ok=True):
        tokens.append(c.name)
        if c.args or not bare_ok or rnd.random() < 0.5:
            tokens.append("(")
            for i, a in enumerate(c.args):
                if i:
                    tokens.append(",")
                term(a)
            tokens.append(")")

    if isinstance(node, Schema):
        tokens.extend(("schema", "("))
        call(node.head)
        tokens.append(",")
        left, right = rnd.choice([("<", ">"), ("⟨", "⟩")])
        tokens.append(left)
        for i, e in enumerate(node.entries):
            if i:
                tokens.append(",")
            tokens.append("(")
            call(e.call)
            tokens.append(",")
            cond(e.pre, 0)
            tokens.append(")")
        tokens.extend((right, ","))
        cond(node.post, 0)
        tokens.extend((")", "."))
    else:
        cond(node, prec)
    out = [tokens[0]]
    for prev, tok in itertools.pairwise(tokens):
        need = _is_word(prev[-1]) and _is_word(tok[0])
        blank = rnd.choice(BLANKS if need else ["", "", "", *BLANKS])
        out.extend((blank, tok))
    return "".join(out)


@settings(max_examples=250, deadline=None, derandomize=True)
@given(st.data())
def test_generated_source_text_parses_to_its_tree(data):
    c = data.draw(conditions)
    text = source_of(data.draw(st.randoms(use_true_random=False)), c)
    assert parse_condition(text) == c, text
    assert format_condition(parse_condition(text)) == format_condition(c)


@settings(max_examples=80, deadline=None, derandomize=True)
@given(st.data())
def test_generated_schema_files_parse_to_their_trees(data):
    ss = data.draw(st.lists(schemata, min_size=1, max_size=3))
    rnd = data.draw(st.randoms(use_true_random=False))
    text = "\n".join(source_of(rnd, s) for s in ss)
    assert parse_schemata(text) == ss, text
    printed = format_schemata(ss)
    assert format_schemata(parse_schemata(printed)) == printed
