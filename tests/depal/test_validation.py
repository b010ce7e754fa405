"""Every way a PALLET.json can be wrong, each reported as one line naming box and field."""

from __future__ import annotations

import json

import pytest

from depal.errors import DataError
from depal.selection import select
from depal.selection.cases import make_requests
from depal.selection.pallet import load_pallet, parse_pallet

from .conftest import box


def good(box_id: str = "b1", **changes: object) -> dict[str, object]:
    data: dict[str, object] = {"id": box_id, "size": [0.4, 0.3, 0.2], "center": [1.2, 0.0, 0.1]}
    data.update(changes)
    return data


def problems(boxes: list[dict[str, object]]) -> list[str]:
    with pytest.raises(DataError) as caught:
        parse_pallet({"boxes": boxes})
    return caught.value.problems


def test_a_valid_pallet_parses_with_optional_fields() -> None:
    pallet = parse_pallet({"boxes": [good(barcode="8001234567890", weight=7.5, yaw=0.0)]})
    assert pallet.boxes[0].barcode == "8001234567890"
    assert pallet.boxes[0].weight == 7.5


@pytest.mark.parametrize("value", [0, -0.1])
def test_non_positive_size_names_box_and_index(value: float) -> None:
    assert problems([good("b3", size=[0.4, 0.3, value])]) == ["box b3: size[2] must be > 0"]


def test_missing_and_unknown_fields() -> None:
    found = problems([{"id": "b2", "size": [0.4, 0.3, 0.2], "centre": [1, 0, 0.1]}])
    assert found == ["box b2: missing field 'center'", "box b2: unknown field 'centre'"]


def test_a_box_without_id_is_named_by_position() -> None:
    assert problems([good(), {"size": [0.4, 0.3, 0.2], "center": [2, 0, 0.1]}]) == [
        "box #2: missing field 'id'"
    ]


def test_wrong_types_and_lengths() -> None:
    found = problems([good("b1", size=[0.4, 0.3]), good("b2", center=[1, "a", 0.1])])
    assert found == ["box b1: size must have 3 items", "box b2: center[1] must be a number"]


def test_duplicate_ids() -> None:
    found = problems([good("b1"), good("b1", center=[2.0, 0.0, 0.1])])
    assert found == ["box b1: duplicate id (2 boxes have it)"]


def test_interpenetrating_boxes() -> None:
    found = problems([good("b1"), good("b2", center=[1.3, 0.1, 0.1])])
    assert len(found) == 1
    assert found[0].startswith("box b2: interpenetrates box b1 (overlap 300 x 200 x 200 mm")


def test_overlap_of_one_millimetre_is_contact_not_interpenetration() -> None:
    parse_pallet({"boxes": [good("b1"), good("b2", center=[1.5995, 0.0, 0.1])]})


def test_yawed_boxes_apart_are_not_interpenetrating() -> None:
    # two diamonds whose bounding boxes overlap but whose shapes do not
    diamond = {"size": [0.2, 0.2, 0.2], "yaw": 0.7853981633974483}
    parse_pallet(
        {
            "boxes": [
                {"id": "b1", "center": [1.0, 0.0, 0.1], **diamond},
                {"id": "b2", "center": [1.0 + 0.2829, 0.0, 0.1], **diamond},
            ]
        }
    )


def test_floating_box() -> None:
    found = problems([good("b1"), good("b2", center=[1.2, 0.0, 0.35])])
    assert found == [
        "box b2: floats: its bottom at z=0.250 m is neither on the floor nor within 1 cm of "
        "another box's top"
    ]


def test_box_resting_within_a_centimetre_is_supported() -> None:
    parse_pallet({"boxes": [good("b1"), good("b2", center=[1.3, 0.1, 0.305])]})


def test_box_on_top_of_nothing_but_beside_its_support_floats() -> None:
    # its bottom is at the neighbour's top height but the footprints do not overlap
    found = problems([good("b1"), good("b2", center=[1.6, 0.0, 0.3])])
    assert found[0].startswith("box b2: floats")


def test_box_below_the_floor() -> None:
    found = problems([good("b1", center=[1.2, 0.0, 0.05])])
    assert found == ["box b1: bottom at z=-0.050 m is below the floor (z=0)"]


def test_every_problem_is_reported_at_once() -> None:
    found = problems([good("b1"), good("b1", center=[2, 0, 0.1]), good("b3", center=[3, 0, 0.5])])
    assert len(found) == 2


def test_file_errors(tmp_path) -> None:
    with pytest.raises(DataError, match="cannot read"):
        load_pallet(tmp_path / "missing.json")
    bad = tmp_path / "bad.json"
    bad.write_text('{"boxes": [')
    with pytest.raises(DataError, match=r"not valid JSON: .* \(line 1, column 12\)"):
        load_pallet(bad)
    not_object = tmp_path / "list.json"
    not_object.write_text(json.dumps([1, 2]))
    with pytest.raises(DataError, match="pallet: "):
        load_pallet(not_object)


def test_request_priority_out_of_range() -> None:
    with pytest.raises(DataError) as caught:
        make_requests({"b1": 1.5, "b2": -0.1})
    assert caught.value.problems == [
        "request b1: priority 1.5 must be in [0, 1]",
        "request b2: priority -0.1 must be in [0, 1]",
    ]


def test_request_for_a_box_not_on_the_pallet() -> None:
    boxes = [box("b1", (1, 0, 0), (1.4, 0.3, 0.2))]
    with pytest.raises(DataError) as caught:
        select(boxes, {"b9": 0.5})
    assert caught.value.problems == ["request b9: box not on the pallet"]


@pytest.mark.parametrize("w", [-0.1, 1.01])
def test_weight_out_of_range(w: float) -> None:
    boxes = [box("b1", (1, 0, 0), (1.4, 0.3, 0.2))]
    with pytest.raises(DataError) as caught:
        select(boxes, {}, w)
    assert caught.value.problems == [f"w: {w!r} must be in [0, 1]"]
