"""Static checks of the schema language (docs/language.md), each at the right FILE:LINE:COL."""

from __future__ import annotations

import time

import pytest

from htnexec.cli import main
from htnexec.errors import SchemaSemanticError, TaskError
from htnexec.repository import Repository


def diagnostics(text: str, file: str = "t.schema"):
    return Repository._from_sources({file: text}).diagnostics


def one_diagnostic(text: str):
    (d,) = diagnostics(text)
    return d


def where(d) -> tuple[str, int, int, str]:
    return (d.file, d.line, d.column, d.severity)


def test_a_subtask_that_names_no_schema_with_a_suggestion():
    d = one_diagnostic(
        "schema(store(Box), <\n"
        "    (tak(Box), true)\n"
        ">, Box.stored).\n"
        "schema(take(Box), <>, Box.taken).\n"
    )
    assert where(d) == ("t.schema", 2, 6, "error")
    assert d.message == "subtask tak/1 names no schema"
    assert d.hint == "did you mean take?"
    assert d.format().startswith("t.schema:2:6: error: subtask tak/1 names no schema\n")


def test_an_unknown_subtask_with_nothing_close_has_no_suggestion():
    d = one_diagnostic("schema(a, <(zzz, true)>, true).")
    assert d.message == "subtask zzz/0 names no schema" and d.hint is None


def test_a_call_with_the_wrong_number_of_arguments():
    d = one_diagnostic(
        "schema(a(X), <(b(X, X), true)>, true).\nschema(b(Y), <>, Y.done).\n"
    )
    assert where(d) == ("t.schema", 1, 16, "error")
    assert d.message == "b takes 1 argument, but is called with 2"
    ds = diagnostics(
        "schema(a, <(b, true)>, true).\nschema(b(X), <>, true).\nschema(b(X, Y), <>, true).\n"
    )
    assert [d.message for d in ds] == ["b takes 1 or 2 arguments, but is called with 0"]


@pytest.mark.parametrize(
    ("text", "position", "message"),
    [
        ("schema(a(X), <(b(Y), true)>, true).\nschema(b(Z), <>, true).",
         (1, 18), "variable Y in subtask b is not a parameter of a"),
        ("schema(a(X), <(b, X.ok and Y.ok)>, true).\nschema(b, <>, true).",
         (1, 28), "variable Y in the precondition of b is not a parameter of a"),
        ("schema(a(X), <>,\n   X.ok and Box.stored).",
         (2, 13), "variable Box in the postcondition of a is not a parameter of a"),
        ("schema(a(X), <>, X.v == Limit).",
         (1, 25), "variable Limit in the postcondition of a is not a parameter of a"),
    ],
)
def test_a_variable_that_the_head_does_not_bind(text, position, message):
    d = one_diagnostic(text)
    assert (d.line, d.column) == position
    assert d.message == message
    assert d.hint is not None and d.hint.startswith("add it to the head (a(X, ")


def test_two_schemata_with_the_same_name_and_arity(tmp_path):
    (tmp_path / "a.schema").write_text("schema(take(Box), <>, Box.taken).\n")
    (tmp_path / "b.schema").write_text("% again\n  schema(take(B), <>, B.held).\n")
    (d,) = Repository.collect(tmp_path).diagnostics
    assert (d.file, d.line, d.column) == (str(tmp_path / "b.schema"), 2, 10)
    assert d.message == f"schema take/1 is defined twice (first at {tmp_path / 'a.schema'}:1:8)"
    # The same name with another arity is another task.
    assert diagnostics("schema(take(B), <>, true).\nschema(take, <>, true).") == []


def test_a_constant_or_repeated_parameter_in_a_head():
    d = one_diagnostic("schema(put(Box, shelf), <>, Box.placed).")
    assert where(d) == ("t.schema", 1, 17, "error")
    assert d.message == "parameter shelf of put is a constant; a head takes variables"
    d = one_diagnostic('schema(put(Box, "x", 3), <>, true).\n'.replace(', 3', ''))
    assert d.message == 'parameter "x" of put is a constant; a head takes variables'
    d = one_diagnostic("schema(two(X, X), <>, true).")
    assert (d.column, d.message) == (15, "parameter X appears twice in the head of two")


def test_a_recursion_that_nothing_can_stop_is_a_warning():
    d = one_diagnostic("schema(spin(X), <(spin(X), true)>, X.done).")
    assert where(d) == ("t.schema", 1, 19, "warning")
    assert d.message == "recursion spin/1 -> spin/1 has no precondition that could stop it"
    d = one_diagnostic(
        "schema(ping, <(pong, true)>, true).\nschema(pong, <(ping, true)>, true)."
    )
    assert (d.line, d.column) == (2, 16)
    assert d.message == "recursion ping/0 -> pong/0 -> ping/0 has no precondition that could stop it"


def test_a_guarded_recursion_is_fine():
    # A loop that re-enables itself while work remains (docs/executive.md): the guard stops it.
    assert diagnostics(
        "schema(depalletize, <(store_next, true), (depalletize, not pallet.empty)>, pallet.empty).\n"
        "schema(store_next, <>, true).\n"
    ) == []


def test_one_warning_per_cycle_of_unguarded_calls_however_many_paths_it_has():
    # A ring of 200 schemata each calling the next two: exponentially many paths.
    n = 200
    text = "".join(
        f"schema(s{i}, <(s{(i + 1) % n}, true), (s{(i + 2) % n}, true)>, true).\n"
        for i in range(n)
    )
    start = time.perf_counter()
    ds = diagnostics(text)
    assert time.perf_counter() - start < 2.0
    assert len(ds) == 1 and ds[0].severity == "warning"
    assert ds[0].message == (
        "recursion s0/0 -> s2/0 -> s4/0 -> ... -> s196/0 -> s198/0 -> s0/0 (100 schemata) "
        "has no precondition that could stop it"
    )


def test_diagnostics_come_in_file_order():
    ds = diagnostics(
        "schema(b, <(zz, true)>, true).\nschema(a(X), <>, Y.ok).\nschema(c, <(c, true)>, true).\n"
    )
    assert [(d.line, d.severity) for d in ds] == [(1, "error"), (2, "error"), (3, "warning")]


def test_load_raises_with_every_error_and_from_text_too(tmp_path):
    (tmp_path / "t.schema").write_text("schema(a(X), <(b, true)>, Y.ok).\n")
    with pytest.raises(SchemaSemanticError) as e:
        Repository.load(tmp_path)
    assert [d.message for d in e.value.diagnostics] == [
        "subtask b/0 names no schema",
        "variable Y in the postcondition of a is not a parameter of a",
    ]
    with pytest.raises(SchemaSemanticError):
        Repository.from_text("schema(a, <(b, true)>, true).")
    # Warnings load, unless strict.
    (tmp_path / "t.schema").write_text("schema(a, <(a, true)>, true).\n")
    assert len(Repository.load(tmp_path)) == 1
    with pytest.raises(SchemaSemanticError):
        Repository.load(tmp_path, strict=True)


def test_unknown_tasks_are_task_errors(tasks_dir):
    repo = Repository.load(tasks_dir)
    with pytest.raises(TaskError, match=r"no task named stor/1 .*did you mean store\?"):
        repo.resolve("stor(b1)")
    with pytest.raises(TaskError, match="task store takes 1 argument, not 2"):
        repo.resolve("store(b1, b2)")


# ---------------------------------------------------------------- htnexec check


def test_warnings_do_not_fail_check_unless_strict(tmp_path, capsys):
    f = tmp_path / "loop.schema"
    f.write_text("schema(spin, <(spin, true)>, true).\n")
    assert main(["check", str(f)]) == 0
    out = capsys.readouterr()
    assert f"{f}:1:16: warning: recursion spin/0 -> spin/0" in out.err
    assert "0 error(s), 1 warning(s)" in out.out
    assert main(["check", "--strict", str(f)]) == 1


def test_errors_fail_check(tmp_path, capsys):
    f = tmp_path / "bad.schema"
    f.write_text("schema(a, <(b, true)>, true).\n")
    assert main(["check", str(f)]) == 1
    err = capsys.readouterr().err
    assert err.startswith(f"{f}:1:13: error: subtask b/0 names no schema\n")
    assert "\n  schema(a, <(b, true)>, true).\n" in err and "\n              ^" in err


@pytest.mark.parametrize(
    "argv", [["check"], ["check", "--bogus", "tasks"], ["frobnicate"], ["show", "tasks"]]
)
def test_usage_errors_exit_2(argv, capsys):
    with pytest.raises(SystemExit) as e:
        main(argv)
    assert e.value.code == 2
    assert "usage: htnexec" in capsys.readouterr().err
