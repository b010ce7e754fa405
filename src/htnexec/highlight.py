"""Syntax highlighting of task files: a Pygments lexer for the schema language.

Registered under the ``pygments.lexers`` entry point as ``schema`` (file names
``*.schema``), so Sphinx, MkDocs, ``pygmentize -l schema`` and rich highlight task
files. The token classes follow the grammar: ``schema`` and the logical words are
keywords, capitalised names are variables, lower-case names constants (or task
names before a parenthesis), ``%`` and ``#`` start comments. The editors' TextMate
grammar (``editors/``) draws the same distinctions.
"""

from __future__ import annotations

from typing import Any, ClassVar

from pygments.lexer import RegexLexer, bygroups, words
from pygments.token import (
    Comment,
    Keyword,
    Name,
    Number,
    Operator,
    Punctuation,
    String,
    Text,
    Whitespace,
)

__all__ = ["SchemaLexer"]


class SchemaLexer(RegexLexer):
    """The ``schema(task, <(subtask, precondition), ...>, postcondition).`` language."""

    name = "htnexec schema"
    aliases: ClassVar[list[str]] = ["schema", "htnexec"]
    filenames: ClassVar[list[str]] = ["*.schema"]
    mimetypes: ClassVar[list[str]] = ["text/x-htnexec-schema"]

    tokens: ClassVar[dict[str, list[Any]]] = {
        "root": [
            (r"\s+", Whitespace),
            (r"[%#][^\n]*", Comment.Single),
            (words(("schema",), suffix=r"\b"), Keyword.Declaration),
            (words(("and", "or", "not"), suffix=r"\b"), Operator.Word),
            (words(("true", "false"), suffix=r"\b"), Keyword.Constant),
            (r"(==|!=|<=|>=|&&|\|\||[∧∨¬⟨⟩&|!<>])", Operator),
            (r'"(\\.|[^"\\\n])*"', String.Double),
            (r"[+-]?(\d+(\.\d+)?|\.\d+)([eE][+-]?\d+)?", Number),
            (r"([a-z][A-Za-z0-9_]*)(\s*)(?=\()", bygroups(Name.Function, Text)),
            (r"(\.)([A-Za-z][A-Za-z0-9_]*)", bygroups(Punctuation, Name.Attribute)),
            (r"[A-Z][A-Za-z0-9_]*", Name.Variable),
            (r"[a-z][A-Za-z0-9_]*", Name.Constant),
            (r"[(),.]", Punctuation),
        ],
    }
