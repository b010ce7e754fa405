"""The three strategies: what each takes first, and the pillars the stable one counts."""

from __future__ import annotations

import json

import numpy as np
import pytest

from depal.cli import main
from depal.selection import select
from depal.selection.generator import generate_pallet
from depal.selection.graph import build_graph
from depal.selection.stability import PillarCounter
from depal.selection.strategies import Strategy, Surroundings

from .conftest import EXAMPLES, box


def test_h_only_ignores_requests_and_h_plus_l_follows_them() -> None:
    pallet = generate_pallet(3)
    deep = min(pallet.boxes, key=lambda b: b.center[2]).id
    plain = select(pallet, {}, 0.9).order
    assert select(pallet, {deep: 1.0}, 0.9, strategy="h_only").order == plain
    assert select(pallet, {deep: 1.0}, 0.9, strategy=Strategy.H_PLUS_L).order != plain


def _empty(pallet, strategy: str, requests: dict[str, float], w: float = 0.9) -> list[str]:
    left = {b.id: b for b in pallet.boxes}
    order = []
    pending = dict(requests)
    while left:
        chosen = select(list(left.values()), pending, w, strategy=strategy).selected
        assert chosen is not None
        order.append(chosen)
        del left[chosen]
        pending.pop(chosen, None)
    return order


@pytest.mark.parametrize("seed", [1, 4, 7])
def test_stable_takes_exactly_the_blockers_before_the_requested_case(seed: int) -> None:
    pallet = generate_pallet(seed)
    target = min(pallet.boxes, key=lambda b: b.center[2]).id  # on the floor, deep in
    blockers = build_graph(pallet.boxes).blocking(target)
    order = _empty(pallet, "stable", {target: 0.3})
    served = order.index(target)
    assert set(order[:served + 1]) == blockers  # nothing else first: the fewest removals
    assert served <= _empty(pallet, "h_plus_l", {target: 0.3}).index(target)


def test_with_no_request_open_stable_takes_a_pillar_top_first() -> None:
    # a two-case column standing alone, and a lower case that h would take first
    base = box("base", (1.0, 0.5, 0.0), (1.3, 0.8, 0.3))
    top = box("top", (1.0, 0.5, 0.3), (1.3, 0.8, 0.6))
    front = box("front", (0.6, -1.0, 0.0), (0.9, -0.7, 0.9))
    boxes = [base, top, front]
    assert PillarCounter(boxes).count(["base", "top", "front"]) == 1
    assert select(boxes, {}, 0.5, strategy="h_only").selected == "front"
    assert select(boxes, {}, 0.5, strategy="stable").selected == "top"


def test_pillars_counted_around_a_case_agree_with_the_whole_count() -> None:
    for seed in range(12):
        pallet = generate_pallet(seed)
        graph = build_graph(pallet.boxes)
        around, whole = Surroundings(graph), PillarCounter(pallet.boxes)
        ids = [b.id for b in pallet.boxes]
        rng = np.random.default_rng(seed)
        for _ in range(10):
            gone = set(rng.choice(len(ids), size=int(rng.integers(0, len(ids) - 1)),
                                  replace=False).tolist())
            left = [ids[i] for i in range(len(ids)) if i not in gone]
            i = int(rng.choice([k for k in range(len(ids)) if k not in gone]))
            expected = whole.count([x for x in left if x != ids[i]]) - whole.count(left)
            assert around.pillars_after(i, gone) == expected


def test_depal_select_takes_a_strategy(capsys) -> None:
    pallet = str(EXAMPLES / "case2.json")
    assert main(["select", "--pallet", pallet, "--request", "b1:0.2", "--w", "0.2",
                 "--strategy", "stable", "--json", "-"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["selected"] == "b7"  # b7 rests on b1: the only blocker, taken first
    assert main(["select", "--pallet", pallet, "--strategy", "fast"]) == 2
    assert "invalid choice" in capsys.readouterr().err


def test_the_stability_experiment_without_physics(capsys) -> None:
    assert main(["experiment", "stability", "--runs", "3", "--no-physics", "--jobs", "1",
                 "--weights", "0.5,0.9", "--json", "-"]) == 0
    data = json.loads(capsys.readouterr().out)
    rows = {row["arm"]: row for row in data["arms"]}
    assert list(rows) == ["h only", "h+l w=0.5", "h+l w=0.9", "stable"]
    stable, fast = rows["stable"], rows["h+l w=0.9"]
    assert stable["actions_to_request"]["n"] == fast["actions_to_request"]["n"] > 0
    assert stable["actions_to_request"]["avg"] <= fast["actions_to_request"]["avg"]
    assert stable["pillars_per_state"]["avg"] <= fast["pillars_per_state"]["avg"]
    assert data["physics"] is False
    assert main(["experiment", "stability", "--strategies", "h_only,nope"]) == 2


def test_a_run_keeps_its_strategy_across_a_resume(tmp_path) -> None:
    from depal.run import DepalletizingRun, RunConfig, RunError

    db = tmp_path / "r.sqlite"
    with DepalletizingRun(RunConfig(db=db, boxes=3, strategy="stable", max_stores=1),
                          warn=lambda text: None) as job:
        assert job.run().stored == 1
    with DepalletizingRun(RunConfig(db=db, resume=True), warn=lambda text: None) as job:
        assert job.loop.strategy == "stable"
        assert job.run().ok
    with pytest.raises(RunError, match="strategy 'fast': one of h_only, h_plus_l, stable"):
        DepalletizingRun(RunConfig(strategy="fast"), warn=lambda text: None)


def test_the_command_line_spells_every_strategy() -> None:
    from depal.cli.run import STRATEGIES

    assert tuple(s.value for s in Strategy) == STRATEGIES
