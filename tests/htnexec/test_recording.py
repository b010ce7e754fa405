"""Event logs (JsonlLog) and their replay (ReplayState, htnexec replay)."""

from __future__ import annotations

import io
import json
import re
from pathlib import Path

import pytest
from rich.console import Console

from htnexec import ConfigurationError, EventKind, Executive, Repository, SimClock
from htnexec.cli import main
from htnexec.recording import JsonlLog, ReplayState, load_log, read_log, replay, split_path

from .cell_double import make_cell

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def repo():
    return Repository.load(ROOT / "tasks" / "store.schema")


def logged_run(repo, path: Path, with_executive: bool = True, snapshots: dict | None = None):
    """store(b1) (unrecognised: goes to the reader) and store(b2) (known) on one arm."""
    prims, _ = make_cell(recognised={"b2"}, steps=2)
    ex = Executive(repo, backends=[prims], clock=SimClock(step=0.1))
    ex.world.set("b2", "known", True)
    with open(path, "w", encoding="utf-8") as f:
        ex.subscribe(JsonlLog(f, executive=ex if with_executive else None,
                              tasks=["store(b1)", "store(b2)"]))
        trees = [ex.allocate("store(b1)"), ex.allocate("store(b2)")]
        while ex.trees and ex.ticks < 500:
            ex.tick()
            if snapshots is not None and ex.ticks in snapshots:
                snapshots[ex.ticks] = (ex.clock.now(), {
                    t.id: {n.path: n.state.value for n in t.nodes()} for t in trees})
    return ex, trees


def test_log_has_a_header_and_one_flushed_json_object_per_event(repo, tmp_path):
    log = tmp_path / "ev.jsonl"
    ex, trees = logged_run(repo, log)
    lines = log.read_text().splitlines()
    rows = [json.loads(line) for line in lines]
    head = rows[0]
    assert head["kind"] == "header" and head["format"] == "htnexec-events"
    assert head["tasks"] == ["store(b1)", "store(b2)"] and head["clock"] == "simulated"
    assert head["world"] == {"b2": {"known": True}}
    kinds = {r["kind"] for r in rows[1:]}
    assert kinds >= {"allocated", "state", "started", "finished", "world", "accomplished",
                     "deallocated"}
    for r in rows[1:]:
        assert {"kind", "tick", "time", "wall"} <= r.keys()
        assert EventKind(r["kind"])
    alloc = next(r for r in rows if r["kind"] == "allocated")
    assert alloc["data"]["task"] == "store(b1)"
    node = {d["path"]: d for d in alloc["data"]["nodes"]}
    assert node["store(b1)/check(b1)"] == {
        "path": "store(b1)/check(b1)", "kind": "abstract", "pre": "b1.taken and not b1.known",
        "post": "b1.known"}
    assert node["store(b1)/take(b1)/kr60_grasp(b1)"]["resources"] == ["arm", "gripper"]
    waiting = [r for r in rows if r.get("new") == "waiting"]
    assert waiting and waiting[0]["data"]["resource"] == "arm"
    assert waiting[0]["data"]["holder"].startswith("store(b1)/")
    world = next(r for r in rows if r["kind"] == "world")
    assert ["b2", "known", None, True] in world["data"]["changes"]
    started = next(r for r in rows if r["kind"] == "started")
    assert started["primitive"] == "kr60_approach" and started["data"]["attempt"] == 1


def test_replay_reaches_the_states_the_run_ended_with(repo, tmp_path):
    log = tmp_path / "ev.jsonl"
    ex, trees = logged_run(repo, log)
    assert all(t.status == "accomplished" for t in ex.finished_trees)
    header, events = load_log(str(log))
    state = ReplayState(header)
    for ev in events:
        state.apply(ev)
    for t in ex.finished_trees:
        assert state.states(t.id) == {n.path: n.state.value for n in t.nodes()}
        assert state.trees[t.id].status == t.status == "accomplished"
    assert state.world == ex.world.data
    assert state.holders() == {}


def test_tree_shape_comes_back_from_the_paths_alone(repo, tmp_path):
    """A log written without the executive has no node list: paths are enough."""
    log = tmp_path / "bare.jsonl"
    ex, trees = logged_run(repo, log, with_executive=False)
    state = ReplayState()
    for ev in read_log(str(log)):
        assert "nodes" not in (ev.data or {})
        state.apply(ev)
    for t in trees:
        root = state.trees[t.id].root

        def shape(n):
            return (n.call, [shape(c) for c in n.children])

        def real(n):
            return (n.call, [real(c) for c in n.children or ()])

        assert shape(root) == real(t.root)
        # leaves are concrete (they started), inner nodes abstract
        assert root.children[0].children[0].concrete and not root.children[0].concrete


def test_replay_at_a_moment_shows_the_tree_as_it_was(repo, tmp_path):
    log = tmp_path / "ev.jsonl"
    snaps = {7: None, 15: None}
    logged_run(repo, log, snapshots=snaps)
    header, events = load_log(str(log))
    for tick, (_t, states) in snaps.items():
        state = ReplayState(header)
        for ev in events:
            if ev.tick > tick:
                break
            state.apply(ev)
        for tid, expected in states.items():
            assert state.states(tid) == expected, f"tick {tick}"
    # the CLI's --at, off a terminal: the text tree at that time
    out = io.StringIO()
    t7 = snaps[7][0]
    assert replay(str(log), at=t7 + 0.01, out=out) == 0
    text = out.getvalue()
    expected = snaps[7][1][1]
    for path, st in expected.items():
        call = split_path(path)[-1]
        assert re.search(re.escape(call) + r"  " + st, text), (call, st)


def test_replay_off_a_terminal_prints_lines_then_the_final_tree(repo, tmp_path, capsys):
    log = tmp_path / "ev.jsonl"
    logged_run(repo, log)
    assert main(["replay", str(log)]) == 0
    out = capsys.readouterr().out
    assert "\x1b[" not in out
    assert "enabled -> waiting store(b2)/take(b2)/kr60_approach(b2) for arm (held by" in out
    assert "tree 1 store(b1) [accomplished]" in out
    assert "○ store(b1)  accomplished" in out
    assert "│  └─ ● read_barcode(b1)  accomplished  [b1.at_reader]" in out


def test_replay_in_a_terminal_plays_the_live_view(repo, tmp_path):
    log = tmp_path / "ev.jsonl"
    logged_run(repo, log)
    buf = io.StringIO()
    console = Console(file=buf, width=160, height=50, force_terminal=True)
    assert replay(str(log), speed=0, console=console, fps=50) == 0
    plain = re.sub(r"\x1b\[[0-9;?]*[A-Za-z]", "", buf.getvalue())
    last = plain.rsplit("htnexec replay", 1)[-1]
    assert "store(b2)  accomplished" in last and "✔ done" in last
    assert "[b1.taken and not b1.known]" in last  # conditions came back from the log
    # --at on a terminal draws one frame of that moment
    buf = io.StringIO()
    console = Console(file=buf, width=160, height=50, force_terminal=True)
    replay(str(log), at=0.35, console=console)
    plain = re.sub(r"\x1b\[[0-9;?]*[A-Za-z]", "", buf.getvalue())
    assert "waiting for arm (held by kr60_" in plain


def test_a_killed_run_leaves_a_readable_log(repo, tmp_path):
    log = tmp_path / "ev.jsonl"
    logged_run(repo, log)
    text = log.read_text()
    torn = tmp_path / "torn.jsonl"
    torn.write_text(text[: len(text) - 25])  # the last line cut mid-object
    events = read_log(str(torn))
    assert len(events) == len(read_log(str(log))) - 1
    bad = tmp_path / "bad.jsonl"
    lines = text.splitlines()
    bad.write_text("\n".join([*lines[:3], "{not json", *lines[3:]]) + "\n")
    with pytest.raises(ConfigurationError, match=r"bad.jsonl:4: not an htnexec event"):
        read_log(str(bad))
    with pytest.raises(ConfigurationError, match="cannot read the log"):
        read_log(str(tmp_path / "missing.jsonl"))


def test_cli_run_log_then_replay(tmp_path, capsys):
    log = tmp_path / "run.jsonl"
    code = main(["run", str(ROOT / "tasks"), "--task", "store(b1)", "--backend", "loopback",
                 "--log", str(log)])
    assert code == 0
    capsys.readouterr()
    header, events = load_log(str(log))
    assert header["tasks"] == ["store(b1)"] and header["backends"] == ["loopback"]
    assert main(["replay", str(log)]) == 0
    assert "tree 1 store(b1) [accomplished]" in capsys.readouterr().out


def test_split_path_keeps_quoted_slashes():
    assert split_path('store("a/b")/take("a/b")') == ['store("a/b")', 'take("a/b")']
    assert split_path("tidy") == ["tidy"]
    assert split_path("store(b1)/take(b1)/kr60_grasp(b1)")[-1] == "kr60_grasp(b1)"


def test_replay_forgets_a_pruned_recursive_subtree():
    from htnexec import EventRecorder, Executive, Repository, SimClock
    from htnexec.events import EventKind
    from htnexec.recording import ReplayState

    # swap(a, b) grows swap(b, a) lazily while a.go holds; it is pruned when a.go ends.
    repo = Repository.from_text("""
        schema(swap(A, B), <(swap(B, A), A.go), (hit(A), true)>, A.done).
        schema(hit(A), <>, A.hit).
    """)
    ex = Executive(repo, backends=[{"hit": lambda ctx: None}], clock=SimClock())
    rec = EventRecorder()
    ex.subscribe(rec)
    ex.world.set("a", "go", True)
    ex.allocate("swap(a, b)")
    ex.tick()
    ex.world.set("a", "go", False)
    ex.tick()
    (pruned,) = rec.of(EventKind.PRUNED)
    assert pruned.path == "swap(a, b)/swap(b, a)" and pruned.data["nodes"] == 2
    state = ReplayState()
    for ev in rec.events:
        state.apply(ev)
    (tree,) = state.trees.values()
    assert not [p for p in tree.nodes if p.startswith("swap(a, b)/swap(b, a)/")]
