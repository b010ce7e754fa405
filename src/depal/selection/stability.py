"""Free-standing pillars (the paper's Fig. 9): a measure of how unstable a partial pallet is.

A box is *isolated* when no remaining box stands beside it at its height: none whose
z-range overlaps its own, whose footprint faces one of its four sides (overlapping
along that side) and is at most :data:`NEIGHBOUR_GAP` away. A *pillar* is a stack of
two or more isolated boxes, one resting on the other: a column whose neighbours on all
sides have been taken away. A single last case on a full layer is not a pillar.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import TYPE_CHECKING

import numpy as np

from depal.selection.geometry import OVERLAP_MIN, extents
from depal.selection.graph import REST, build_graph

if TYPE_CHECKING:
    from depal.selection.cases import Box

__all__ = ["NEIGHBOUR_GAP", "PillarCounter"]

#: A case within this distance of a side counts as a neighbour it can lean on (m); the
#: generator leaves handling gaps of up to 2 cm per case, so 4 cm between two cases.
NEIGHBOUR_GAP = 0.05


class PillarCounter:
    """Counts pillars among the remaining boxes of one pallet; built once, queried per state."""

    __slots__ = ("index", "lateral", "rest")

    def __init__(self, boxes: Sequence[Box]) -> None:
        self.index = {b.id: i for i, b in enumerate(boxes)}
        n = len(boxes)
        lo, hi = extents(boxes)
        over = np.minimum(hi[:, None, :], hi[None, :, :]) - np.maximum(
            lo[:, None, :], lo[None, :, :]
        )
        ox, oy, oz = over[..., 0], over[..., 1], over[..., 2]
        facing = ((ox > OVERLAP_MIN) & (oy >= -NEIGHBOUR_GAP)) | (
            (oy > OVERLAP_MIN) & (ox >= -NEIGHBOUR_GAP)
        )
        self.lateral = facing & (oz > OVERLAP_MIN) & ~np.eye(n, dtype=bool)
        self.rest = np.zeros((n, n), dtype=bool)  # rest[i, j]: j rests on i
        graph = build_graph(boxes).graph
        for tail, head, kind in graph.edges(data="kind"):
            if kind == REST:
                self.rest[self.index[tail], self.index[head]] = True
        self.lateral &= ~(self.rest | self.rest.T)  # a box is not its own support's neighbour

    def count(self, remaining: Iterable[str]) -> int:
        """Pillars standing among the ``remaining`` box ids."""
        mask = np.zeros(len(self.index), dtype=bool)
        mask[[self.index[i] for i in remaining]] = True
        isolated = mask & ~(self.lateral & mask[None, :]).any(axis=1)
        carries = (self.rest & isolated[None, :]).any(axis=1)  # an isolated box rests on it
        carried = (self.rest & isolated[:, None]).any(axis=0)  # it rests on an isolated box
        return int(np.count_nonzero(isolated & carries & ~carried))
