"""The case studies: the trends of Table I, case 2's sequences, pillars, determinism."""

from __future__ import annotations

import json

import numpy as np

from depal.experiments import (
    DirectEngine,
    Modality,
    RequestSpec,
    run_case2,
    run_episode,
    run_table1,
)
from depal.selection.generator import generate_pallet
from depal.selection.pallet import load_pallet
from depal.selection.stability import PillarCounter

from .conftest import EXAMPLES, box


def test_table1_requests_are_met_sooner_with_l() -> None:
    result = run_table1(runs=6, weights=(0.3, 0.9), seed=11)
    rows = result.to_json()["rows"]
    h_only = np.mean([r["h_only"]["avg"] for r in rows])
    h_plus_l = np.mean([r["h_plus_l"]["avg"] for r in rows])
    assert h_plus_l < h_only
    # and the effect grows with w
    assert result.reductions(0.9).mean() > result.reductions(0.3).mean() > 0


def test_table1_same_seed_same_json() -> None:
    first = json.dumps(run_table1(runs=2, weights=(0.5,), seed=3).to_json())
    assert first == json.dumps(run_table1(runs=2, weights=(0.5,), seed=3).to_json())
    assert first != json.dumps(run_table1(runs=2, weights=(0.5,), seed=4).to_json())


def test_both_modalities_store_every_box_and_meet_the_same_requests() -> None:
    pallet = generate_pallet(5)
    episode = run_episode(pallet, 0.5, np.random.default_rng(5), RequestSpec(count=(6, 6)))
    ids = sorted(b.id for b in pallet.boxes)
    for m in Modality:
        assert sorted(episode.sequences[m]) == ids
        assert set(episode.waits[m]) == {box for _, box, _ in episode.requests}
    for step, box_id, _ in episode.requests:
        # a request names a case that is still on both pallets when it arrives
        assert all(box_id not in episode.sequences[m][:step] for m in Modality)


def test_h_only_ignores_requests() -> None:
    pallet = generate_pallet(2)
    quiet = DirectEngine(pallet, 0.9, Modality.H_ONLY)
    asked = DirectEngine(pallet, 0.9, Modality.H_ONLY)
    asked.request(pallet.boxes[0].id, 1.0)
    assert [quiet.store_next() for _ in range(10)] == [asked.store_next() for _ in range(10)]


def test_case2_request_moves_b1_two_actions_earlier() -> None:
    result = run_case2(load_pallet(EXAMPLES / "case2.json"), w=0.2, requests={"b1": 0.2})
    h_only, h_plus_l = result.order(Modality.H_ONLY), result.order(Modality.H_PLUS_L)
    assert h_only[-1] == "b1"
    assert h_plus_l.index("b1") == h_only.index("b1") - 2
    assert sorted(h_only) == sorted(h_plus_l)
    # scores are those of the moment each box was chosen; b1 carries the request's priority
    b1 = next(s for s in result.steps[Modality.H_PLUS_L] if s["id"] == "b1")
    assert b1["l"] == 0.2 and b1["s"] == 0.2 * 0.2 + 0.8 * b1["h"]


def test_packaged_case2_is_the_example_file() -> None:
    from importlib.resources import files

    packaged = files("depal").joinpath("data/case2.json").read_text(encoding="utf-8")
    assert json.loads(packaged) == json.loads((EXAMPLES / "case2.json").read_text())


def test_pillars() -> None:
    # a two-box column standing alone is a pillar; a case beside it at its height is not
    base = box("b1", (1.0, 0.0, 0.0), (1.3, 0.3, 0.3))
    top = box("b2", (1.0, 0.0, 0.3), (1.3, 0.3, 0.6))
    neighbour = box("b3", (1.0, 0.32, 0.0), (1.3, 0.6, 0.6))
    lone = box("b4", (2.0, 0.0, 0.0), (2.3, 0.3, 0.3))
    counter = PillarCounter([base, top, neighbour, lone])
    assert counter.count(["b1", "b2", "b4"]) == 1
    assert counter.count(["b1", "b2", "b3", "b4"]) == 0
    assert counter.count(["b1", "b4"]) == 0  # one box is not a stack
