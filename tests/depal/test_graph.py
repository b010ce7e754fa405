"""The dependency graph: rest and occlusion edges, T(b), and fast == naive."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from depal.selection.cases import Box
from depal.selection.generator import PalletSpec, generate_pallet
from depal.selection.geometry import OVERLAP_MIN
from depal.selection.graph import (
    OCCLUSION,
    REST,
    SIDE_SLACK,
    DependencyGraph,
    build_graph,
    build_graph_naive,
)
from depal.selection.pallet import load_pallet

from .conftest import EXAMPLES, box


def kinds(boxes: list[Box]) -> set[tuple[str, str, str]]:
    return set(build_graph(boxes).graph.edges(data="kind"))


def test_box_on_another_rests_on_it() -> None:
    lower = box("b1", (1.0, 0.0, 0.0), (1.4, 0.3, 0.2))
    upper = box("b2", (1.1, 0.1, 0.205), (1.5, 0.4, 0.4))  # 5 mm above, overlapping
    assert kinds([lower, upper]) == {("b1", "b2", REST)}


def test_box_more_than_a_centimetre_above_does_not_rest() -> None:
    lower = box("b1", (1.0, 0.0, 0.0), (1.4, 0.3, 0.2))
    upper = box("b2", (1.0, 0.0, 0.215), (1.4, 0.3, 0.4))
    assert kinds([lower, upper]) == set()


def test_stacked_boxes_touching_only_at_an_edge_do_not_rest() -> None:
    lower = box("b1", (1.0, 0.0, 0.0), (1.4, 0.3, 0.2))
    upper = box("b2", (1.4, 0.0, 0.2), (1.8, 0.3, 0.4))  # footprints share a line, no area
    assert kinds([lower, upper]) == set()


def test_box_in_front_occludes() -> None:
    back = box("b1", (1.4, 0.0, 0.0), (1.8, 0.3, 0.3))
    front = box("b2", (1.0, 0.2, 0.1), (1.4, 0.5, 0.2))  # nearer the robot, y–z overlapping
    assert kinds([back, front]) == {("b1", "b2", OCCLUSION)}


def test_box_behind_or_beside_does_not_occlude() -> None:
    back = box("b1", (1.4, 0.0, 0.0), (1.8, 0.3, 0.3))
    beside = box("b2", (1.4, 0.3, 0.0), (1.8, 0.6, 0.3))  # same row, touching side
    offset = box("b3", (1.0, 0.35, 0.0), (1.4, 0.6, 0.3))  # in front, no y overlap with b1
    assert kinds([back, beside, offset]) == {("b2", "b3", OCCLUSION)}


def test_box_not_wholly_in_front_does_not_occlude() -> None:
    back = box("b1", (1.4, 0.0, 0.0), (1.8, 0.3, 0.3))
    straddling = box("b2", (1.2, 0.0, 0.3), (1.6, 0.3, 0.5))  # on top, x overlapping
    assert kinds([back, straddling]) == {("b1", "b2", REST)}


def test_every_back_box_depends_on_every_box_in_its_shadow() -> None:
    back = box("b1", (1.6, 0.0, 0.0), (2.0, 0.6, 0.3))
    middle = box("b2", (1.2, 0.0, 0.0), (1.6, 0.3, 0.3))
    front = box("b3", (0.8, 0.0, 0.0), (1.2, 0.3, 0.3))
    assert kinds([back, middle, front]) == {
        ("b1", "b2", OCCLUSION),
        ("b1", "b3", OCCLUSION),
        ("b2", "b3", OCCLUSION),
    }


def test_fig5_pallet_edges_and_reachable_sets() -> None:
    # two groups side by side: b1 under b2 with b3 in front; b4 under b6, b5 in front of
    # b4, b7 on b5 and in front of b6
    pallet = load_pallet(EXAMPLES / "fig5.json")
    graph = build_graph(pallet.boxes)
    assert graph.edges() == [
        ("b1", "b2"),
        ("b1", "b3"),
        ("b4", "b5"),
        ("b4", "b6"),
        ("b5", "b7"),
        ("b6", "b7"),
    ]
    assert graph.blocking("b4") == {"b4", "b5", "b6", "b7"}
    assert graph.blocking("b6") == {"b6", "b7"}
    assert graph.blocking("b7") == {"b7"}
    assert graph.blocking("b1") == {"b1", "b2", "b3"}


def test_grasp_queries() -> None:
    graph = build_graph(load_pallet(EXAMPLES / "fig5.json").boxes)
    assert graph.supports_another("b4") and not graph.supports_another("b7")
    assert graph.occluded("b6") and not graph.occluded("b5")
    assert graph.covered_from_above("b5") and not graph.covered_from_above("b6")


def test_a_taller_neighbour_perceived_a_few_millimetres_over_does_not_cover_a_top() -> None:
    # seen side by side, footprints 5 mm into each other (perception's error): the lower
    # case's top is free for the pad (this once left a pallet's top case to a side grasp
    # that could not place it, and 22 cases under it were never taken)
    low = box("b1", (0.90, -0.54, 0.76), (1.453, -0.03, 0.886))
    tall = box("b2", (1.449, -0.15, 0.77), (1.70, 0.26, 1.0))
    assert not build_graph([low, tall]).covered_from_above("b1")
    # reaching well over it, or resting on it, it covers it
    wide = box("b3", (1.40, -0.15, 0.77), (1.70, 0.26, 1.0))
    assert build_graph([low, wide]).covered_from_above("b1")
    on = box("b4", (1.44, -0.15, 0.886), (1.70, 0.26, 1.0))
    assert build_graph([low, on]).covered_from_above("b1")


def test_yawed_box_uses_its_bounding_box() -> None:
    lower = box("b1", (1.0, 0.0, 0.0), (1.4, 0.4, 0.2))
    turned = Box(id="b2", size=(0.3, 0.1, 0.2), center=(1.3, 0.5, 0.3), yaw=1.2)
    # unrotated it would stand beside b1 (y 0.45–0.55); rotated, its bounding box reaches over b1
    assert kinds([lower, turned]) == {("b1", "b2", REST)}


# --- the fast builder against the definition ----------------------------------------------

lattice = st.integers(0, 16).map(lambda k: k * 0.05)
side = st.integers(1, 8).map(lambda k: k * 0.05)


@st.composite
def box_sets(draw: st.DrawFn) -> list[Box]:
    """Boxes on a 5 cm lattice (exact contacts, 1 cm gaps...) plus some jittered ones."""
    n = draw(st.integers(0, 90))
    boxes = []
    for i in range(n):
        lo = [draw(lattice), draw(lattice) - 0.4, draw(lattice) / 2]
        size = [draw(side), draw(side), draw(side)]
        if draw(st.booleans()):
            lo = [v + draw(st.sampled_from([0.0, 0.001, -0.001, 0.01, 0.0099])) for v in lo]
        hi = [a + s for a, s in zip(lo, size, strict=True)]
        boxes.append(box(f"b{i}", tuple(lo), tuple(hi)))  # type: ignore[arg-type]
    return boxes


def edges_of(graph) -> set[tuple[str, str, str]]:
    return set(graph.graph.edges(data="kind"))


@settings(max_examples=60, deadline=None)
@given(box_sets())
def test_hashed_and_dense_builders_match_the_naive_one(boxes: list[Box]) -> None:
    expected = edges_of(build_graph_naive(boxes))
    assert edges_of(build_graph(boxes, dense_up_to=0)) == expected  # spatial hashing
    assert edges_of(build_graph(boxes, dense_up_to=10_000)) == expected  # all pairs, numpy


@settings(max_examples=15, deadline=None)
@given(st.integers(0, 10_000))
def test_builders_match_on_generated_pallets(seed: int) -> None:
    boxes = generate_pallet(seed).boxes
    expected = edges_of(build_graph_naive(boxes))
    assert edges_of(build_graph(boxes, dense_up_to=0)) == expected
    assert edges_of(build_graph(boxes)) == expected


# --- at scale: a deep load, every query --------------------------------------------------

#: small cases 1.6 m deep: about 300 of them, tens of occlusion edges each (as at 10,000)
DEEP = PalletSpec(width_y=1.0, depth_x=1.6, front_x=0.4, height_z=1.2, footprint=(0.1, 0.25))


def queries(graph: DependencyGraph, ids: list[str]) -> list[object]:
    """Every answer G gives Algorithm 1 and the cell, for every box."""
    return [graph.edges(), graph.edge_indices()[0].tolist(),
            *[(graph.blocking(b), graph.reach(b).tolist(), graph.supports_another(b),
               graph.occluded(b), graph.resting_on(b), graph.covered_from_above(b))
              for b in ids]]


def covered_one_by_one(graph: DependencyGraph, i: int) -> bool:
    """covered_from_above as it was written for one box: against every other box."""
    lo, hi = graph.lo, graph.hi
    above = hi[:, 2] > hi[i, 2] + OVERLAP_MIN
    ox = np.minimum(hi[:, 0], hi[i, 0]) - np.maximum(lo[:, 0], lo[i, 0])
    oy = np.minimum(hi[:, 1], hi[i, 1]) - np.maximum(lo[:, 1], lo[i, 1])
    over = (ox > OVERLAP_MIN) & (oy > OVERLAP_MIN)
    on_top = lo[:, 2] >= hi[i, 2] - 3 * 0.01
    wide = (ox > SIDE_SLACK) & (oy > SIDE_SLACK)
    return bool(np.any(above & over & (on_top | wide)))


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_a_deep_pallet_equals_the_definition_query_by_query(seed: int) -> None:
    boxes = generate_pallet(seed, DEEP).boxes
    assert len(boxes) > 250
    naive = build_graph_naive(boxes)
    expected = edges_of(naive)
    assert edges_of(build_graph(boxes, dense_up_to=0)) == expected
    assert edges_of(build_graph(boxes, dense_up_to=10_000)) == expected
    ids = [b.id for b in boxes]
    arrays = build_graph(boxes)  # answers from its arrays; then from networkx, once made
    before = queries(arrays, ids)
    assert arrays._nx is None
    through_networkx = build_graph(boxes)
    _ = through_networkx.graph
    assert before == queries(through_networkx, ids) == queries(naive, ids)
    assert [c for *_, c in before[2:]] == [covered_one_by_one(arrays, i) for i in range(len(ids))]
