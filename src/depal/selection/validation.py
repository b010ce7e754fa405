"""Physical plausibility of a pallet and of requests on it, as lists of one-line problems.

A pallet is plausible when its ids are unique, no two boxes interpenetrate by more than
1 mm along every axis, and each box stands on the floor (z = 0) or on another box's top
(within 1 cm, footprints overlapping). The checks use the same spatial hashing as the
dependency graph, so validating 10,000 boxes is not a quadratic job.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Iterable, Sequence
from typing import TYPE_CHECKING

import numpy as np

from depal.selection.geometry import (
    OVERLAP_MIN,
    STACK_GAP,
    extents,
    footprint_pair_chunks,
    grid_pair_chunks,
    rectangles_penetration,
)

if TYPE_CHECKING:
    from depal.selection.cases import Box, Request

__all__ = ["MAX_CLASHES", "pallet_problems", "request_problems", "weight_problems"]

MAX_CLASHES = 100
"""Interpenetrations listed before the check stops: past them the file is no pallet at all
(10,000 cases in one place would otherwise make 50 million lines)."""


def pallet_problems(boxes: Sequence[Box]) -> list[str]:
    """Every reason the boxes cannot be a real pallet, one line each (empty: plausible)."""
    problems = [
        f"box {box_id}: duplicate id ({count} boxes have it)"
        for box_id, count in Counter(b.id for b in boxes).items()
        if count > 1
    ]
    if not boxes:
        return problems
    lo, hi = extents(boxes)
    for i in np.flatnonzero(lo[:, 2] < -STACK_GAP):
        problems.append(f"box {boxes[i].id}: bottom at z={lo[i, 2]:.3f} m is below the floor (z=0)")

    supported = np.abs(lo[:, 2]) <= STACK_GAP
    if not _supported_if_apart(boxes, lo, hi, supported):
        # some cases interpenetrate: list them in the grid's order, as always
        supported = np.abs(lo[:, 2]) <= STACK_GAP
        if _list_clashes(boxes, lo, hi, supported, problems):
            return problems
    for i in np.flatnonzero(~supported):
        if lo[i, 2] >= -STACK_GAP:
            problems.append(
                f"box {boxes[i].id}: floats: its bottom at z={lo[i, 2]:.3f} m is neither on the "
                "floor nor within 1 cm of another box's top"
            )
    return problems


def _supported_if_apart(
    boxes: Sequence[Box], lo: np.ndarray, hi: np.ndarray, supported: np.ndarray
) -> bool:
    """Mark the boxes that rest on another; False, and ``supported`` half done, as soon as
    two cases interpenetrate (then :func:`_list_clashes` starts again, in order).

    Each pair of overlapping footprints is found once (with the same arithmetic as
    :func:`_list_clashes`) and tested both ways: the pallets that pass are the same.
    """
    loz, hiz = np.ascontiguousarray(lo[:, 2]), np.ascontiguousarray(hi[:, 2])
    for a, b in footprint_pair_chunks(lo, hi):  # remembered for G and the grasp check
        clash = np.minimum(hiz[a], hiz[b]) - np.maximum(loz[a], loz[b]) > OVERLAP_MIN
        for i, j in zip(a[clash].tolist(), b[clash].tolist(), strict=True):
            first, second = boxes[min(i, j)], boxes[max(i, j)]
            if not ((first.yaw or second.yaw) and _yawed_apart(first, second)):
                return False
        supported[a[np.abs(loz[a] - hiz[b]) <= STACK_GAP]] = True
        supported[b[np.abs(loz[b] - hiz[a]) <= STACK_GAP]] = True
    return True


def _list_clashes(
    boxes: Sequence[Box], lo: np.ndarray, hi: np.ndarray, supported: np.ndarray,
    problems: list[str],
) -> bool:
    """Append a line per pair of interpenetrating cases and mark the supported boxes; True
    when it stopped at :data:`MAX_CLASHES`."""
    clashes = 0
    for a, b in grid_pair_chunks(lo[:, :2], hi[:, :2]):  # a part at a time: bounded memory
        overlap = np.minimum(hi[a], hi[b]) - np.maximum(lo[a], lo[b])
        footprint = (overlap[:, 0] > OVERLAP_MIN) & (overlap[:, 1] > OVERLAP_MIN)

        clash = footprint & (overlap[:, 2] > OVERLAP_MIN) & (a < b)
        for i, j in zip(a[clash], b[clash], strict=True):
            first, second = boxes[i], boxes[j]
            if (first.yaw or second.yaw) and _yawed_apart(first, second):
                continue
            if clashes == MAX_CLASHES:
                problems.append(f"pallet: more than {MAX_CLASHES} pairs of cases interpenetrate; "
                                "the rest are not listed")
                return True
            clashes += 1
            x, y, z = (1000 * (np.minimum(hi[i], hi[j]) - np.maximum(lo[i], lo[j]))).round()
            problems.append(
                f"box {second.id}: interpenetrates box {first.id} "
                f"(overlap {x:.0f} x {y:.0f} x {z:.0f} mm; at most 1 mm allowed)"
            )

        resting = footprint & (np.abs(lo[a, 2] - hi[b, 2]) <= STACK_GAP)
        supported[a[resting]] = True
    return False


def _yawed_apart(first: Box, second: Box) -> bool:
    """Whether two boxes whose bounding boxes clash are in fact apart by the separating axes."""
    half = [(0.5 * b.size[0], 0.5 * b.size[1]) for b in (first, second)]
    depth = rectangles_penetration(
        first.center[:2], half[0], first.yaw, second.center[:2], half[1], second.yaw
    )
    return depth <= OVERLAP_MIN


def request_problems(box_ids: Iterable[str], requests: Iterable[Request]) -> list[str]:
    """Requests for boxes that are not on the pallet."""
    known = set(box_ids)
    return [f"request {r.box}: box not on the pallet" for r in requests if r.box not in known]


def weight_problems(w: float) -> list[str]:
    """The mixing weight of Eq. 3 must lie in [0, 1]."""
    return [] if 0.0 <= w <= 1.0 else [f"w: {w!r} must be in [0, 1]"]
