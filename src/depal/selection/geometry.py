"""Axis-aligned extents of boxes and the spatial hashing that finds neighbouring pairs.

Pure numpy; no simulator. Every relation depal derives from geometry (rests on,
occludes, supports, interpenetrates) is computed from the extents built here, with
the tolerances defined here, so the fast and the naive graph builders and the
pallet validator agree to the bit.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Sequence
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from depal.selection.cases import Box

__all__ = [
    "GRID_CHUNK",
    "GRID_ENTRIES",
    "INSET",
    "OVERLAP_MIN",
    "SMALL",
    "STACK_GAP",
    "all_pairs",
    "candidate_pairs",
    "extents",
    "footprint_pair_chunks",
    "grid_pair_chunks",
    "grid_pairs",
    "interval_overlap",
    "overlapping_pair_chunks",
    "rectangles_penetration",
    "touching_pair_chunks",
]

#: Two intervals overlap when they share more than this (m). Shorter shared lengths are
#: contact (or perception noise), never overlap: the same 1 mm that decides interpenetration.
OVERLAP_MIN = 1e-3
#: Up to this many boxes, relations are tested on all pairs (numpy) rather than hashed.
SMALL = 64
#: A box rests on another when its bottom is within this distance of the other's top (m).
STACK_GAP = 0.01
#: :func:`grid_pairs` coarsens its cells until the boxes cover at most this many per box.
GRID_ENTRIES = 64
#: :func:`grid_pairs` forms about this many candidate pairs at a time.
GRID_CHUNK = 1 << 20
#: :func:`overlapping_pair_chunks` insets the boxes by this much on each side (m): two
#: intervals that share more than :data:`OVERLAP_MIN` still touch (with 0.2 mm to spare,
#: far beyond rounding), while the many that are merely in contact drop out.
INSET = 0.4 * OVERLAP_MIN
#: :func:`footprint_pair_chunks` keeps its last answer when it has at most this many pairs.
FOOTPRINT_MEMO = 1 << 22


def extents(boxes: Sequence[Box]) -> tuple[np.ndarray, np.ndarray]:
    """``(lo, hi)``, two ``(n, 3)`` arrays: each box's axis-aligned bounding box.

    A yawed box is represented by the bounding box of its rotated footprint, which is
    conservative for the dependency graph: it may add a dependency, never miss one.
    """
    if not boxes:
        return np.empty((0, 3)), np.empty((0, 3))
    center = np.array([b.center for b in boxes], dtype=float)
    half = 0.5 * np.array([b.size for b in boxes], dtype=float)
    yaws = [(i, b.yaw) for i, b in enumerate(boxes) if b.yaw]
    if yaws:
        index, yaw = (np.array(v) for v in zip(*yaws, strict=True))
        c, s = np.abs(np.cos(yaw)), np.abs(np.sin(yaw))
        hx, hy = half[index, 0].copy(), half[index, 1].copy()
        half[index, 0], half[index, 1] = c * hx + s * hy, s * hx + c * hy
    return center - half, center + half


def interval_overlap(lo_a: float, hi_a: float, lo_b: float, hi_b: float) -> float:
    """Length shared by ``[lo_a, hi_a]`` and ``[lo_b, hi_b]`` (negative: the gap between)."""
    return min(hi_a, hi_b) - max(lo_a, lo_b)


def grid_pairs(lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Ordered pairs ``(a, b)``, ``a != b``, of boxes that share a cell of a uniform grid.

    ``lo`` and ``hi`` are ``(n, k)``: corners of n axis-aligned boxes in k dimensions.
    Every pair whose boxes touch or overlap is returned once, and only those (callers
    filter further). Each box is hashed into the cells its closed extent covers; the cell
    edge is the median extent, so a box covers a handful of cells and a cell holds a
    handful of boxes: the work is linear in n plus the pairs found, not n².

    Whatever the input, the memory stays bounded: the cells grow when the boxes would
    cover more than :data:`GRID_ENTRIES` per box (a few huge boxes among small ones), the
    cell keys fit in 64 bits, and the pairs of each cell are formed :data:`GRID_CHUNK`
    at a time (:func:`grid_pair_chunks` yields them so, to a caller that may stop early).
    """
    found = list(grid_pair_chunks(lo, hi))
    if not found:
        empty = np.empty(0, dtype=np.int64)
        return empty, empty
    return np.concatenate([a for a, _ in found]), np.concatenate([b for _, b in found])


def grid_pair_chunks(lo: np.ndarray, hi: np.ndarray) -> Iterator[tuple[np.ndarray, np.ndarray]]:
    """:func:`grid_pairs`, in the same order, a part at a time (each from about
    :data:`GRID_CHUNK` candidates): the memory stays bounded however many pairs touch."""
    n, k = lo.shape
    if n < 2:
        return
    # numpy gathers rows of an (m, 2) array slowly: work with one 1-D array per axis
    lows = [np.ascontiguousarray(lo[:, axis]) for axis in range(k)]
    highs = [np.ascontiguousarray(hi[:, axis]) for axis in range(k)]
    key, owner, lowest = _cell_entries(lo, hi)
    start = np.flatnonzero(np.r_[True, key[1:] != key[:-1]])
    size = np.diff(np.r_[start, key.size])
    group = np.repeat(size, size)  # size of the entry's cell group
    group_start = np.repeat(start, size)
    # entries [e0, e1) are paired with their cell's entries in one go, about GRID_CHUNK pairs
    ends = np.cumsum(group)
    bounds = np.searchsorted(ends, np.arange(GRID_CHUNK, int(ends[-1]), GRID_CHUNK), "right")
    full = (1 << k) - 1
    for e0, e1 in zip(np.r_[0, bounds], np.r_[bounds, key.size], strict=True):
        if e0 >= e1:
            continue
        g = group[e0:e1]
        entries = np.arange(e0, e1)
        second_entry = np.arange(int(g.sum())) + np.repeat(
            group_start[e0:e1] - (np.cumsum(g) - g), g)
        a, b = np.repeat(owner[e0:e1], g), owner[second_entry]
        # A pair shares many cells; keep it once, in the cell holding the lower corner of
        # the two boxes' intersection (both cover that cell whenever they touch): the cell
        # where, along every axis, one of the two boxes begins.
        keep = ((np.repeat(lowest[e0:e1], g) | lowest[second_entry]) == full)
        keep &= np.repeat(entries, g) != second_entry
        for axis in range(k):
            keep &= np.maximum(lows[axis][a], lows[axis][b]) <= np.minimum(
                highs[axis][a], highs[axis][b])  # they touch
        yield a[keep], b[keep]


def touching_pair_chunks(
    lo: np.ndarray, hi: np.ndarray
) -> Iterator[tuple[np.ndarray, np.ndarray]]:
    """Every unordered pair of boxes that touch or overlap, once, as ``(a, b)`` with a ≠ b.

    The pairs of :func:`grid_pairs` without their mirror images, in an order of their own,
    for a fraction of the work: the boxes are hashed on a grid of every axis but the first
    (fewer cells per box, so fewer pairs found twice) and, within a cell, swept along the
    first: sorted by their lower bound, an entry's candidates are the entries after it that
    begin before it ends. Each pair is formed one way, in the one cell where, along every
    hashed axis, one of the two boxes begins. The graph and the validator test both
    directions of each pair themselves. Bounded memory, as :func:`grid_pair_chunks`.
    """
    return _swept_pairs(lo, hi, lo, hi, ())


def overlapping_pair_chunks(
    lo: np.ndarray, hi: np.ndarray, strict: Sequence[bool] | None = None
) -> Iterator[tuple[np.ndarray, np.ndarray]]:
    """:func:`touching_pair_chunks` for relations that need an overlap: exactly the
    unordered pairs that share more than :data:`OVERLAP_MIN` along each ``strict`` axis (all
    by default), ``min(hi) - max(lo) > OVERLAP_MIN`` as the callers would write it, and
    touch along the others.

    Pallets are full of cases in contact (stacked, side by side): the boxes are hashed and
    swept inset by :data:`INSET` along the strict axes, which leaves those contacts out of
    the candidates and keeps every pair that overlaps by more than :data:`OVERLAP_MIN`.
    """
    k = lo.shape[1]
    flags = [True] * k if strict is None else list(strict)
    inset = INSET * np.asarray(flags, dtype=float)
    inner_lo = lo + inset
    # a box thinner than two insets overlaps nothing by OVERLAP_MIN: a point keeps it valid
    inner_hi = np.maximum(hi - inset, inner_lo)
    return _swept_pairs(inner_lo, inner_hi, lo, hi, tuple(i for i in range(k) if flags[i]))


def _swept_pairs(
    lo: np.ndarray, hi: np.ndarray, test_lo: np.ndarray, test_hi: np.ndarray,
    strict: tuple[int, ...],
) -> Iterator[tuple[np.ndarray, np.ndarray]]:
    """The candidates of boxes ``(lo, hi)`` (hashed and swept), kept when the boxes
    ``(test_lo, test_hi)`` overlap by more than OVERLAP_MIN along the ``strict`` axes and
    touch along the others."""
    n, k = lo.shape
    if n < 2:
        return
    lows = [np.ascontiguousarray(lo[:, axis]) for axis in range(k)]
    highs = [np.ascontiguousarray(hi[:, axis]) for axis in range(k)]
    if k > 1:
        key, owner, lowest = _cell_entries(lo[:, 1:], hi[:, 1:], ordered=False)
    else:  # nothing to hash: one cell, swept
        key = np.zeros(n, dtype=np.int64)
        owner, lowest = np.arange(n), np.zeros(n, dtype=np.uint8)
    start = np.flatnonzero(np.r_[True, key[1:] != key[:-1]])
    size = np.diff(np.r_[start, key.size])
    cell = np.repeat(np.arange(start.size, dtype=float), size)
    # sort each cell's entries by their lower bound: z orders the entries by (cell, lower)
    origin = float(lows[0].min())
    stride = 2.0 * (float(highs[0].max()) - origin) + 1.0  # more than any bound's offset
    order = np.lexsort((lows[0][owner], key))
    owner, lowest = owner[order], lowest[order]
    z = cell * stride + (lows[0][owner] - origin)
    # rounding may let in a few entries beginning just after the end (never leave one
    # out): the exact test below drops them; the cell's end bounds the search
    reach = np.searchsorted(z, cell * stride + (highs[0][owner] - origin), "right")
    reach = np.minimum(reach, np.repeat(start + size, size))
    later = reach - np.arange(key.size) - 1  # the entry's candidates follow it
    ends = np.cumsum(later)
    if ends[-1] == 0:
        return
    bounds = np.searchsorted(ends, np.arange(GRID_CHUNK, int(ends[-1]), GRID_CHUNK), "right")
    full = (1 << (k - 1)) - 1
    # the bounds tested, of each entry's box in entry order: the pairs read them in runs
    tests = [(np.ascontiguousarray(test_lo[:, axis])[owner],
              np.ascontiguousarray(test_hi[:, axis])[owner], axis in strict)
             for axis in range(k)]
    swept_hi, swept_lo = highs[0][owner], lows[0][owner]
    for e0, e1 in zip(np.r_[0, bounds], np.r_[bounds, key.size], strict=True):
        g = later[e0:e1]
        total = int(g.sum())
        if total == 0:
            continue
        first = np.repeat(np.arange(e0, e1), g)
        second = np.arange(total) + np.repeat(np.arange(e0 + 1, e1 + 1) - (np.cumsum(g) - g), g)
        if full:
            keep = np.flatnonzero((lowest[first] | lowest[second]) == full)
            first, second = first[keep], second[keep]
        if strict:
            axes = tests
        else:  # the boxes tested are the boxes swept: second begins after first
            keep = np.flatnonzero(swept_hi[first] >= swept_lo[second])
            first, second = first[keep], second[keep]
            axes = tests[1:]
        for low, high, overlap in axes:  # one axis at a time: fewer pairs for the next
            shared_lo = np.maximum(low[first], low[second])
            shared_hi = np.minimum(high[first], high[second])
            keep = np.flatnonzero(
                (shared_hi - shared_lo > OVERLAP_MIN) if overlap else shared_lo <= shared_hi)
            first, second = first[keep], second[keep]
        yield owner[first], owner[second]


def footprint_pair_chunks(
    lo: np.ndarray, hi: np.ndarray
) -> Iterator[tuple[np.ndarray, np.ndarray]]:
    """:func:`overlapping_pair_chunks` of the boxes' footprints (x–y) — the pairs that may
    stand on one another — remembered for the same boxes.

    The validator, G's rest edges and the covered-from-above test each need these pairs
    for one pallet in one selection: the last complete answer of at most
    :data:`FOOTPRINT_MEMO` pairs is kept, keyed by the exact bounds, and handed out again.
    """
    global _footprints
    key = lo[:, :2].tobytes() + hi[:, :2].tobytes()
    memo = _footprints
    if memo is not None and memo[0] == key:
        yield from memo[1]
        return
    found: list[tuple[np.ndarray, np.ndarray]] | None = []
    count = 0
    for a, b in overlapping_pair_chunks(lo[:, :2], hi[:, :2]):
        count += a.size
        if found is not None and count <= FOOTPRINT_MEMO:
            a.flags.writeable = b.flags.writeable = False  # shared with later callers
            found.append((a, b))
        else:
            found = None
        yield a, b
    if found is not None:  # only a complete answer
        _footprints = (key, tuple(found))


_footprints: tuple[bytes, tuple[tuple[np.ndarray, np.ndarray], ...]] | None = None


def _cell_entries(
    lo: np.ndarray, hi: np.ndarray, ordered: bool = True
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One entry per (box, grid cell it covers): ``(key, owner, lowest)``, sorted by cell
    (``ordered``: stably, each cell's entries by box; else as they come).

    ``lowest`` has bit ``axis`` set when the cell is the box's first along that axis. Two
    touching boxes share the cell of their intersection's lower corner, and it is the one
    cell they share where, along every axis, one of them begins (so the pair is kept there
    alone): ``floor((max(lo_a, lo_b) - origin) / cell)`` is the larger of the two boxes'
    first cells, floor and correctly rounded arithmetic being monotonic.
    """
    n, k = lo.shape
    middle = n // 2
    cell = np.maximum(np.partition(hi - lo, middle, axis=0)[middle], 1e-2)  # median, cheaply
    origin = lo.min(axis=0)
    # under 2**(60 // k) cells along an axis: the keys below cannot overflow int64
    cell = np.maximum(cell, (hi.max(axis=0) - origin) / 2.0 ** (60 // k - 1))
    while True:
        first = np.floor((lo - origin) / cell).astype(np.int64)
        count = np.floor((hi - origin) / cell).astype(np.int64) - first + 1  # cells per axis
        if float(count.astype(float).prod(axis=1).sum()) <= GRID_ENTRIES * n:
            break
        cell = cell * 2.0  # a few boxes far larger than the median: coarser cells
    per_box = count.prod(axis=1)
    owner = np.repeat(np.arange(n), per_box)
    local = np.arange(owner.size) - np.repeat(np.cumsum(per_box) - per_box, per_box)
    coords: list[np.ndarray] = [local] * k
    lowest = np.zeros(owner.size, dtype=np.uint8)
    for axis in range(k - 1, -1, -1):  # unravel the entry's local index, last axis fastest
        local, rem = np.divmod(local, count[owner, axis])
        coords[axis] = rem + first[owner, axis]
        lowest |= (rem == 0).astype(np.uint8) << axis
    key = np.zeros(owner.size, dtype=np.int64)
    for axis in range(k):
        key = key * int(coords[axis].max() + 1) + coords[axis]
    order = np.argsort(key, kind="stable" if ordered else None)
    return key[order], owner[order], lowest[order]


def all_pairs(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Every ordered pair ``(a, b)``, ``a != b``, of ``n`` items: the candidates for tiny n."""
    a, b = np.nonzero(~np.eye(n, dtype=bool))
    return a, b


def candidate_pairs(lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Pairs that may touch: all of them for a few rectangles, else :func:`grid_pairs`.

    Below :data:`SMALL` rectangles, testing every pair with numpy costs less than hashing.
    """
    return all_pairs(len(lo)) if len(lo) <= SMALL else grid_pairs(lo, hi)


def rectangles_penetration(
    center_a: Sequence[float],
    half_a: Sequence[float],
    yaw_a: float,
    center_b: Sequence[float],
    half_b: Sequence[float],
    yaw_b: float,
) -> float:
    """Smallest overlap of two yawed rectangles' projections on their four edge normals.

    Separating-axis test: the rectangles interpenetrate by more than ``d`` exactly when
    every projection overlaps by more than ``d``. For unyawed rectangles it is the smaller
    of the x and y interval overlaps.
    """
    axes = []
    for yaw in (yaw_a, yaw_b):
        c, s = math.cos(yaw), math.sin(yaw)
        axes += [(c, s), (-s, c)]
    smallest = math.inf
    for ux, uy in axes:
        bounds = []
        for (cx, cy), (hx, hy), yaw in ((center_a, half_a, yaw_a), (center_b, half_b, yaw_b)):
            c, s = math.cos(yaw), math.sin(yaw)
            # radius of the rectangle projected on (ux, uy)
            r = hx * abs(c * ux + s * uy) + hy * abs(-s * ux + c * uy)
            m = cx * ux + cy * uy
            bounds.append((m - r, m + r))
        (la, ha), (lb, hb) = bounds
        smallest = min(smallest, interval_overlap(la, ha, lb, hb))
    return smallest
