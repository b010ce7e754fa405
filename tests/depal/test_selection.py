"""Algorithm 1: order by s with ties by id, the first graspable box, pluggable grasping."""

from __future__ import annotations

from collections.abc import Sequence

from depal.selection import select
from depal.selection.algorithm1 import SelectionJSON
from depal.selection.cases import Box, GraspMode
from depal.selection.graph import DependencyGraph
from depal.selection.grasping import geometric_grasp
from depal.selection.pallet import load_pallet

from .conftest import EXAMPLES, box


def test_ties_are_broken_by_id_as_strings() -> None:
    # mirror images: equal h; "b10" < "b9" as strings
    boxes = [
        box("b9", (1.0, 0.2, 0.0), (1.4, 0.5, 0.3)),
        box("b10", (1.0, -0.5, 0.0), (1.4, -0.2, 0.3)),
    ]
    assert select(boxes, w=0.0).order == ["b10", "b9"]


def test_selected_skips_boxes_that_cannot_be_grasped() -> None:
    # b4 is requested, so T(b4) leads the order: b4 and b5 carry boxes and cannot be taken
    result = select(load_pallet(EXAMPLES / "fig5.json"), {"b4": 1.0}, w=0.9, evaluate_all=True)
    assert result.order[:4] == ["b7", "b6", "b5", "b4"]
    graspable = {b.id: b.graspable for b in result.boxes}
    assert graspable == {
        "b1": False,
        "b2": True,
        "b3": True,
        "b4": False,
        "b5": False,
        "b6": True,
        "b7": True,
    }
    assert result.selected == "b7"


def test_first_graspable_box_in_order_is_selected() -> None:
    def not_b7(box: Box, boxes: Sequence[Box], graph: DependencyGraph) -> GraspMode | None:
        return None if box.id == "b7" else geometric_grasp(box, boxes, graph)

    result = select(load_pallet(EXAMPLES / "fig5.json"), {"b4": 1.0}, w=0.9, graspable=not_b7)
    assert result.selected == "b6"
    # as in the paper, the check stops at the first graspable box
    assert [b.id for b in result.boxes if b.graspable is None] == ["b1", "b2", "b3", "b4", "b5"]


def test_grasp_modes() -> None:
    pallet = load_pallet(EXAMPLES / "fig5.json")
    result = select(pallet, w=0.0, evaluate_all=True)
    modes = {b.id: b.grasp for b in result.boxes}
    assert modes["b7"] is GraspMode.VERTICAL
    assert modes["b1"] is None  # carries b2
    # a box under an overhang but free in front is taken from the side
    low = box("b1", (1.0, 0.0, 0.0), (1.3, 0.3, 0.2))
    tall = box("b2", (1.3, 0.0, 0.0), (1.6, 0.3, 0.4))
    roof = box("b3", (1.1, 0.0, 0.4), (1.6, 0.3, 0.5))  # rests on b2, reaches over b1
    modes = {b.id: b.grasp for b in select([low, tall, roof], evaluate_all=True).boxes}
    assert modes == {"b1": GraspMode.HORIZONTAL, "b2": None, "b3": GraspMode.VERTICAL}


def test_no_graspable_box_selects_none() -> None:
    result = select(load_pallet(EXAMPLES / "fig5.json"), graspable=lambda b, bs, g: None)
    assert result.selected is None and len(result.order) == 7


def test_json_has_exactly_the_contract_keys() -> None:
    data = select(load_pallet(EXAMPLES / "fig5.json"), {"b4": 0.8}, w=0.5).to_json()
    assert list(data) == ["w", "boxes", "edges", "order", "selected"]
    assert list(data["boxes"][0]) == ["id", "h", "l", "s", "graspable"]
    SelectionJSON.model_validate(data)  # and it follows the published schema


def test_empty_pallet() -> None:
    result = select([], w=0.5)
    assert result.selected is None and result.order == [] and result.edges == []
