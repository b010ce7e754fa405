"""Emphasis: the optional third element of a subtask entry, and arbitration by it."""

from __future__ import annotations

import json

import pytest

from htnexec import (
    EventKind,
    EventRecorder,
    Executive,
    Repository,
    SchemaError,
    SimClock,
    primitive,
)
from htnexec.cli import main
from htnexec.display import to_json, to_text
from htnexec.language import format_schemata
from htnexec.parser import parse_schemata
from htnexec.recording import JsonlLog, load_log

TASKS = """
schema(job(X), <(work(X), true, X.priority)>, X.done).
schema(routine(X), <(work(X), true)>, X.done).
schema(urgent(X), <(job(X), true, 1 + X.priority * 2)>, X.done).
schema(work(X), <>, X.done).
"""


@primitive(resources=("arm",))
def work(ctx):
    yield 1.0
    ctx.world.set(ctx.args[0], "done", True)


def _executive(margin=None, **world):
    ex = Executive(Repository.from_text(TASKS), backends=[{"work": work}], clock=SimClock(),
                   emphasis_margin=margin)
    for box, p in world.items():
        ex.world.set(box, "priority", p)
    rec = EventRecorder()
    ex.subscribe(rec)
    return ex, rec


@pytest.mark.parametrize("text", [
    "schema(a(X), <(b(X), true, 0.5)>, true).",
    "schema(a(X), <(b(X), X.ok, X.priority * 2 + 1)>, true).",
    "schema(a(X), <(b(X), true, (1 + X.p) * (X.q - 0.5) / 2)>, true).",
    "schema(a(X), <(b(X), true, 0 - X.p)>, true).",
])
def test_an_emphasis_parses_and_prints_back_the_same(text):
    schemata = parse_schemata(text)
    again = parse_schemata(format_schemata(schemata))
    assert again == schemata and schemata[0].entries[0].emphasis is not None


def test_an_emphasis_may_only_read_the_schema_parameters():
    with pytest.raises(SchemaError, match="variable Y in the emphasis of b"):
        Repository.from_text("schema(a(X), <(b(X), true, Y.p)>, true). schema(b(X), <>, true).")


def test_waiters_are_served_by_emphasis_then_tree_order():
    ex, rec = _executive(a=0.0, b=0.2, c=0.9, d=0.2)
    for box in "abcd":
        ex.allocate(f"job({box})")
    assert ex.run(max_ticks=100).ok
    assert rec.started() == ["work(c)", "work(b)", "work(d)", "work(a)"]  # all ready at once


def test_a_nodes_emphasis_adds_its_parents():
    ex, rec = _executive(a=0.5, b=0.0, c=0.0)
    ex.allocate("job(a)")
    ex.tick()  # work(a) has the arm
    ex.allocate("routine(c)")  # emphasis 0
    urgent = ex.allocate("urgent(b)")  # 1 + 0 * 2 (urgent's entry), + 0 (job's): 1
    ex.tick()
    assert urgent.find("work(b)").emphasis == pytest.approx(1.0)
    assert ex.run(max_ticks=100).ok
    assert rec.started() == ["work(a)", "work(b)", "work(c)"]


def test_emphasis_follows_the_world():
    ex, rec = _executive(a=0.0, b=0.1, c=0.2)
    ex.allocate("job(a)")
    ex.tick()  # a runs
    ex.allocate("job(b)")
    ex.allocate("job(c)")
    ex.tick()  # b and c wait; c has more emphasis
    ex.world.set("b", "priority", 0.9)  # now b has
    assert ex.run(max_ticks=100).ok
    assert rec.started() == ["work(a)", "work(b)", "work(c)"]


def test_without_a_margin_a_running_holder_is_never_preempted():
    ex, rec = _executive(a=0.0, c=5.0)
    ex.allocate("job(a)")
    ex.tick()
    ex.allocate("job(c)")
    assert ex.run(max_ticks=100).ok
    assert not rec.of(EventKind.CANCELLED)


def test_with_a_margin_a_holder_is_preempted_by_a_waiter_that_outranks_it():
    ex, rec = _executive(margin=0.5, a=0.1, b=0.4, c=0.9)
    ex.allocate("job(a)")
    ex.tick()
    ex.allocate("job(b)")  # 0.4 - 0.1 < 0.5: waits
    ex.tick()
    ex.tick()
    assert not rec.of(EventKind.CANCELLED)
    ex.allocate("job(c)")  # 0.9 - 0.1 > 0.5: takes the arm
    assert ex.run(max_ticks=100).ok
    (cancel,) = rec.of(EventKind.CANCELLED)
    assert cancel.path == "job(a)/work(a)" and "emphasis 0.9 > 0.1 + margin 0.5" in cancel.reason
    assert rec.started() == ["work(a)", "work(c)", "work(b)", "work(a)"]


def test_show_the_log_and_the_tree_carry_the_emphasis(tmp_path, capsys):
    f = tmp_path / "t.schema"
    f.write_text(TASKS)
    w = tmp_path / "w.json"
    w.write_text('{"a": {"priority": 0.25}}')
    assert main(["show", str(f), "--task", "job(a)", "--world", str(w), "--format", "json"]) == 0
    node = json.loads(capsys.readouterr().out)["root"]["children"][0]
    assert node["emphasis"] == "a.priority" and node["emphasis_value"] == 0.25
    ex, rec = _executive(a=0.25)
    with open(tmp_path / "e.jsonl", "w") as log:
        ex.subscribe(JsonlLog(log, executive=ex, tasks=["job(a)"]))
        tree = ex.allocate("job(a)")
        ex.run(max_ticks=50)
    _, events = load_log(str(tmp_path / "e.jsonl"))
    started = next(e for e in events if e.kind is EventKind.STARTED)
    assert started.data["emphasis"] == 0.25
    assert "⚑ a.priority = 0.25" in to_text(tree)
    assert to_json(tree)
