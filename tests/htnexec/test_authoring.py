"""Tools for task authors: .schema files as pytest items, scripts, hot reload, highlighting."""

from __future__ import annotations

import json
import re
import subprocess
import sys
import time
from pathlib import Path

import pytest

from htnexec import EventKind, EventRecorder, Executive, Repository, SimClock
from htnexec.testing import ScriptError, TaskRun

ROOT = Path(__file__).resolve().parents[2]
GO = "schema(go(X), <(move(X), true)>, X.moved).\nschema(move(X), <>, X.moved).\n"


def _pytest(folder: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "pytest", "-p", "no:cacheprovider", "-q",
                           str(folder)], capture_output=True, text=True, cwd=folder)


def test_pytest_collects_task_files_and_fails_the_broken_one_at_its_line(tmp_path):
    (tmp_path / "good.schema").write_text(GO)
    (tmp_path / "broken.schema").write_text(GO + "\nschema(bad(X), <(move(X), X.ok>, X.done).\n")
    proc = _pytest(tmp_path)
    out = proc.stdout
    assert proc.returncode == 1, out
    assert "1 failed, 1 passed" in out
    assert re.search(r"broken\.schema:4:\d+: error", out), out


def test_a_clean_folder_passes_and_the_check_can_be_turned_off(tmp_path):
    (tmp_path / "good.schema").write_text(GO)
    assert "1 passed" in _pytest(tmp_path).stdout
    (tmp_path / "broken.schema").write_text("schema(")
    (tmp_path / "pytest.ini").write_text("[pytest]\nhtnexec_check_schema = false\n")
    proc = _pytest(tmp_path)
    assert proc.returncode == 5, proc.stdout  # nothing collected


def test_our_own_task_files_are_test_items():
    proc = subprocess.run([sys.executable, "-m", "pytest", "-q", "--collect-only",
                           str(ROOT / "tasks")], capture_output=True, text=True)
    assert sorted(re.findall(r"(\w+\.schema): 1", proc.stdout)) == [
        "depalletize.schema", "select_box.schema", "store.schema"], proc.stdout


@pytest.mark.parametrize("script, said", [
    ({"mvoe": {}}, "'mvoe' is not a concrete schema of the task files (did you mean move?)"),
    ({"move": {"tiks": 2}}, "move: tiks: Extra inputs are not permitted"),
    ({"move": {"ticks": -1}}, "move: ticks: Input should be greater than or equal to 0"),
    ({"move": {"set": {"{Y}.moved": True}}}, "names {Y}, but move(X) has no parameter Y"),
    ({"move": {"set": {"moved": True}}}, "'moved' is not ENTITY.ATTR"),
])
def test_a_bad_script_is_one_clear_error(script, said):
    with pytest.raises(ScriptError) as err:
        TaskRun.from_text(GO, script)
    assert said in str(err.value)


def test_a_script_file_error_names_the_file_and_line(tmp_path):
    f = tmp_path / "script.json"
    f.write_text('{\n  "move": {"ticks": 1},\n  "grab": {}\n}\n')
    with pytest.raises(ScriptError) as err:
        TaskRun.from_text(GO, str(f))
    assert str(err.value).startswith(f"{f}:3: 'grab' is not a concrete schema")


# ---------------------------------------------------------------- hot reload

V2 = ("schema(go(X), <(prep(X), true), (move(X), X.ready)>, X.moved).\n"
      "schema(prep(X), <>, X.ready).\nschema(move(X), <>, X.moved).\n")


def _slow(seconds):
    def run(ctx):
        yield seconds
        ctx.world.set(ctx.args[0], ctx.name.replace("move", "moved").replace("prep", "ready"),
                      True)
    return run


def _executive(tmp_path, text=GO):
    f = tmp_path / "t.schema"
    f.write_text(text)
    repo = Repository.load(str(f))
    ex = Executive(repo, backends=[{"move": _slow(5.0), "prep": _slow(1.0)}], clock=SimClock())
    rec = EventRecorder()
    ex.subscribe(rec)
    return f, ex, rec


def test_a_reload_with_errors_keeps_the_running_version(tmp_path):
    f, ex, rec = _executive(tmp_path)
    tree = ex.allocate("go(a)")
    ex.tick()
    f.write_text(GO + "schema(oops(X), <(move(X), X.ok>, X.done).\n")
    result = ex.reload()
    assert not result.ok and re.search(r"t\.schema:3:\d+: error", result.errors[0])
    (ev,) = rec.of(EventKind.RELOADED)
    assert ev.data["ok"] is False
    assert ex.run(max_ticks=100).ok and tree.root.state == "accomplished"


def test_after_a_clean_reload_new_trees_use_the_new_schemata_and_live_ones_keep_theirs(tmp_path):
    f, ex, rec = _executive(tmp_path)
    old = ex.allocate("go(a)")
    ex.tick()  # move(a) is running
    f.write_text(V2)
    assert ex.reload().ok
    new = ex.allocate("go(b)")
    assert [c.call for c in old.root.children] == ["move(a)"]
    assert [c.call for c in new.root.children] == ["prep(b)", "move(b)"]
    assert ex.run(max_ticks=100).ok
    assert old.root.state == "accomplished" and new.root.state == "accomplished"


def test_regrounding_keeps_a_running_primitive_whose_node_still_exists(tmp_path):
    f, ex, rec = _executive(tmp_path, V2)
    ex.world.set("a", "ready", True)
    ex.allocate("go(a)")
    ex.tick()  # move(a) running (prep(a) is accomplished)
    f.write_text(V2.replace("(prep(X), true), ", "(prep(X), true), (note(X), true), ")
                 + "schema(note(X), <>, X.noted).\n")
    ex.backends[0].primitives["note"] = ex.backends[0].primitives["prep"]  # a new primitive
    result = ex.reload(reground=True)
    assert result.ok and result.cancelled == []
    (tree,) = ex.trees.values()
    assert tree.find("move(a)").job is not None  # the very same motion goes on
    assert [e.kind for e in rec.of(EventKind.STARTED)].count(EventKind.STARTED) == 1
    assert ex.run(max_ticks=100).ok
    assert len([e for e in rec.of(EventKind.STARTED) if e.path.endswith("move(a)")]) == 1


def test_regrounding_cancels_a_running_primitive_whose_node_is_gone(tmp_path):
    f, ex, rec = _executive(tmp_path, V2)
    ex.allocate("go(a)")
    ex.tick()  # prep(a) running
    f.write_text(GO)  # prep is gone
    result = ex.reload(reground=True)
    assert result.ok and result.cancelled == ["go(a)/prep(a)"]
    (cancel,) = rec.of(EventKind.CANCELLED)
    assert cancel.path == "go(a)/prep(a)" and "regrounded" in cancel.reason
    assert ex.run(max_ticks=100).ok


def test_htnexec_run_watch_reloads_a_changed_file_and_refuses_a_broken_one(tmp_path):
    f = tmp_path / "t.schema"
    f.write_text(GO)
    (tmp_path / "slowarm.py").write_text(
        "def move(ctx):\n    yield 2.5\n    ctx.world.set(ctx.args[0], 'moved', True)\n"
        "primitives = {'move': move}\n")
    proc = subprocess.Popen(
        [sys.executable, "-m", "htnexec.cli", "run", "t.schema", "--task", "go(a)",
         "--backend", "slowarm:primitives", "--watch", "--clock", "wall"],
        cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    time.sleep(0.8)
    f.write_text(GO + "schema(oops(X), <(move(X), X.ok>, X.done).\n")
    time.sleep(1.0)
    f.write_text(GO + "% a comment\n")
    out, err = proc.communicate(timeout=30)
    assert proc.returncode == 0, err
    assert "go(a): accomplished" in out
    assert "refused" in out and "ok" in out.split("refused", 1)[1]
    assert "do not check; the running version is kept" in err and "t.schema:3:" in err


# ---------------------------------------------------------------- highlighting

def test_the_pygments_lexer_reads_every_task_file_without_error_tokens():
    from pygments.lexers import get_lexer_for_filename
    from pygments.token import Error, Keyword, Name, Operator

    lexer = get_lexer_for_filename("store.schema")
    for f in (ROOT / "tasks").glob("*.schema"):
        tokens = list(lexer.get_tokens(f.read_text(encoding="utf-8")))
        assert not [v for t, v in tokens if t in Error], f
    toks = [(t, v) for t, v in lexer.get_tokens("schema(a(X), ⟨(b(X), X.ok ∧ ¬ c.on)⟩, true).")
            if v.strip()]
    assert (Keyword.Declaration, "schema") in toks and (Name.Function, "b") in toks
    assert (Name.Variable, "X") in toks and (Name.Constant, "c") in toks
    assert (Operator, "∧") in toks and (Operator, "⟨") in toks


def test_the_textmate_grammar_covers_every_character_of_the_task_files():
    grammar = json.loads((ROOT / "editors/vscode/syntaxes/schema.tmLanguage.json").read_text())
    manifest = json.loads((ROOT / "editors/vscode/package.json").read_text())
    assert manifest["contributes"]["grammars"][0]["scopeName"] == grammar["scopeName"]

    def flat(entry):
        if "patterns" in entry:
            for p in entry["patterns"]:
                yield from flat(p)
        elif "include" in entry:
            yield from flat(grammar["repository"][entry["include"][1:]])
        else:
            yield re.compile(entry["match"], re.M), entry.get("name") or "captures"

    rules = [r for top in grammar["patterns"] for r in flat(top)]
    for f in (ROOT / "tasks").glob("*.schema"):
        text = f.read_text(encoding="utf-8")
        i = 0
        while i < len(text):
            if text[i].isspace():
                i += 1
                continue
            hit = next((m for rx, _ in rules if (m := rx.match(text, i)) and m.end() > i), None)
            assert hit is not None, f"{f.name}: nothing matches {text[i:i + 20]!r}"
            i = hit.end()
