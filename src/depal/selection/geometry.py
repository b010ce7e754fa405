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
    "OVERLAP_MIN",
    "SMALL",
    "STACK_GAP",
    "all_pairs",
    "candidate_pairs",
    "extents",
    "grid_pair_chunks",
    "grid_pairs",
    "interval_overlap",
    "rectangles_penetration",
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
    empty = np.empty(0, dtype=np.int64)
    if n < 2:
        return
    # numpy gathers rows of an (m, 2) array slowly: work with one 1-D array per axis
    lows = [np.ascontiguousarray(lo[:, axis]) for axis in range(k)]
    highs = [np.ascontiguousarray(hi[:, axis]) for axis in range(k)]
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
    coords: list[np.ndarray] = [empty] * k
    for axis in range(k - 1, -1, -1):  # unravel the entry's local index, last axis fastest
        local, rem = np.divmod(local, count[:, axis][owner])
        coords[axis] = rem + first[:, axis][owner]
    key = np.zeros(owner.size, dtype=np.int64)
    for axis in range(k):
        key = key * int(coords[axis].max() + 1) + coords[axis]

    order = np.argsort(key, kind="stable")
    key, owner = key[order], owner[order]
    coords = [c[order] for c in coords]
    start = np.flatnonzero(np.r_[True, key[1:] != key[:-1]])
    size = np.diff(np.r_[start, key.size])
    group = np.repeat(size, size)  # size of the entry's cell group
    group_start = np.repeat(start, size)
    # entries [e0, e1) are paired with their cell's entries in one go, about GRID_CHUNK pairs
    ends = np.cumsum(group)
    bounds = np.searchsorted(ends, np.arange(GRID_CHUNK, int(ends[-1]), GRID_CHUNK), "right")
    for e0, e1 in zip(np.r_[0, bounds], np.r_[bounds, key.size], strict=True):
        if e0 >= e1:
            continue
        g = group[e0:e1]
        first_entry = np.repeat(np.arange(e0, e1), g)
        offset = np.arange(first_entry.size) - np.repeat(np.cumsum(g) - g, g)
        second_entry = np.repeat(group_start[e0:e1], g) + offset
        a, b = owner[first_entry], owner[second_entry]
        # A pair shares many cells; keep it once, in the cell holding the lower corner of
        # the two boxes' intersection (both cover that cell whenever they touch).
        keep = a != b
        for axis in range(k):
            low = np.maximum(lows[axis][a], lows[axis][b])
            keep &= low <= np.minimum(highs[axis][a], highs[axis][b])  # they touch
            corner = np.floor((low - origin[axis]) / cell[axis]).astype(np.int64)
            keep &= corner == coords[axis][first_entry]
        yield a[keep], b[keep]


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
