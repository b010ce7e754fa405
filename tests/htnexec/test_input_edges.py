"""Small edges of input a person meets: each gets a message that helps, and no more."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from htnexec import EventKind, EventRecorder, Executive, Repository, SimClock, TaskError
from htnexec.backends import load_backend
from htnexec.cli import main
from htnexec.errors import BackendError, ConfigurationError
from htnexec.jsonfile import JsonInputError, parse_json, read_json

TASKS = "schema(go(X), <(move(X), true)>, X.moved).\nschema(move(X), <>, X.moved).\n"


def test_an_unknown_task_lists_the_tasks_when_no_name_is_close():
    repo = Repository.from_text(TASKS)
    with pytest.raises(TaskError) as err:
        repo.lookup("nosuchtask", 1)
    assert "None" not in str(err.value) and "go/1" in str(err.value)


def test_a_syntax_error_in_a_huge_one_line_file_quotes_a_window(tmp_path, capsys):
    f = tmp_path / "big.schema"
    f.write_text("schema(go(X), <>, X.moved). " + "x" * 5_000_000 + " ) (")
    code = main(["check", str(f)])
    err = capsys.readouterr().err
    assert code == 1 and f"{f}:1:" in err
    assert len(err) < 2_000


def test_a_fifo_is_named_as_such_and_never_read(tmp_path, capsys):
    fifo = tmp_path / "tasks.schema"
    os.mkfifo(fifo)
    assert main(["check", str(fifo)]) == 1
    assert "not a regular file" in capsys.readouterr().err
    with pytest.raises(JsonInputError, match="is a FIFO"):
        read_json(fifo)


def test_names_with_slashes_survive_paths():
    ex = Executive(Repository.from_text(TASKS), backends=["loopback"], clock=SimClock())
    rec = EventRecorder()
    ex.subscribe(rec)
    ex.allocate('go("a/b")')
    assert ex.run(max_ticks=50).ok
    assert rec.started() == ['move("a/b")']
    assert rec.of(EventKind.STARTED)[0].path == 'go("a/b")/move("a/b")'


def test_a_backend_module_without_the_object_names_the_file_imported(tmp_path, monkeypatch):
    (tmp_path / "json.py").write_text("x = 1\n")  # shadows the standard library's json here
    monkeypatch.chdir(tmp_path)
    monkeypatch.syspath_prepend(str(tmp_path))
    sys.modules.pop("json", None)
    try:
        with pytest.raises(BackendError) as err:
            load_backend("json:primitives")
    finally:
        sys.modules.pop("json", None)
        import json  # noqa: F401  - the real one again
    msg = str(err.value)
    assert str(tmp_path / "json.py") in msg and "current folder is searched first" in msg


@pytest.mark.parametrize("text, said", [
    (b"\xff\xfe{\x00}\x00", "UTF-16"),
    (b"[" * 10_000, "nested too deeply"),
    (b"1" * 5_000, "more than 4,300 digits"),
    (b"[1e999]", "too large for a float"),
    (b"[Infinity]", "Infinity is not a JSON number"),
    (b'{"a": 1', "f.json:1:8: not valid JSON"),
])
def test_the_json_reader_says_what_is_wrong(text, said):
    with pytest.raises(JsonInputError) as err:
        parse_json(text, "f.json")
    assert said in str(err.value) and str(err.value).startswith("f.json")


def test_an_empty_or_foreign_event_log_is_refused(tmp_path):
    from htnexec.recording import load_log

    empty = tmp_path / "e.jsonl"
    empty.write_text("")
    with pytest.raises(ConfigurationError, match="empty"):
        load_log(str(empty))
    junk = tmp_path / "j.jsonl"
    junk.write_text('{"kind": "state", "tick": "x", "time": 0}\n')
    with pytest.raises(ConfigurationError, match="tick must be a whole number"):
        load_log(str(junk))
    proc = subprocess.run([sys.executable, "-m", "htnexec.cli", "replay", str(junk)],
                          capture_output=True, text=True)
    assert proc.returncode == 1 and "Traceback" not in proc.stderr
