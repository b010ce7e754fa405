"""Recognising a held case by the size vision measured and the weight the wrist read."""
from __future__ import annotations

from collections import Counter

import numpy as np

from depal.cell.frames import Pose
from depal.cell.knowledge import Knowledge, products
from depal.selection.cases import Box, GraspMode

MANIFEST = [
    Box(id="a1", barcode="A", size=(0.40, 0.30, 0.25), center=(1.3, 0.0, 0.125), weight=6.0),
    Box(id="a2", barcode="A", size=(0.40, 0.30, 0.25), center=(1.3, 0.4, 0.125), weight=6.0),
    Box(id="b1", barcode="B", size=(0.30, 0.41, 0.25), center=(1.3, -0.4, 0.125), weight=9.0),
    Box(id="c1", barcode="C", size=(0.20, 0.20, 0.30), center=(1.7, 0.0, 0.15), weight=3.0),
]


def _holding(size: tuple[float, float, float], kg: float,
             hidden: tuple[bool, bool, bool, bool] = (False,) * 4) -> Knowledge:
    k = Knowledge()
    k.manifest = products(MANIFEST)
    k.counts = Counter(b.barcode for b in MANIFEST if b.barcode)
    seen = Box(id="x", size=size, center=(1.3, 0.0, 0.5))
    k.hidden["x"] = hidden
    k.hold(seen, Pose(np.eye(3), np.array([1.3, 0.0, 0.65])), GraspMode.VERTICAL)
    k.learn_weight(kg)
    return k


def test_one_product_of_that_size_and_weight_is_the_answer():
    left = {"A": 2, "B": 1, "C": 1}
    # A and B have nearly the same size (B turned): the weight tells them apart
    assert _holding((0.405, 0.295, 0.26), 6.1).identify(left) == "A"
    assert _holding((0.31, 0.40, 0.24), 8.9).identify(left) == "B"
    assert _holding((0.21, 0.19, 0.29), 3.0).identify(left) == "C"


def test_no_answer_when_two_fit_none_fits_or_a_side_was_not_seen():
    left = {"A": 2, "B": 1, "C": 1}
    assert _holding((0.40, 0.30, 0.25), 7.5).identify(left) is None  # no weight fits
    assert _holding((0.40, 0.30, 0.35), 6.0).identify(left) is None  # taller than A
    hidden = (False, True, False, False)
    assert _holding((0.40, 0.30, 0.25), 6.0, hidden).identify(left) is None
    twins = Knowledge()  # two products of one size and weight: two answers
    k = _holding((0.40, 0.30, 0.25), 6.0)
    k.manifest = {**k.manifest, "D": MANIFEST[0].model_copy(update={"barcode": "D"})}
    assert k.identify({**left, "D": 1}) is None
    assert twins.identify(left) is None  # nothing held


def test_a_product_whose_cases_are_all_stored_is_not_an_answer():
    k = _holding((0.40, 0.30, 0.25), 6.0)
    k.manifest = {**k.manifest, "D": MANIFEST[0].model_copy(update={"barcode": "D"})}
    assert k.identify({"A": 0, "B": 1, "C": 1, "D": 1}) == "D"

