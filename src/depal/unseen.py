"""The supports a perceived load implies beyond what the graph of exact boxes finds.

A case believed to stand higher than anything seen under it stands on something no camera
sees; :func:`over_unseen` names it and the cases that unseen support may stand on, which
the dependency graph must not let the arm lift first. A case believed to sink into the top
of the case under it stands on it: the camera misjudged a bottom it cannot see
(:func:`sunk_into`); one believed to pass deeper through the top of a lower case than
that stands on it at least in part (:func:`passes_through`).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from depal.cell.perception import SNAP
from depal.selection.cases import Box
from depal.selection.geometry import OVERLAP_MIN, extents
from depal.selection.graph import SIDE_SLACK

__all__ = ["over_unseen", "passes_through", "sunk_into"]

#: How far (m) a perceived case's bottom may sink into the top under it and still be taken
#: to stand on it. A bottom is only ever inferred (from a side's height, or the top's height
#: and a manifest size): 1–2 cm off is common, and two solid cases cannot overlap.
SINK = 0.03


def over_unseen(boxes: Sequence[Box], floor: float) -> list[tuple[str, str]]:
    """(under, over) for each case ``over`` believed to stand higher than anything seen
    under it and above the pallet's top ``floor`` (a case the cameras cannot see carries
    it), and each case ``under`` lower under its footprint: the unseen case may stand on
    ``under``, which lifted would drag it and ``over`` down."""
    if len(boxes) < 2:
        return []
    lo, hi = extents(boxes)
    ox, oy = _footprint_overlaps(lo, hi)
    # [i, j]: j's top lies under i's footprint, lower than i's bottom
    under = (ox > SIDE_SLACK) & (oy > SIDE_SLACK) & (hi[None, :, 2] < lo[:, None, 2] + SNAP)
    np.fill_diagonal(under, False)
    out = []
    for i, b in enumerate(boxes):
        if lo[i, 2] < floor + SNAP:
            continue  # on the pallet
        tops = hi[under[i], 2]
        if len(tops) and float(tops.max()) > lo[i, 2] - SNAP:
            continue  # on what is seen under it
        out += [(boxes[j].id, b.id) for j in np.flatnonzero(under[i])]
    return out


def sunk_into(boxes: Sequence[Box]) -> list[tuple[str, str]]:
    """(under, over) for each pair whose footprints overlap and where ``over``'s bottom is
    believed up to :data:`SINK` inside ``under``'s top: ``over`` stands on ``under``, as
    solid cases do, though the exact-box graph (which wants the two within a centimetre)
    does not say so. Lifted, ``under`` would drag ``over`` with it."""
    if len(boxes) < 2:
        return []
    lo, hi = extents(boxes)
    ox, oy = _footprint_overlaps(lo, hi)
    # [i, j]: j's bottom is inside i's top, no deeper than SINK, and j reaches higher
    sunk = ((ox > OVERLAP_MIN) & (oy > OVERLAP_MIN) & (lo[None, :, 2] < hi[:, None, 2])
            & (lo[None, :, 2] >= hi[:, None, 2] - SINK) & (hi[None, :, 2] > hi[:, None, 2]))
    np.fill_diagonal(sunk, False)
    return [(boxes[i].id, boxes[j].id) for i, j in zip(*np.nonzero(sunk), strict=True)]


def passes_through(boxes: Sequence[Box]) -> list[tuple[str, str]]:
    """(under, over) for each pair whose footprints overlap by more than
    :data:`~depal.selection.graph.SIDE_SLACK` both ways and where ``over``, reaching
    higher, is believed to pass more than :data:`SINK` down through ``under``'s top.

    Solid cases do not: ``over``'s bottom, which the cameras did not see, is on ``under``
    where their footprints meet (seed 10's b15, tilted 3° onto the edge of b9's top, was
    believed to stand 25 cm lower, and fell when b9 was lifted)."""
    if len(boxes) < 2:
        return []
    lo, hi = extents(boxes)
    ox, oy = _footprint_overlaps(lo, hi)
    # [i, j]: j's bottom is more than SINK under i's top, and j's top above it
    through = ((ox > SIDE_SLACK) & (oy > SIDE_SLACK) & (lo[None, :, 2] < hi[:, None, 2] - SINK)
               & (hi[None, :, 2] > hi[:, None, 2] + SINK))
    np.fill_diagonal(through, False)
    return [(boxes[i].id, boxes[j].id) for i, j in zip(*np.nonzero(through), strict=True)]


def _footprint_overlaps(lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """[i, j]: how far the footprints of boxes i and j (extents ``lo``, ``hi``) overlap in
    x and in y (negative: apart)."""
    ox = np.minimum(hi[:, None, 0], hi[None, :, 0]) - np.maximum(lo[:, None, 0], lo[None, :, 0])
    oy = np.minimum(hi[:, None, 1], hi[None, :, 1]) - np.maximum(lo[:, None, 1], lo[None, :, 1])
    return ox, oy
