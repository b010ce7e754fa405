"""h, l and s (the paper's Eqs. 1-3, docs/selection.md), computed by hand."""

from __future__ import annotations

import pytest

from depal.selection.cases import Request
from depal.selection.graph import build_graph
from depal.selection.pallet import load_pallet
from depal.selection.scores import combined_score, position_priority, request_priority

from .conftest import EXAMPLES, box


def test_h_by_hand() -> None:
    boxes = [
        box("b1", (1.0, -0.6, 0.0), (1.4, -0.2, 0.3)),  # centre (1.2, -0.4, 0.15)
        box("b2", (1.4, 0.0, 0.0), (1.8, 0.2, 0.5)),  # centre (1.6, 0.1, 0.25): x_max
    ]
    h = position_priority(boxes)
    assert h["b1"] == pytest.approx(0.4 / 7 + 2 / 7 * 0.4 + 4 / 7 * 0.15)
    assert h["b2"] == pytest.approx(0.1 / 7 + 0.0 + 4 / 7 * 0.25)


def test_h_prefers_high_then_front_then_sides() -> None:
    high = box("high", (1.4, -0.1, 0.4), (1.6, 0.1, 0.6))
    front = box("front", (1.0, -0.1, 0.0), (1.2, 0.1, 0.2))
    side = box("side", (1.4, 0.6, 0.0), (1.6, 0.8, 0.2))
    h = position_priority([high, front, side])
    assert h["high"] > h["front"] > h["side"]


def test_l_propagates_to_every_box_blocking_the_request() -> None:
    # Fig. 5: requesting b4 raises the boxes of T(b4) only
    graph = build_graph(load_pallet(EXAMPLES / "fig5.json").boxes)
    l_of = request_priority(graph, [Request(box="b4", priority=0.8)])
    assert l_of == {"b1": 0, "b2": 0, "b3": 0, "b4": 0.8, "b5": 0.8, "b6": 0.8, "b7": 0.8}


def test_l_takes_the_most_important_request_a_box_blocks() -> None:
    graph = build_graph(load_pallet(EXAMPLES / "fig5.json").boxes)
    l_of = request_priority(
        graph, [Request(box="b4", priority=0.3), Request(box="b6", priority=0.9)]
    )
    assert l_of["b7"] == 0.9 and l_of["b6"] == 0.9
    assert l_of["b5"] == 0.3 and l_of["b4"] == 0.3


def test_s_mixes_l_and_h() -> None:
    assert combined_score(h=0.4, l=0.8, w=0.5) == pytest.approx(0.6)
    assert combined_score(h=0.4, l=0.8, w=0.0) == 0.4
    assert combined_score(h=0.4, l=0.8, w=1.0) == 0.8
