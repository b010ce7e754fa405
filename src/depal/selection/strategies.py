"""How Algorithm 1 orders the cases: the paper's two modalities and a stability-aware third.

- ``h_only``: s = h, requests ignored — top-down, sides-to-centre, the stable baseline;
- ``h_plus_l``: Eq. 3, s = w l + (1 − w) h — requests served sooner, pillars left behind
  (the paper's Fig. 9);
- ``stable``: requests first, but only their blockers: every case of T(b_r) for the
  requested b_r, highest priority first, and among those the removal that leaves the
  fewest free-standing pillars; with no request open, the top of a pillar before anything
  else, then h. A requested case waits exactly for its blockers (no other case is taken
  in between), and what digging leaves standing is taken down before the load is dug
  again. docs/selection.md, "Strategies", has the method and the measurements.

Pure: numpy and the dependency graph; the pillars are counted locally, around the case
whose removal is being weighed, so the order costs O(n + r·k) for r blockers of k
neighbours each.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from enum import StrEnum

import numpy as np

from depal.selection.cases import Box
from depal.selection.geometry import OVERLAP_MIN, STACK_GAP, grid_pairs
from depal.selection.graph import DependencyGraph
from depal.selection.stability import NEIGHBOUR_GAP

__all__ = ["Strategy", "Surroundings", "stable_order"]

TIE = 6


class Strategy(StrEnum):
    """Which order Algorithm 1 asks the grasp check in."""

    H_ONLY = "h_only"
    H_PLUS_L = "h_plus_l"
    STABLE = "stable"


class Surroundings:
    """Who stands beside whom and on whom, for counting pillars around one case.

    A case is *isolated* when no case stands beside it at its height (as in
    :mod:`depal.selection.stability`); a *pillar* is counted at its bottom: an isolated
    case carrying an isolated case and not itself carried by one. The neighbourhoods are
    arrays (CSR); sets are made only for the few cases whose removal is weighed.
    """

    __slots__ = ("_below", "_beside", "_on_top", "free", "ids", "pillar_tops")

    def __init__(self, graph: DependencyGraph) -> None:
        n = len(graph.boxes)
        self.ids = [b.id for b in graph.boxes]
        lo, hi = graph.lo, graph.hi
        empty = np.empty(0, dtype=np.int64)
        a = b = tails = heads = empty
        if n >= 2:
            # one hashing for both relations: beside (within NEIGHBOUR_GAP) and resting on
            # (G's rest edges: a gap of at most STACK_GAP, footprints overlapping)
            grow = np.array([NEIGHBOUR_GAP / 2, NEIGHBOUR_GAP / 2, STACK_GAP / 2])
            a, b = grid_pairs(lo - grow, hi + grow)
            over = np.minimum(hi[a], hi[b]) - np.maximum(lo[a], lo[b])
            ox, oy, oz = over[:, 0], over[:, 1], over[:, 2]
            flat = (ox > OVERLAP_MIN) & (oy > OVERLAP_MIN)
            b_on_a = flat & (np.abs(lo[b, 2] - hi[a, 2]) <= STACK_GAP)
            a_on_b = flat & (np.abs(lo[a, 2] - hi[b, 2]) <= STACK_GAP)
            tails = np.concatenate([a[b_on_a], b[a_on_b]])
            heads = np.concatenate([b[b_on_a], a[a_on_b]])
            facing = (((ox > OVERLAP_MIN) & (oy >= -NEIGHBOUR_GAP))
                      | ((oy > OVERLAP_MIN) & (ox >= -NEIGHBOUR_GAP))) & (oz > OVERLAP_MIN)
            facing &= ~(b_on_a | a_on_b)  # a case is not its support's neighbour
            a, b = a[facing], b[facing]
            a, b = np.concatenate([a, b]), np.concatenate([b, a])
        self._on_top = _csr(n, tails, heads)  # cases resting on i
        self._below = _csr(n, heads, tails)  # cases i rests on
        self._beside = _csr(n, a, b)
        isolated = np.diff(self._beside[0]) == 0
        carried_by_isolated = np.zeros(n, dtype=bool)
        np.logical_or.at(carried_by_isolated, heads, isolated[tails])
        self.free = np.diff(self._on_top[0]) == 0
        """Per case: nothing rests on it."""
        self.pillar_tops = isolated & self.free & carried_by_isolated
        """Per case: whether it stands on top of a pillar (nothing on it, isolated, carried
        by an isolated case): taking it takes the pillar down by one case."""

    def _set(self, csr: tuple[np.ndarray, np.ndarray], i: int) -> set[int]:
        start, stop = csr[0][i], csr[0][i + 1]
        return set(csr[1][start:stop].tolist())

    def _isolated(self, i: int, gone: set[int]) -> bool:
        return not (self._set(self._beside, i) - gone)

    def _pillar(self, i: int, gone: set[int]) -> bool:
        if i in gone or not self._isolated(i, gone):
            return False
        carries = any(self._isolated(j, gone) for j in self._set(self._on_top, i) - gone)
        carried = any(self._isolated(k, gone) for k in self._set(self._below, i) - gone)
        return carries and not carried

    def pillars_after(self, i: int, gone: set[int]) -> int:
        """How many more pillars stand once case ``i`` is gone too (may be negative)."""
        beside = self._set(self._beside, i)
        near = {i} | beside | self._set(self._on_top, i) | self._set(self._below, i)
        for j in beside:
            near |= self._set(self._on_top, j) | self._set(self._below, j)
        after = gone | {i}
        return (sum(self._pillar(k, after) for k in near)
                - sum(self._pillar(k, gone) for k in near))


def _csr(n: int, rows: np.ndarray, cols: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    order = np.argsort(rows, kind="stable")
    indptr = np.zeros(n + 1, dtype=np.int64)
    np.cumsum(np.bincount(rows, minlength=n), out=indptr[1:])
    return indptr, cols[order]


def stable_order(
    boxes: Sequence[Box],
    graph: DependencyGraph,
    h: Mapping[str, float],
    l_of: Mapping[str, float],
) -> list[str]:
    """The ``stable`` strategy's order: blockers of open requests (highest l first, then the
    fewest pillars left, then h), then pillar tops by h, then the rest by h; ties by id."""
    around = Surroundings(graph)
    index = graph.index
    blockers = [b.id for b in boxes if l_of.get(b.id, 0.0) > 0.0]
    gone: set[int] = set()
    free = around.free

    def pillars(b: str) -> int:  # only a case with nothing on it can go now
        i = index[b]
        return around.pillars_after(i, gone) if free[i] else 0

    first = sorted(blockers, key=lambda b: (-round(l_of[b], TIE), pillars(b),
                                            -round(h[b], TIE), b))
    taken = set(first)
    rest = [b.id for b in boxes if b.id not in taken]
    tops = around.pillar_tops
    return first + sorted(rest, key=lambda b: (not tops[index[b]], -round(h[b], TIE), b))
