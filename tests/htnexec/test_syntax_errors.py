"""Syntax errors: every typical mistake of parser.SYNTAX_ERRORS gets its message.

Like lark's own test of its GRAMMAR_ERRORS table: walk every row, parse every
sample, and check the message a person sees, with a position they can find.
"""

from __future__ import annotations

import re

import pytest

from htnexec.errors import SchemaSyntaxError
from htnexec.parser import SYNTAX_ERRORS, parse_schemata

ROWS = [(message, sample) for message, samples in SYNTAX_ERRORS.items() for sample in samples]


def error_of(text: str, file: str = "t.schema"):
    with pytest.raises(SchemaSyntaxError) as e:
        parse_schemata(text, file)
    (d,) = e.value.diagnostics
    return d


@pytest.mark.parametrize(("message", "sample"), ROWS, ids=[repr(s) for _, s in ROWS])
def test_every_typical_mistake_gets_its_message(message, sample):
    d = error_of(sample)
    assert d.hint == message
    assert d.severity == "error"
    assert d.line >= 1 and d.column >= 1
    assert d.file == "t.schema"
    # The message says what was found and what was expected, in words, not lark's names.
    assert d.message.startswith("unexpected ")
    assert not re.search(r"\b(LPAR|RPAR|COMMA|__ANON\w*|\$END)\b", d.message)


def test_the_table_has_no_row_without_samples_and_no_sample_twice():
    samples = [s for _, s in ROWS]
    assert len(samples) == len(set(samples))
    assert all(SYNTAX_ERRORS.values())


def test_a_diagnostic_shows_file_line_column_hint_and_caret():
    d = error_of("schema(a(X), <>,\n    X.a = 1).", "tasks/bad.schema")
    assert (d.line, d.column) == (2, 9)
    assert d.format() == (
        "tasks/bad.schema:2:9: error: unexpected '='; "
        "expected ')', ',', '.', 'and', 'or' or a comparison\n"
        "  hint: use '==' to compare values (a single '=' is not an operator)\n"
        "      X.a = 1).\n"
        "          ^"
    )


def test_the_caret_line_keeps_tabs_aligned():
    d = error_of("schema(a(X), <>,\n\tX.a = 1).")
    lines = d.format().splitlines()
    assert lines[-1].index("^") == lines[-2].index("=")


def test_a_missing_full_stop_is_reported_just_after_the_last_token():
    d = error_of("schema(a, <>, true)   % the end\n\n\n")
    assert (d.line, d.column) == (1, 20)
    assert d.message == "unexpected end of file; expected '.'"


def test_an_error_on_a_later_line_has_that_line_number():
    text = "% header\nschema(a, <>, true).\n\nschema(b, <(c, true) (d, true)>, true).\n"
    d = error_of(text)
    assert (d.line, d.column) == (4, 22)
    assert d.source_line == "schema(b, <(c, true) (d, true)>, true)."
    assert d.hint == "subtask entries must be separated by ','"


@pytest.mark.parametrize(
    ("text", "hint"),
    [
        ("schema(a, <>, true) @", "'@' is not part of the language"),
        ("schema(a, <>, true). €", "'€' is not part of the language"),
        ("schema(a, <>, b.x ≠ 1).", "'≠' is not part of the language"),
        ("schema(a, <>, b.x === 1).", "use '==' to compare values (a single '=' is not an operator)"),
        ('schema(a, <>, b.x == "open', "a string must close with '\"' on the same line"),
        ("schema(9a, <>, true).", "names start with a letter: lower-case for tasks and "
                                  "constants, upper-case for variables"),
    ],
)
def test_characters_outside_the_language(text, hint):
    d = error_of(text)
    assert d.hint == hint
    assert d.line == 1 and d.column >= 1


def test_an_unclosed_string_points_at_its_opening_quote():
    d = error_of('schema(a(X), <>,\n  X.label == "open).\nschema(b, <>, true).')
    assert (d.line, d.column) == (2, 14)


def test_syntax_errors_in_a_repository_are_diagnostics(tmp_path):
    from htnexec.repository import Repository

    (tmp_path / "good.schema").write_text("schema(a, <(b, true)>, true).\n")
    (tmp_path / "bad.schema").write_text("schema(b, <>, true)\n")
    repo = Repository.collect(tmp_path)
    (d,) = repo.diagnostics
    assert d.file.endswith("bad.schema") and d.severity == "error"
    # b is defined in the file that did not parse: no second, misleading error about it.
    assert "names no schema" not in "\n".join(x.message for x in repo.diagnostics)
    with pytest.raises(SchemaSyntaxError):
        Repository.load(tmp_path)


def test_the_language_reference_shows_every_message():
    from pathlib import Path

    doc = (Path(__file__).resolve().parents[2] / "docs" / "language.md").read_text()
    for message in SYNTAX_ERRORS:
        assert f"hint: {message}" in doc, message
