"""Axis-aligned extents of boxes and the spatial hashing that finds neighbouring pairs.

Pure numpy; no simulator. Every relation depal derives from geometry (rests on,
occludes, supports, interpenetrates) is computed from the extents built here, with
the tolerances defined here, so the fast and the naive graph builders and the
pallet validator agree to the bit.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from depal.models import Box

__all__ = [
    "OVERLAP_MIN",
    "STACK_GAP",
    "extents",
    "grid_pairs",
    "interval_overlap",
    "rectangles_penetration",
]

#: Two intervals overlap when they share more than this (m). Shorter shared lengths are
#: contact (or perception noise), never overlap: the same 1 mm that decides interpenetration.
OVERLAP_MIN = 1e-3
#: A box rests on another when its bottom is within this distance of the other's top (m).
STACK_GAP = 0.01


def extents(boxes: Sequence[Box]) -> tuple[np.ndarray, np.ndarray]:
    """``(lo, hi)``, two ``(n, 3)`` arrays: each box's axis-aligned bounding box.

    A yawed box is represented by the bounding box of its rotated footprint, which is
    conservative for the dependency graph: it may add a dependency, never miss one.
    """
    n = len(boxes)
    center = np.empty((n, 3))
    half = np.empty((n, 3))
    for i, box in enumerate(boxes):
        center[i] = box.center
        sx, sy, sz = box.size
        if box.yaw:
            c, s = abs(math.cos(box.yaw)), abs(math.sin(box.yaw))
            half[i] = (0.5 * (c * sx + s * sy), 0.5 * (s * sx + c * sy), 0.5 * sz)
        else:
            half[i] = (0.5 * sx, 0.5 * sy, 0.5 * sz)
    return center - half, center + half


def interval_overlap(lo_a: float, hi_a: float, lo_b: float, hi_b: float) -> float:
    """Length shared by ``[lo_a, hi_a]`` and ``[lo_b, hi_b]`` (negative: the gap between)."""
    return min(hi_a, hi_b) - max(lo_a, lo_b)


def grid_pairs(lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Ordered pairs ``(a, b)``, ``a != b``, of rectangles that share a cell of a uniform grid.

    ``lo`` and ``hi`` are ``(n, 2)``: the rectangles' corners in some plane. Every pair
    whose rectangles touch or overlap is returned (a superset: callers filter). Each
    rectangle is hashed into the cells its closed extent covers; the cell edge is the
    median rectangle extent, so a rectangle covers a handful of cells and a cell holds a
    handful of rectangles: the work is linear in n plus the pairs found, not n².
    """
    n = len(lo)
    if n < 2:
        empty = np.empty(0, dtype=np.int64)
        return empty, empty
    span = hi - lo
    cell = np.maximum(np.median(span, axis=0), 1e-2)
    origin = lo.min(axis=0)
    first = np.floor((lo - origin) / cell).astype(np.int64)
    last = np.floor((hi - origin) / cell).astype(np.int64)
    count = last - first + 1  # cells covered along each axis
    per_box = count[:, 0] * count[:, 1]
    owner = np.repeat(np.arange(n), per_box)
    local = np.arange(owner.size) - np.repeat(np.cumsum(per_box) - per_box, per_box)
    ny = count[owner, 1]
    cx = first[owner, 0] + local // ny
    cy = first[owner, 1] + local % ny
    key = cx * (int(last[:, 1].max()) + 1) + cy

    order = np.argsort(key, kind="stable")
    key, owner = key[order], owner[order]
    _, start, size = np.unique(key, return_index=True, return_counts=True)
    group = np.repeat(size, size)  # size of the entry's cell group
    group_start = np.repeat(start, size)
    a = np.repeat(owner, group)
    offset = np.arange(a.size) - np.repeat(np.cumsum(group) - group, group)
    b = owner[np.repeat(group_start, group) + offset]
    keep = a != b
    code = np.unique(a[keep] * n + b[keep])  # a pair sharing several cells counts once
    return code // n, code % n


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
