"""`htnexec run` as a user runs it: backends by MODULE:OBJECT or plugin name, exit codes."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

from htnexec.cli import main

ROOT = Path(__file__).resolve().parents[2]
STORE = str(ROOT / "tasks" / "store.schema")


def test_run_with_the_loopback_plugin_accomplishes_the_store_task(capsys):
    code = main(["run", STORE, "--task", "store(b1)", "--backend", "loopback", "--clock", "sim"])
    out = capsys.readouterr().out
    assert code == 0
    assert "store(b1): accomplished" in out
    assert "enabled -> running store(b1)/take(b1)/kr60_approach(b1)" in out
    assert "\x1b[" not in out  # no escape codes off a terminal


def test_run_with_a_module_backend_in_the_working_directory(tmp_path):
    # As docs/executive.md ("Backends") says: a plain dict of functions is a backend.
    (tmp_path / "mybackend.py").write_text(
        "def kr60_grasp(ctx):\n"
        "    (box,) = ctx.args\n"
        "    ctx.world.set(box, 'taken', True)\n"
        "\n"
        "def kr60_approach(ctx):\n"
        "    for _ in range(3):\n"
        "        yield\n"
        "    ctx.world.set(ctx.args[0], 'approached', True)\n"
        "\n"
        "primitives = {'kr60_grasp': kr60_grasp, 'kr60_approach': kr60_approach}\n"
    )
    (tmp_path / "t.schema").write_text(
        "schema(take(Box), <(kr60_approach(Box), true), (kr60_grasp(Box), Box.approached)>,"
        " Box.taken).\n"
        "schema(kr60_approach(Box), <>, Box.approached).\n"
        "schema(kr60_grasp(Box), <>, Box.taken).\n"
    )
    log = tmp_path / "events.jsonl"
    proc = subprocess.run(
        [sys.executable, "-m", "htnexec.cli", "run", "t.schema", "--task", "take(b1)",
         "--backend", "mybackend:primitives", "--log", str(log)],
        cwd=tmp_path, capture_output=True, text=True,
    )
    assert proc.returncode == 0, proc.stderr
    assert "take(b1): accomplished" in proc.stdout
    kinds = [json.loads(line)["kind"] for line in log.read_text().splitlines()]
    # the first line is the log's header (tasks, clock, world); then the events
    assert kinds[:2] == ["header", "allocated"] and "deallocated" in kinds


def test_run_with_a_backend_that_cannot_be_imported(capsys):
    code = main(["run", STORE, "--task", "store(b1)", "--backend", "nosuch:x"])
    err = capsys.readouterr().err
    assert code == 1
    assert "cannot import module 'nosuch'" in err and "Traceback" not in err


def test_run_fails_with_exit_1_when_a_task_fails(tmp_path, capsys):
    (tmp_path / "t.schema").write_text("schema(fetch(X), <>, X.held).\n")
    (tmp_path / "never.py").write_text("def fetch(ctx):\n    pass\nprimitives = {'fetch': fetch}\n")
    sys.path.insert(0, str(tmp_path))
    try:
        code = main(["run", str(tmp_path / "t.schema"), "--task", "fetch(x)",
                     "--backend", "never:primitives", "--clock", "sim"])
    finally:
        sys.path.remove(str(tmp_path))
    out = capsys.readouterr().out
    assert code == 1
    assert "fetch(x): failed" in out


def test_run_stops_at_max_ticks_with_exit_1(tmp_path, capsys):
    (tmp_path / "t.schema").write_text("schema(wait(X), <>, X.done).\n")
    (tmp_path / "slow.py").write_text(
        "def wait(ctx):\n    while True:\n        yield\nprimitives = {'wait': wait}\n"
    )
    sys.path.insert(0, str(tmp_path))
    try:
        code = main(["run", str(tmp_path / "t.schema"), "--task", "wait(x)",
                     "--backend", "slow:primitives", "--max-ticks", "5", "--clock", "sim"])
    finally:
        sys.path.remove(str(tmp_path))
    captured = capsys.readouterr()
    assert code == 1 and "--max-ticks" in captured.err
