"""`htnexec check` and `htnexec show` (docs/language.md, docs/live.md), driven through cli.main."""

from __future__ import annotations

import json

import pytest

from htnexec.cli import main

STORE_CALLS = [
    "store(b1)", "take(b1)", "kr60_approach(b1)", "kr60_grasp(b1)", "check(b1)",
    "kr60_to_reader(b1)", "read_barcode(b1)", "query(b1)", "ask_target(b1)", "leave(b1)",
    "kr60_transfer(b1)", "kr60_release(b1)",
]


def run(capsys, *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out = capsys.readouterr()
    assert "Traceback" not in out.err
    return code, out.out, out.err


def show_json(capsys, tasks_dir, tmp_path, world: dict | None) -> dict:
    argv = ["show", str(tasks_dir / "store.schema"), "--task", "store(b1)", "--format", "json"]
    if world is not None:
        w = tmp_path / "world.json"
        w.write_text(json.dumps(world))
        argv += ["--world", str(w)]
    code, out, err = run(capsys, *argv)
    assert code == 0, err
    return json.loads(out)


def states(tree: dict) -> list[tuple[str, str]]:
    out = []

    def walk(n):
        out.append((f"{n['name']}({', '.join(n['args'])})", n["state"]))
        for c in n["children"]:
            walk(c)

    walk(tree["root"])
    return out


# ---------------------------------------------------------------- check


def test_check_the_shipped_tasks(capsys, tasks_dir):
    code, out, err = run(capsys, "check", str(tasks_dir))
    assert code == 0, err
    assert "0 error(s), 0 warning(s)" in out


def test_check_a_file_with_errors(capsys, tmp_path):
    f = tmp_path / "bad.schema"
    f.write_text(
        "schema(store(Box), <\n"
        "    (tak(Box), true),\n"
        "    (leave(Box), Other.ready)\n"
        ">, Box.stored).\n"
        "schema(take(Box), <>, Box.taken).\n"
        "schema(leave(Box), <>, Box.stored).\n"
    )
    code, out, err = run(capsys, "check", str(f))
    assert code == 1
    lines = err.splitlines()
    assert lines[0] == f"{f}:2:6: error: subtask tak/1 names no schema"
    assert lines[1] == "  hint: did you mean take?"
    assert lines[2] == "      (tak(Box), true),"
    assert lines[3] == "       ^"
    assert f"{f}:3:18: error: variable Other in the precondition of leave" in err
    assert "1 file(s), 3 schemata: 2 error(s), 0 warning(s)" in out


def test_check_a_file_with_a_syntax_error(capsys, tmp_path):
    f = tmp_path / "syntax.schema"
    f.write_text("schema(a, <>, true)\nschema(b, <>, true).\n")
    code, _out, err = run(capsys, "check", str(f))
    assert code == 1
    assert err.splitlines()[0] == f"{f}:2:1: error: unexpected 'schema'; expected '.'"
    assert err.splitlines()[-1].endswith("^")


def test_check_json(capsys, tmp_path):
    f = tmp_path / "w.schema"
    f.write_text("schema(spin, <(spin, true)>, true).\n")
    code, out, _err = run(capsys, "check", "--json", str(f))
    assert code == 0
    report = json.loads(out)
    assert report == {
        "files": 1, "schemata": 1, "errors": 0, "warnings": 1,
        "diagnostics": [{
            "severity": "warning", "file": str(f), "line": 1, "column": 16,
            "message": "recursion spin/0 -> spin/0 has no precondition that could stop it",
            "hint": "guard the recursive subtask with a precondition",
        }],
    }
    assert run(capsys, "check", "--json", "--strict", str(f))[0] == 1


def test_check_a_path_that_does_not_exist(capsys, tmp_path):
    code, _out, err = run(capsys, "check", str(tmp_path / "nothere"))
    assert code == 1
    assert err.strip() == f"htnexec: error: {tmp_path / 'nothere'}: no such file or folder"


# ---------------------------------------------------------------- show


def test_show_prints_the_tree(capsys, tasks_dir):
    code, out, err = run(capsys, "show", str(tasks_dir / "store.schema"), "--task", "store(b1)")
    assert code == 0, err
    lines = out.splitlines()
    assert len(lines) == len(STORE_CALLS)
    # In an empty world: store, take and kr60_approach enabled, the rest disabled.
    enabled = {"store(b1)", "take(b1)", "kr60_approach(b1)"}
    for line, call in zip(lines, STORE_CALLS, strict=True):
        assert call in line
        assert ("enabled" if call in enabled else "disabled") in line
    assert "[b1.taken and not b1.known]" in lines[4]


def node(name, kind, pre, post, state, children=()):
    return {"name": name, "args": ["b1"], "kind": kind, "pre": pre, "post": post,
            "state": state, "children": list(children)}


def test_show_json_has_the_design_shape_exactly(capsys, tasks_dir, tmp_path):
    tree = show_json(capsys, tasks_dir, tmp_path, None)
    a, c, e, d = "abstract", "concrete", "enabled", "disabled"
    assert tree == {
        "task": "store(b1)",
        "root": node("store", a, "true", "b1.stored", e, [
            node("take", a, "true", "b1.taken", e, [
                node("kr60_approach", c, "true", "b1.approached or b1.taken", e),
                node("kr60_grasp", c, "b1.approached", "b1.taken", d),
            ]),
            node("check", a, "b1.taken and not b1.known", "b1.known", d, [
                node("kr60_to_reader", c, "true", "b1.at_reader", d),
                node("read_barcode", c, "b1.at_reader", "b1.known", d),
            ]),
            node("query", a, "b1.known and not b1.target", "b1.target", d, [
                node("ask_target", c, "true", "b1.target", d),
            ]),
            node("leave", a, "b1.taken and b1.target", "b1.stored", d, [
                node("kr60_transfer", c, "true", "b1.at_target", d),
                node("kr60_release", c, "b1.at_target", "b1.stored", d),
            ]),
        ]),
    }


# The paper's Fig. 3 in four worlds. The rules (docs/executive.md): accomplished when the
# postcondition holds (first); enabled when the parent is enabled (the root counts as
# enabled) and the edge's precondition holds; disabled otherwise.
WORLDS = {
    "empty": ({}, {
        "store(b1)": "enabled", "take(b1)": "enabled", "kr60_approach(b1)": "enabled",
    }),
    "taken": ({"b1": {"taken": True}}, {
        "store(b1)": "enabled",
        "take(b1)": "accomplished", "kr60_approach(b1)": "accomplished",
        "kr60_grasp(b1)": "accomplished",
        "check(b1)": "enabled", "kr60_to_reader(b1)": "enabled",
    }),
    "taken and known": ({"b1": {"taken": True, "known": True}}, {
        "store(b1)": "enabled",
        "take(b1)": "accomplished", "kr60_approach(b1)": "accomplished",
        "kr60_grasp(b1)": "accomplished",
        "check(b1)": "accomplished", "read_barcode(b1)": "accomplished",
        "query(b1)": "enabled", "ask_target(b1)": "enabled",
    }),
    "stored": ({"b1": {"stored": True}}, {
        # The root is accomplished, so no child is enabled; those whose
        # postcondition holds are accomplished.
        "store(b1)": "accomplished", "leave(b1)": "accomplished",
        "kr60_release(b1)": "accomplished",
    }),
}


@pytest.mark.parametrize("world_name", list(WORLDS))
def test_show_states_in_a_world(capsys, tasks_dir, tmp_path, world_name):
    world, not_disabled = WORLDS[world_name]
    tree = show_json(capsys, tasks_dir, tmp_path, world)
    expected = [(call, not_disabled.get(call, "disabled")) for call in STORE_CALLS]
    assert states(tree) == expected


def test_show_writes_to_a_file(capsys, tasks_dir, tmp_path):
    out = tmp_path / "tree.json"
    code, stdout, _ = run(capsys, "show", str(tasks_dir / "store.schema"), "--task", "store(b1)",
                          "--format", "json", "--out", str(out))
    assert code == 0 and stdout == ""
    assert json.loads(out.read_text())["task"] == "store(b1)"


@pytest.mark.parametrize(
    ("content", "message"),
    [
        ("{not json", "not valid JSON"),
        ("", "not valid JSON"),
        ("[1, 2]", "a world is a JSON object mapping entity → attribute → value"),
        ('{"b1": 3}', "entity 'b1': expected an object of attributes"),
        ('{"b1": [true]}', "entity 'b1': expected an object of attributes"),
    ],
)
def test_a_bad_world_file_is_one_clear_message(capsys, tasks_dir, tmp_path, content, message):
    w = tmp_path / "world.json"
    w.write_text(content)
    code, out, err = run(capsys, "show", str(tasks_dir), "--task", "store(b1)", "--world", str(w))
    assert code == 1 and out == ""
    assert len(err.strip().splitlines()) == 1
    assert err.startswith(f"htnexec: error: {w}") and message in err


def test_a_missing_world_file(capsys, tasks_dir, tmp_path):
    w = tmp_path / "nothere.json"
    code, _, err = run(capsys, "show", str(tasks_dir), "--task", "store(b1)", "--world", str(w))
    assert code == 1
    assert err.strip() == (
        f"htnexec: error: {w}: cannot read the world file (No such file or directory)"
    )


@pytest.mark.parametrize(
    ("task", "message"),
    [
        ("stor(b1)", "no task named stor/1 in the repository (did you mean store?)"),
        ("store", "task store takes 1 argument, not 0"),
        ("store(b1, b2)", "task store takes 1 argument, not 2"),
        ("store(Box)", "bad task 'store(Box)': argument Box is a variable"),
        ("store(b1", "bad task 'store(b1': unexpected end of file; expected ')' or ','"),
        ("", "bad task '': unexpected end of file; expected a name"),
    ],
)
def test_a_bad_task_is_one_clear_message(capsys, tasks_dir, task, message):
    code, out, err = run(capsys, "show", str(tasks_dir / "store.schema"), "--task", task)
    assert code == 1 and out == ""
    assert len(err.strip().splitlines()) == 1
    assert err.startswith("htnexec: error: ") and message in err


def test_show_on_files_with_errors_reports_them(capsys, tmp_path):
    f = tmp_path / "bad.schema"
    f.write_text("schema(store(Box), <(take(Box), true)>, Box.stored).\n")
    code, _, err = run(capsys, "show", str(f), "--task", "store(b1)")
    assert code == 1
    assert err.startswith(f"{f}:1:22: error: subtask take/1 names no schema")


def test_check_of_a_folder_without_schema_files_is_an_error(tmp_path, capsys):
    from htnexec.cli import main

    assert main(["check", str(tmp_path)]) == 1
    assert "no .schema files" in capsys.readouterr().err


def test_show_to_an_unwritable_path_is_a_clear_error(tmp_path, capsys):
    from pathlib import Path

    from htnexec.cli import main

    store = str(Path(__file__).resolve().parents[2] / "tasks" / "store.schema")
    code = main(["show", store, "--task", "store(b1)", "--out", str(tmp_path / "no" / "x.txt")])
    err = capsys.readouterr().err
    assert code == 1 and "cannot write" in err and "Traceback" not in err
