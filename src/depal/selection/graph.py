"""The dependency graph G of the paper's §II-C: which boxes must go before which.

An edge ``(b1, b2)`` says b2 blocks b1: b2 *rests on* b1 (its bottom within 1 cm of
b1's top, footprints overlapping) or b2 *occludes* b1 (b2 wholly in front of b1, nearer
the robot along x, their y–z projections overlapping). ``T(b)``, the boxes reachable
from b, is what has to be cleared to free b. :func:`build_graph` finds the edges by
spatial hashing (linear in n plus the edges); :func:`build_graph_naive` tries every
pair and is the reference the fast one is tested and benchmarked against.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import TYPE_CHECKING

import numpy as np

from depal.selection.geometry import (
    OVERLAP_MIN,
    SMALL,
    STACK_GAP,
    extents,
    footprint_pair_chunks,
    interval_overlap,
    overlapping_pair_chunks,
)

if TYPE_CHECKING:
    import networkx as nx

    from depal.selection.cases import Box

__all__ = ["OCCLUSION", "REST", "DependencyGraph", "build_graph", "build_graph_naive"]

REST = "rest"
"""Edge kind: the head box rests on the tail box."""
OCCLUSION = "occlusion"
"""Edge kind: the head box is wholly in front of the tail box, covering part of its face."""
SIDE_SLACK = 0.02
"""How far (m) a taller neighbour's footprint may seem to reach over a box's before it is
taken to cover it (perceived footprints are a few millimetres off)."""
COVER_ONE_BY_ONE = 8
""":meth:`DependencyGraph.covered_from_above` tests this many boxes one at a time (each
O(n)), then every box at once by spatial hashing: Algorithm 1 usually asks about one box,
``depal select`` about every box."""


class DependencyGraph:
    """G over a set of boxes, keyed by box id, each edge with a ``kind``.

    The edges are held as numpy arrays, and the queries Algorithm 1 makes (T(b), what
    rests on a box, what stands in front) are answered from them: a 10,000-case pallet
    has hundreds of thousands of edges, and a networkx graph of them costs more than the
    rest of the selection. :attr:`graph`, the networkx DiGraph, is made on first use;
    from then on it is G (callers may add edges to it) and every query reads it.
    """

    __slots__ = ("_adjacency", "_codes", "_covered", "_covered_asked", "_flags", "_heads",
                 "_kinds", "_nx", "_tails", "boxes", "hi", "index", "lo")

    def __init__(
        self,
        boxes: Sequence[Box],
        edges: list[tuple[int, int, str]],
        bounds: tuple[np.ndarray, np.ndarray] | None = None,
    ) -> None:
        merged: dict[tuple[int, int], str] = {}
        for i, j, kind in edges:  # as networkx: one edge per pair, the last kind given
            merged[(i, j)] = kind
        kinds = tuple(dict.fromkeys(merged.values()))
        code = {kind: c for c, kind in enumerate(kinds)}
        m = len(merged)
        self._setup(
            boxes,
            np.fromiter((i for i, _ in merged), dtype=np.int64, count=m),
            np.fromiter((j for _, j in merged), dtype=np.int64, count=m),
            np.fromiter((code[k] for k in merged.values()), dtype=np.int8, count=m),
            kinds,
            bounds,
        )

    @classmethod
    def _from_arrays(
        cls,
        boxes: Sequence[Box],
        tails: np.ndarray,
        heads: np.ndarray,
        codes: np.ndarray,
        kinds: tuple[str, ...],
        bounds: tuple[np.ndarray, np.ndarray],
    ) -> DependencyGraph:
        """G from edges ``(tails[e], heads[e], kinds[codes[e]])``, each pair at most once."""
        graph = cls.__new__(cls)
        graph._setup(boxes, tails, heads, codes, kinds, bounds)
        return graph

    def _setup(
        self,
        boxes: Sequence[Box],
        tails: np.ndarray,
        heads: np.ndarray,
        codes: np.ndarray,
        kinds: tuple[str, ...],
        bounds: tuple[np.ndarray, np.ndarray] | None,
    ) -> None:
        self.boxes = tuple(boxes)
        self.index = {b.id: i for i, b in enumerate(self.boxes)}
        self.lo, self.hi = bounds if bounds is not None else extents(self.boxes)
        self._tails, self._heads, self._codes, self._kinds = tails, heads, codes, kinds
        self._nx: nx.DiGraph | None = None
        self._adjacency: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        self._flags: dict[str, np.ndarray] = {}
        self._covered: np.ndarray | None = None
        self._covered_asked = 0
        if len(self.index) < len(self.boxes):
            self.graph  # noqa: B018  (boxes sharing an id share a vertex: networkx merges them)

    @property
    def graph(self) -> nx.DiGraph:
        """G as a networkx DiGraph, made on first use; changes to it are seen by every query."""
        if self._nx is None:
            import networkx as nx

            graph = nx.DiGraph()
            ids = [b.id for b in self.boxes]
            graph.add_nodes_from(ids)
            kinds = self._kinds
            graph.add_edges_from(
                (ids[i], ids[j], {"kind": kinds[c]})
                for i, j, c in zip(self._tails.tolist(), self._heads.tolist(),
                                   self._codes.tolist(), strict=True)
            )
            self._nx = graph
        return self._nx

    def edges(self) -> list[tuple[str, str]]:
        """Every edge ``(b1, b2)``, sorted, as in ``depal select --json``."""
        if self._nx is not None:
            return sorted(self._nx.edges())
        tails, heads = self.edge_indices()
        names = np.array([b.id for b in self.boxes], dtype=object)
        return list(zip(names[tails].tolist(), names[heads].tolist(), strict=True))

    def edge_indices(self) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`edges` as indices into :attr:`boxes`: ``(tails, heads)``, in the same order."""
        if self._nx is not None:
            index = self.index
            pairs = sorted(self._nx.edges())
            return (np.array([index[t] for t, _ in pairs], dtype=np.int64),
                    np.array([index[h] for _, h in pairs], dtype=np.int64))
        n = len(self.boxes)
        ids = [b.id for b in self.boxes]
        by_rank = np.array(sorted(range(n), key=ids.__getitem__), dtype=np.int64)
        rank = np.empty(n, dtype=np.int64)  # of each id among the ids sorted as strings
        rank[by_rank] = np.arange(n)
        # ids are unique here (else networkx holds G): one number per edge, sorted as values
        # (several times faster than an argsort), then read back
        tail_rank, head_rank = np.divmod(np.sort(rank[self._tails] * n + rank[self._heads]), n)
        return by_rank[tail_rank], by_rank[head_rank]

    def blocking(self, box_id: str) -> set[str]:
        """``T(b)``: the box itself and every box reachable from it (one traversal, O(V+E))."""
        if self._nx is not None:
            import networkx as nx

            reach: set[str] = nx.descendants(self._nx, box_id)
            reach.add(box_id)
            return reach
        boxes = self.boxes
        return {boxes[i].id for i in self.reach(box_id).tolist()}

    def reach(self, box_id: str) -> np.ndarray:
        """The indices (into :attr:`boxes`) of ``T(b)``, sorted: :meth:`blocking` as an array."""
        if self._nx is not None:
            index = self.index
            return np.array(sorted(index[b] for b in self.blocking(box_id)), dtype=np.int64)
        start, _, successors = self._successors()
        seen = np.zeros(len(self.boxes), dtype=bool)
        frontier = np.array([self.index[box_id]])
        seen[frontier] = True
        while frontier.size:  # breadth first, one level at a time
            first, count = start[frontier], start[frontier + 1] - start[frontier]
            total = int(count.sum())
            if total == 0:
                break
            at = np.arange(total) + np.repeat(first - (np.cumsum(count) - count), count)
            found = successors[at]
            frontier = np.unique(found[~seen[found]])
            seen[frontier] = True
        return np.flatnonzero(seen)

    def supports_another(self, box_id: str) -> bool:
        """Whether some box rests on this one (then it is never graspable)."""
        if self._nx is not None:
            return any(k == REST for k in self._out_kinds(box_id))
        return bool(self._has_out_edge(REST)[self.index[box_id]])

    def resting_on(self, box_id: str) -> list[str]:
        """The boxes that rest on this one, sorted."""
        if self._nx is not None:
            return sorted(b for b, d in self._nx.succ[box_id].items() if d["kind"] == REST)
        start, codes, successors = self._successors()
        i = self.index[box_id]
        rest = self._kinds.index(REST) if REST in self._kinds else -1
        heads = successors[start[i]:start[i + 1]][codes[start[i]:start[i + 1]] == rest]
        return sorted(self.boxes[j].id for j in heads.tolist())

    def occluded(self, box_id: str) -> bool:
        """Whether some box stands in front of this one's face (blocks a horizontal approach)."""
        if self._nx is not None:
            return any(k == OCCLUSION for k in self._out_kinds(box_id))
        return bool(self._has_out_edge(OCCLUSION)[self.index[box_id]])

    def covered_from_above(self, box_id: str) -> bool:
        """Whether a box overlaps the column above this one's top (blocks a vertical approach).

        A taller neighbour whose bottom is below this top and whose footprint overlaps by
        less than ``SIDE_SLACK`` is beside it, not above it: solid cases cannot share
        space, so such a sliver is perception's error, left to the collision check.
        """
        i = self.index[box_id]
        if self._covered is None and self._covered_asked < COVER_ONE_BY_ONE:
            self._covered_asked += 1
            lo, hi = self.lo, self.hi
            ox = np.minimum(hi[:, 0], hi[i, 0]) - np.maximum(lo[:, 0], lo[i, 0])
            oy = np.minimum(hi[:, 1], hi[i, 1]) - np.maximum(lo[:, 1], lo[i, 1])
            return bool(np.any(_covers(lo[:, 2], hi[:, 2], hi[i, 2], ox, oy)))
        if self._covered is None:
            self._covered = self._covered_all()
        return bool(self._covered[i])

    def _covered_all(self) -> np.ndarray:
        """:meth:`covered_from_above` of every box, from the pairs whose footprints overlap
        (the same arithmetic, pair by pair: the same answers)."""
        lo, hi = self.lo, self.hi
        covered = np.zeros(len(self.boxes), dtype=bool)
        if len(self.boxes) < 2:
            return covered
        lox, loy, loz = (np.ascontiguousarray(lo[:, k]) for k in range(3))
        hix, hiy, hiz = (np.ascontiguousarray(hi[:, k]) for k in range(3))
        for a, b in footprint_pair_chunks(lo, hi):
            ox = np.minimum(hix[a], hix[b]) - np.maximum(lox[a], lox[b])
            oy = np.minimum(hiy[a], hiy[b]) - np.maximum(loy[a], loy[b])
            covered[a[_covers(loz[b], hiz[b], hiz[a], ox, oy)]] = True
            covered[b[_covers(loz[a], hiz[a], hiz[b], ox, oy)]] = True
        return covered

    def _successors(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The edges by tail (compressed rows): tail i's heads and kinds are at
        ``start[i]:start[i + 1]``."""
        if self._adjacency is None:
            m = self._tails.size  # sort (tail, edge) as one number: faster than an argsort
            order = np.sort(self._tails * m + np.arange(m)) % max(m, 1)
            start = np.zeros(len(self.boxes) + 1, dtype=np.int64)
            np.cumsum(np.bincount(self._tails, minlength=len(self.boxes)), out=start[1:])
            self._adjacency = (start, self._codes[order], self._heads[order])
        return self._adjacency

    def _has_out_edge(self, kind: str) -> np.ndarray:
        if kind not in self._flags:
            flags = np.zeros(len(self.boxes), dtype=bool)
            if kind in self._kinds:
                flags[self._tails[self._codes == self._kinds.index(kind)]] = True
            self._flags[kind] = flags
        return self._flags[kind]

    def _out_kinds(self, box_id: str) -> list[str]:
        return [d["kind"] for d in self.graph.succ[box_id].values()]


def _covers(
    lo_z: np.ndarray,
    hi_z: np.ndarray,
    below_hi_z: np.ndarray | float,
    ox: np.ndarray,
    oy: np.ndarray,
) -> np.ndarray:
    """Whether the boxes ``(lo_z, hi_z)`` cover the top of ``below``, their footprints
    overlapping by ``ox`` × ``oy``."""
    above = hi_z > below_hi_z + OVERLAP_MIN
    over = (ox > OVERLAP_MIN) & (oy > OVERLAP_MIN)
    on_top = lo_z >= below_hi_z - 3 * STACK_GAP
    wide = (ox > SIDE_SLACK) & (oy > SIDE_SLACK)
    return np.asarray(above & over & (on_top | wide))


def build_graph(boxes: Sequence[Box], dense_up_to: int = SMALL) -> DependencyGraph:
    """G in better than quadratic time: candidate pairs share a grid cell in the plane that matters.

    Rest candidates overlap in x–y, occlusion candidates in y–z (spatial hashing and a
    sweep, :func:`~depal.selection.geometry.touching_pair_chunks`), each unordered pair
    found once and tested both ways, all with numpy; for a few boxes
    (≤ ``dense_up_to``) every pair is tested at once instead, which is faster.
    """
    n = len(boxes)
    if n < 2:
        return DependencyGraph(boxes, [])
    lo, hi = extents(boxes)
    (lox, loy, loz), (hix, hiy, hiz) = lo.T.copy(), hi.T.copy()
    if n <= dense_up_to:
        return DependencyGraph(boxes, _dense_edges(lox, loy, loz, hix, hiy, hiz), (lo, hi))
    tails: list[np.ndarray] = []
    heads: list[np.ndarray] = []

    def add(tail: np.ndarray, head: np.ndarray, mask: np.ndarray) -> None:
        tails.append(tail[mask])
        heads.append(head[mask])

    # one box rests on the other: among the pairs whose footprints overlap (the pairs the
    # validator has just tested: remembered)
    for a, b in footprint_pair_chunks(lo, hi):  # footprints overlapping by more than 1 mm
        add(a, b, np.abs(loz[b] - hiz[a]) <= STACK_GAP)  # b on a
        add(b, a, np.abs(loz[a] - hiz[b]) <= STACK_GAP)  # a on b
    rests = len(tails)
    # one box is wholly in front of the other: among the pairs whose y–z projections overlap
    for a, b in overlapping_pair_chunks(lo[:, 1:], hi[:, 1:]):
        add(a, b, hix[b] <= lox[a] + OVERLAP_MIN)  # b in front of a
        add(b, a, hix[a] <= lox[b] + OVERLAP_MIN)  # a in front of b
    rest_tails, rest_heads = _joined(tails[:rests]), _joined(heads[:rests])
    # Rounding can make a pair both (an x overlap of a hair over 1 mm, with one box ending
    # within 1 mm of the other's start); one edge per pair, the occlusion, as networkx kept.
    both = (hix[rest_heads] <= lox[rest_tails] + OVERLAP_MIN) & (
        np.minimum(hiy[rest_tails], hiy[rest_heads]) - np.maximum(loy[rest_tails],
                                                                  loy[rest_heads]) > OVERLAP_MIN
    ) & (np.minimum(hiz[rest_tails], hiz[rest_heads]) - np.maximum(loz[rest_tails],
                                                                   loz[rest_heads]) > OVERLAP_MIN)
    rest_tails, rest_heads = rest_tails[~both], rest_heads[~both]
    occlusion_tails, occlusion_heads = _joined(tails[rests:]), _joined(heads[rests:])
    codes = np.zeros(rest_tails.size + occlusion_tails.size, dtype=np.int8)
    codes[rest_tails.size:] = 1
    return DependencyGraph._from_arrays(
        boxes,
        np.concatenate([rest_tails, occlusion_tails]),
        np.concatenate([rest_heads, occlusion_heads]),
        codes,
        (REST, OCCLUSION),
        (lo, hi),
    )


def _joined(parts: Iterable[np.ndarray]) -> np.ndarray:
    parts = list(parts)
    return np.concatenate(parts) if parts else np.empty(0, dtype=np.int64)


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
