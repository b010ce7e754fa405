"""The dependency graph G of the paper's §II-C: which boxes must go before which.

An edge ``(b1, b2)`` says b2 blocks b1: b2 *rests on* b1 (its bottom within 1 cm of
b1's top, footprints overlapping) or b2 *occludes* b1 (b2 wholly in front of b1, nearer
the robot along x, their y–z projections overlapping). ``T(b)``, the boxes reachable
from b, is what has to be cleared to free b. :func:`build_graph` finds the edges by
spatial hashing (linear in n plus the edges); :func:`build_graph_naive` tries every
pair and is the reference the fast one is tested and benchmarked against.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import networkx as nx
import numpy as np

from depal.selection.geometry import (
    OVERLAP_MIN,
    SMALL,
    STACK_GAP,
    extents,
    grid_pairs,
    interval_overlap,
)

if TYPE_CHECKING:
    from depal.selection.cases import Box

__all__ = ["OCCLUSION", "REST", "DependencyGraph", "build_graph", "build_graph_naive"]

REST = "rest"
"""Edge kind: the head box rests on the tail box."""
OCCLUSION = "occlusion"
"""Edge kind: the head box is wholly in front of the tail box, covering part of its face."""
SIDE_SLACK = 0.02
"""How far (m) a taller neighbour's footprint may seem to reach over a box's before it is
taken to cover it (perceived footprints are a few millimetres off)."""


class DependencyGraph:
    """G over a set of boxes: a networkx DiGraph keyed by box id, each edge with a ``kind``."""

    __slots__ = ("boxes", "graph", "hi", "index", "lo")

    def __init__(
        self,
        boxes: Sequence[Box],
        edges: list[tuple[int, int, str]],
        bounds: tuple[np.ndarray, np.ndarray] | None = None,
    ) -> None:
        self.boxes = tuple(boxes)
        self.index = {b.id: i for i, b in enumerate(self.boxes)}
        self.lo, self.hi = bounds if bounds is not None else extents(self.boxes)
        graph: nx.DiGraph = nx.DiGraph()
        ids = [b.id for b in self.boxes]
        graph.add_nodes_from(ids)
        graph.add_edges_from((ids[i], ids[j], {"kind": kind}) for i, j, kind in edges)
        self.graph = graph

    def edges(self) -> list[tuple[str, str]]:
        """Every edge ``(b1, b2)``, sorted, as in ``depal select --json``."""
        return sorted(self.graph.edges())

    def blocking(self, box_id: str) -> set[str]:
        """``T(b)``: the box itself and every box reachable from it (one traversal, O(V+E))."""
        reach: set[str] = nx.descendants(self.graph, box_id)
        reach.add(box_id)
        return reach

    def supports_another(self, box_id: str) -> bool:
        """Whether some box rests on this one (then it is never graspable)."""
        return any(k == REST for k in self._out_kinds(box_id))

    def resting_on(self, box_id: str) -> list[str]:
        """The boxes that rest on this one, sorted."""
        return sorted(b for b, d in self.graph.succ[box_id].items() if d["kind"] == REST)

    def occluded(self, box_id: str) -> bool:
        """Whether some box stands in front of this one's face (blocks a horizontal approach)."""
        return any(k == OCCLUSION for k in self._out_kinds(box_id))

    def covered_from_above(self, box_id: str) -> bool:
        """Whether a box overlaps the column above this one's top (blocks a vertical approach).

        A taller neighbour whose bottom is below this top and whose footprint overlaps by
        less than ``SIDE_SLACK`` is beside it, not above it: solid cases cannot share
        space, so such a sliver is perception's error, left to the collision check.
        """
        i = self.index[box_id]
        lo, hi = self.lo, self.hi
        above = hi[:, 2] > hi[i, 2] + OVERLAP_MIN
        ox = np.minimum(hi[:, 0], hi[i, 0]) - np.maximum(lo[:, 0], lo[i, 0])
        oy = np.minimum(hi[:, 1], hi[i, 1]) - np.maximum(lo[:, 1], lo[i, 1])
        over = (ox > OVERLAP_MIN) & (oy > OVERLAP_MIN)
        on_top = lo[:, 2] >= hi[i, 2] - 3 * STACK_GAP
        wide = (ox > SIDE_SLACK) & (oy > SIDE_SLACK)
        return bool(np.any(above & over & (on_top | wide)))

    def _out_kinds(self, box_id: str) -> list[str]:
        return [d["kind"] for d in self.graph.succ[box_id].values()]


def build_graph(boxes: Sequence[Box], dense_up_to: int = SMALL) -> DependencyGraph:
    """G in better than quadratic time: candidate pairs share a grid cell in the plane that matters.

    Rest candidates share an x–y cell, occlusion candidates a y–z cell; for a few boxes
    (≤ ``dense_up_to``) every pair is tested at once with numpy instead, which is faster.
    """
    n = len(boxes)
    if n < 2:
        return DependencyGraph(boxes, [])
    lo, hi = extents(boxes)
    (lox, loy, loz), (hix, hiy, hiz) = lo.T.copy(), hi.T.copy()
    if n <= dense_up_to:
        return DependencyGraph(boxes, _dense_edges(lox, loy, loz, hix, hiy, hiz), (lo, hi))
    edges: list[tuple[int, int, str]] = []
    # b2 (head) rests on b1 (tail): hashed in 3-D, the z extents grown by half the stacking
    # gap so that boxes a gap apart still share a cell, but not boxes layers apart
    grow = np.array([0.0, 0.0, STACK_GAP / 2])
    b1, b2 = grid_pairs(lo - grow, hi + grow)
    rest = (
        (np.abs(loz[b2] - hiz[b1]) <= STACK_GAP)
        & (np.minimum(hix[b1], hix[b2]) - np.maximum(lox[b1], lox[b2]) > OVERLAP_MIN)
        & (np.minimum(hiy[b1], hiy[b2]) - np.maximum(loy[b1], loy[b2]) > OVERLAP_MIN)
    )
    edges += [(i, j, REST) for i, j in zip(b1[rest].tolist(), b2[rest].tolist(), strict=True)]
    # b2 (head) is wholly in front of b1 (tail)
    b1, b2 = grid_pairs(lo[:, 1:], hi[:, 1:])
    front = (
        (hix[b2] <= lox[b1] + OVERLAP_MIN)
        & (np.minimum(hiy[b1], hiy[b2]) - np.maximum(loy[b1], loy[b2]) > OVERLAP_MIN)
        & (np.minimum(hiz[b1], hiz[b2]) - np.maximum(loz[b1], loz[b2]) > OVERLAP_MIN)
    )
    edges += [
        (i, j, OCCLUSION) for i, j in zip(b1[front].tolist(), b2[front].tolist(), strict=True)
    ]
    return DependencyGraph(boxes, edges, (lo, hi))


def _dense_edges(
    lox: np.ndarray,
    loy: np.ndarray,
    loz: np.ndarray,
    hix: np.ndarray,
    hiy: np.ndarray,
    hiz: np.ndarray,
) -> list[tuple[int, int, str]]:
    """All pairs at once as n × n matrices, row i = tail b1, column j = head b2."""

    def overlaps(lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        shared = np.minimum(hi[:, None], hi[None, :]) - np.maximum(lo[:, None], lo[None, :])
        return shared > OVERLAP_MIN

    over_x, over_y, over_z = overlaps(lox, hix), overlaps(loy, hiy), overlaps(loz, hiz)
    other = ~np.eye(len(lox), dtype=bool)
    rest = (np.abs(loz[None, :] - hiz[:, None]) <= STACK_GAP) & over_x & over_y & other
    front = (hix[None, :] <= lox[:, None] + OVERLAP_MIN) & over_y & over_z & other
    tails, heads = (a.tolist() for a in np.nonzero(rest))
    edges = [(i, j, REST) for i, j in zip(tails, heads, strict=True)]
    tails, heads = (a.tolist() for a in np.nonzero(front))
    edges += [(i, j, OCCLUSION) for i, j in zip(tails, heads, strict=True)]
    return edges


def build_graph_naive(boxes: Sequence[Box]) -> DependencyGraph:
    """G by trying all n(n−1) ordered pairs: the definition, written out, for reference."""
    lo, hi = (a.tolist() for a in extents(boxes))
    edges: list[tuple[int, int, str]] = []
    n = len(boxes)
    for i in range(n):  # tail b1
        for j in range(n):  # head b2
            if i == j:
                continue
            ox = interval_overlap(lo[i][0], hi[i][0], lo[j][0], hi[j][0])
            oy = interval_overlap(lo[i][1], hi[i][1], lo[j][1], hi[j][1])
            oz = interval_overlap(lo[i][2], hi[i][2], lo[j][2], hi[j][2])
            if abs(lo[j][2] - hi[i][2]) <= STACK_GAP and ox > OVERLAP_MIN and oy > OVERLAP_MIN:
                edges.append((i, j, REST))
            if hi[j][0] <= lo[i][0] + OVERLAP_MIN and oy > OVERLAP_MIN and oz > OVERLAP_MIN:
                edges.append((i, j, OCCLUSION))
    return DependencyGraph(boxes, edges)
