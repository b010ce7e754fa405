"""The random pallet generator: plausible, inside the volume, deterministic."""

from __future__ import annotations

from hypothesis import given, settings
from hypothesis import strategies as st

from depal.selection.generator import PalletSpec, generate_pallet
from depal.selection.geometry import extents, interval_overlap
from depal.selection.validation import pallet_problems


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 2**32 - 1))
def test_generated_pallets_are_supported_and_do_not_interpenetrate(seed: int) -> None:
    boxes = generate_pallet(seed).boxes
    assert pallet_problems(boxes) == []
    # the same, checked the slow way, independently of the spatial hashing
    lo, hi = (a.tolist() for a in extents(boxes))
    for i in range(len(boxes)):
        supported = abs(lo[i][2]) <= 0.01
        for j in range(len(boxes)):
            if i == j:
                continue
            over = [interval_overlap(lo[i][k], hi[i][k], lo[j][k], hi[j][k]) for k in range(3)]
            assert not all(o > 1e-3 for o in over), (boxes[i].id, boxes[j].id)
            if over[0] > 1e-3 and over[1] > 1e-3 and abs(lo[i][2] - hi[j][2]) <= 0.01:
                supported = True
        assert supported, boxes[i].id


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 2**32 - 1))
def test_generated_pallets_fill_the_volume_of_case_study_1(seed: int) -> None:
    spec = PalletSpec()
    boxes = generate_pallet(seed, spec).boxes
    lo, hi = extents(boxes)
    assert lo[:, 0].min() >= spec.front_x - 1e-9
    assert hi[:, 0].max() <= spec.front_x + spec.depth_x + 1e-9
    assert abs(lo[:, 1]).max() <= spec.width_y / 2 + 1e-9
    assert hi[:, 2].max() <= spec.height_z + 1e-9
    sizes = hi - lo
    assert sizes[:, :2].max() <= spec.footprint[1] + 1e-9
    assert sizes[:, 2].min() >= spec.min_case_height - 1e-9
    assert 15 <= len(boxes) <= 100


def test_same_seed_same_pallet() -> None:
    assert generate_pallet(7) == generate_pallet(7)
    assert generate_pallet(7) != generate_pallet(8)


def test_barcodes_are_valid_ean13() -> None:
    for b in generate_pallet(1).boxes:
        digits = [int(c) for c in b.barcode or ""]
        assert len(digits) == 13
        assert sum(d * (3 if i % 2 else 1) for i, d in enumerate(digits)) % 10 == 0
