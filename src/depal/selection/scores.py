"""The paper's scores: position priority h (Eq. 1), request priority l (Eq. 2), s (Eq. 3).

h favours high, frontal and lateral boxes (top-to-down, sides-to-centre, front first);
l hands a request's priority to every box that blocks the requested one; s mixes them
with the weight w. The baseline modality is s = h (no requests, w = 0).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from depal.selection.cases import Box, Request
    from depal.selection.graph import DependencyGraph

__all__ = ["H_WEIGHTS", "combined_score", "position_priority", "request_priority"]

#: Eq. 1's weights on |y|, (x_max − x) and z: height first, then frontality, then the sides.
H_WEIGHTS = (1 / 7, 2 / 7, 4 / 7)


def position_priority(boxes: Sequence[Box]) -> dict[str, float]:
    """h(b) = 1/7 |y_b| + 2/7 (x_max − x_b) + 4/7 z_b, x_max the deepest centre among ``boxes``."""
    if not boxes:
        return {}
    x_max = max(b.center[0] for b in boxes)
    wy, wx, wz = H_WEIGHTS
    return {
        b.id: wy * abs(b.center[1]) + wx * (x_max - b.center[0]) + wz * b.center[2] for b in boxes
    }


def request_priority(graph: DependencyGraph, requests: Iterable[Request]) -> dict[str, float]:
    """l(b) = max p(x) over requested x with b ∈ T(x); 0 for a box that blocks no request.

    One traversal per request (its reachable set), not one per box: O(r (V + E)).
    """
    l_of = dict.fromkeys(graph.index, 0.0)
    for request in requests:
        for box_id in graph.blocking(request.box):
            if request.priority > l_of[box_id]:
                l_of[box_id] = request.priority
    return l_of


def combined_score(h: float, l: float, w: float) -> float:  # noqa: E741
    """s(b) = w l(b) + (1 − w) h(b)."""
    return w * l + (1.0 - w) * h
