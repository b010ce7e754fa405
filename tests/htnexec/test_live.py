"""The live view (htnexec.view.LiveView) rendered at fixed states, and its line mode."""

from __future__ import annotations

import io
import re
from pathlib import Path

import pytest
from rich.console import Console

from htnexec import Executive, NodeState, Repository, SimClock, primitive
from htnexec.view import LiveView

from .cell_double import make_cell

S = NodeState
ROOT = Path(__file__).resolve().parents[2]
ANSI = re.compile(r"\x1b\[")


@pytest.fixture(scope="module")
def repo():
    return Repository.load(ROOT / "tasks" / "store.schema")


def recording(width: int = 160, height: int = 50) -> Console:
    # no_color=False: conftest sets NO_COLOR for the CLI tests; these assert on colours.
    return Console(record=True, width=width, height=height, force_terminal=True,
                   color_system="standard", no_color=False, file=io.StringIO())


def styled(ansi: str, text: str, colour: int) -> bool:
    """Whether ``text`` is printed right after an SGR sequence that sets ``colour``."""
    return re.search(r"\x1b\[(?:\d+;)*" + str(colour) + r"(?:;\d+)*m" + re.escape(text),
                     ansi) is not None


GREEN, BLUE, RED, YELLOW, MAGENTA = 32, 34, 31, 33, 35


def two_boxes(repo, steps=3):
    """store(b1) and store(b2) on one arm: b2's approach waits while b1's runs."""
    prims, _ = make_cell(recognised={"b1", "b2"}, steps=steps)
    ex = Executive(repo, backends=[prims], clock=SimClock(step=0.1))
    ex.world.set("b1", "known", True)
    ex.world.set("b2", "known", True)
    t1 = ex.allocate("store(b1)")
    t2 = ex.allocate("store(b2)")
    return ex, t1, t2


def draw(view: LiveView, width: int = 160, height: int = 50) -> tuple[str, str]:
    console = recording(width, height)
    console.print(view.render(width, height))
    return console.export_text(clear=False), console.export_text(styles=True)


def test_waiting_running_enabled_disabled_accomplished_in_fig3_colours(repo):
    ex, t1, t2 = two_boxes(repo)
    view = LiveView(ex, recording(), watch="events")
    ex.subscribe(view)  # what start() does in a terminal
    for _ in range(2):
        ex.tick()
    # b1's approach holds the arm; b2's approach waits for it; query runs beside (network)
    assert t1.find("kr60_approach(b1)").state is S.RUNNING
    assert t2.find("kr60_approach(b2)").state is S.WAITING
    text, ansi = draw(view)
    assert "kr60_approach(b2)  waiting for arm (held by kr60_approach(b1) in store(b1))" in text
    assert re.search(r"kr60_approach\(b1\)  running \d+\.\ds [⠋⠙⠹⠸⠼⠴⠦⠧⠇⠏]", text)
    # Fig. 3: green enabled, blue accomplished, red disabled
    assert styled(ansi, "store(b1)", GREEN)
    assert styled(ansi, "check(b1)", BLUE)          # b1 was recognised: known from the start
    assert styled(ansi, "kr60_grasp(b1)", RED)      # b1.approached is false yet
    assert styled(ansi, "kr60_approach(b1)", YELLOW)
    assert styled(ansi, "kr60_approach(b2)", MAGENTA)
    # abstract hollow, concrete solid
    assert "○ take(b1)" in text and "● kr60_grasp(b1)" in text
    # the precondition on the edge, its false literal red
    assert "kr60_grasp(b1)  disabled  [b1.approached]" in text
    assert styled(ansi, "b1.approached", RED)
    # the legend
    assert "○ abstract  ● concrete" in text and "accomplished" in text.splitlines()[-1]


def test_condition_parts_are_coloured_by_their_own_truth(repo):
    ex, t1, _ = two_boxes(repo)
    ex.world.set("b1", "known", False)
    ex.world.set("b1", "taken", True)
    view = LiveView(ex, recording())
    ex.tick()
    text, ansi = draw(view)
    # check(b1)'s edge: b1.taken and not b1.known, both literals true → green
    assert "[b1.taken and not b1.known]" in text
    assert styled(ansi, "b1.taken", GREEN) and styled(ansi, "not b1.known", GREEN)
    # leave(b1)'s edge: b1.taken (true, green) and b1.target (false, red)
    assert styled(ansi, "b1.target", RED)


def test_side_panels_world_resources_events_and_times(repo):
    ex, t1, t2 = two_boxes(repo)
    view = LiveView(ex, recording(), watch="events")
    ex.subscribe(view)
    for _ in range(6):
        ex.tick()
    text, ansi = draw(view)
    assert "world (values the shown conditions read)" in text
    assert re.search(r"b1\.approached = true", text)
    assert "resources" in text and re.search(r"arm\s+kr60_\w+\(b1\) in store\(b1\)", text)
    assert "last 12 events" in text and "started kr60_" in text
    assert "sim 0.60 s" in text and "ticks/s" in text
    assert "conditions of active nodes" in text and "post b1." in text


def test_failed_node_shows_its_reason(repo):
    @primitive(retries=0)
    def kr60_approach(ctx):
        raise RuntimeError("no grasp pose reachable")

    prims, _ = make_cell()
    others = [p for p in prims if p.__htnexec_primitive__.name != "kr60_approach"]
    ex = Executive(repo, backends=[[kr60_approach, *others]], clock=SimClock(step=0.1))
    tree = ex.allocate("store(b1)")
    for _ in range(3):
        ex.tick()
    assert tree.find("kr60_approach(b1)").state is S.FAILED
    text, ansi = draw(LiveView(ex, recording(), keep_finished=4))
    assert "kr60_approach(b1)  failed — RuntimeError: no grasp pose reachable" in text


def test_hundreds_of_nodes_fold_to_the_height_and_keep_active_nodes(repo):
    prims, _ = make_cell(steps=2)
    ex = Executive(repo, backends=[prims], clock=SimClock(step=0.1))
    for i in range(42):
        ex.allocate(f"store(b{i})")
    for _ in range(40):
        ex.tick()
    assert ex.live_nodes > 400
    view = LiveView(ex, recording(160, 40))
    frame = view.render(160, 40)
    text = frame.plain
    assert len(frame.lines) <= 39
    running = [n for n in ex.running]
    assert running, "something holds the arm"
    # every running node (and its tree) is on screen even though most trees are not
    for n in running:
        assert f"{n.call}  running" in text
        assert n.tree.task in text
    assert "not shown" in text or "more line(s)" in text or "folded" in text


def test_accomplished_subtrees_fold_when_space_is_short(repo):
    ex, t1, _ = two_boxes(repo, steps=1)
    for _ in range(8):
        ex.tick()
    assert t1.find("take(b1)").state is S.ACCOMPLISHED
    full = LiveView(ex, recording()).render(160, 50).plain
    assert "kr60_grasp(b1)" in full  # enough room: the whole of Fig. 3
    short = LiveView(ex, recording()).render(160, 22).plain
    assert re.search(r"take\(b1\)  accomplished  ▸ 2 folded", short)
    assert "kr60_grasp(b1)" not in short


def test_focus_draws_only_matching_trees(repo):
    prims, _ = make_cell()
    ex = Executive(repo, backends=[prims], clock=SimClock(step=0.1))
    for i in range(5):
        ex.allocate(f"store(b{i})")
    ex.tick()
    text = LiveView(ex, recording(), focus="store(b3)").render(160, 50).plain
    assert "store(b3)" in text and "store(b1)" not in text
    text = LiveView(ex, recording(), focus="*_approach(b[24])").render(160, 50).plain
    assert "kr60_approach(b2)" in text and "kr60_approach(b4)" in text
    assert "store(b3)" not in text
    active = LiveView(ex, recording(), active_only=True).render(160, 50).plain
    assert "store(b0)" in active  # b0's approach holds the arm; the others wait: all active


def test_polling_view_reports_the_changes_it_saw(repo):
    ex, t1, _ = two_boxes(repo)
    view = LiveView(ex, recording(), watch="poll")
    view.render()
    for _ in range(4):
        ex.tick()
    text = view.render(160, 50).plain
    assert "recent changes (seen by the view)" in text
    assert "→ running" in text or "→ accomplished" in text


def test_auto_watch_polls_on_a_simulated_clock_and_subscribes_on_the_wall(repo):
    ex, _, _ = two_boxes(repo)
    assert LiveView(ex, recording()).watch == "poll"
    wall = Executive(repo, backends=[make_cell()[0]])
    assert LiveView(wall, recording()).watch == "events"


def test_without_a_terminal_it_prints_plain_lines(repo):
    ex, _, _ = two_boxes(repo, steps=1)
    out = io.StringIO()
    console = Console(file=out, width=120)  # a StringIO is no terminal
    with LiveView(ex, console) as view:
        assert view.mode == "lines"
        result = ex.run(max_ticks=500)
    assert result.ok
    text = out.getvalue()
    assert not ANSI.search(text)
    assert "enabled -> running store(b1)/take(b1)/kr60_approach(b1)" in text
    assert "deallocated store(b2) (accomplished)" in text


def test_in_a_terminal_it_redraws_from_its_thread_and_leaves_the_final_frame(repo):
    ex, t1, t2 = two_boxes(repo, steps=1)
    out = io.StringIO()
    console = Console(file=out, width=160, height=50, force_terminal=True,
                      color_system="standard", no_color=False)
    with LiveView(ex, console, fps=50) as view:
        assert view.mode == "live"
        result = ex.run(max_ticks=500)
    assert result.ok and view.frames >= 2
    plain = re.sub(r"\x1b\[[0-9;?]*[A-Za-z]", "", out.getvalue())
    last = plain.rsplit("htnexec ", 1)[-1]
    assert "store(b2)  accomplished" in last and "✔ done" in last


def test_run_live_off_a_terminal_from_the_cli(tmp_path, capsys):
    from htnexec.cli import main

    code = main(["run", str(ROOT / "tasks"), "--task", "store(b1)", "--backend", "loopback",
                 "--live", "--clock", "sim"])
    out = capsys.readouterr().out
    assert code == 0
    assert not ANSI.search(out)
    assert "-> accomplished store(b1)" in out and out.rstrip().endswith("store(b1): accomplished")
