"""Algorithm 1 of the paper: score every perceived box and pick the first graspable one.

Build G over the boxes, score them (h, l, s), order by decreasing s (ties by id as
strings) and ask the grasp check box by box until one can be taken. Pure: no
simulator; the grasp check is pluggable (see :mod:`depal.grasping`).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence

from depal.errors import DataError
from depal.graph import DependencyGraph, build_graph
from depal.grasping import GraspCheck, geometric_grasp
from depal.models import Box, BoxScore, GraspMode, Pallet, Request, SelectionResult, make_requests
from depal.scores import combined_score, position_priority, request_priority
from depal.validation import request_problems, weight_problems

__all__ = ["TIE_DECIMALS", "score_order", "select"]

#: Scores equal to this many decimals are ties (then the smaller id goes first), so that
#: two boxes placed symmetrically do not swap on a rounding error.
TIE_DECIMALS = 9


def score_order(s: Mapping[str, float]) -> list[str]:
    """Box ids by decreasing s, ties broken by id compared as strings."""
    return sorted(s, key=lambda box_id: (-round(s[box_id], TIE_DECIMALS), box_id))


def select(
    boxes: Pallet | Sequence[Box],
    requests: Iterable[Request] | Mapping[str, float] = (),
    w: float = 0.5,
    graspable: GraspCheck = geometric_grasp,
    *,
    evaluate_all: bool = False,
    graph: DependencyGraph | None = None,
) -> SelectionResult:
    """One run of Algorithm 1 over the perceived ``boxes``.

    ``selected`` is None only when no box can be grasped. With ``evaluate_all`` every box's
    graspability is reported (``depal select`` shows it); otherwise, as in the paper, the
    check stops at the first graspable box and later boxes report ``graspable=None``.
    """
    box_list = list(boxes.boxes if isinstance(boxes, Pallet) else boxes)
    request_list = make_requests(requests)
    problems = weight_problems(w) + request_problems((b.id for b in box_list), request_list)
    if problems:
        raise DataError(problems)

    graph = graph if graph is not None else build_graph(box_list)
    h = position_priority(box_list)
    l_of = request_priority(graph, request_list)
    s = {box_id: combined_score(h[box_id], l_of[box_id], w) for box_id in h}
    order = score_order(s)

    by_id = {b.id: b for b in box_list}
    modes: dict[str, GraspMode | None] = {}
    selected: str | None = None
    for box_id in order:
        modes[box_id] = graspable(by_id[box_id], box_list, graph)
        if modes[box_id] is not None and selected is None:
            selected = box_id
            if not evaluate_all:
                break

    scores = [
        BoxScore(
            id=b.id,
            h=h[b.id],
            l=l_of[b.id],
            s=s[b.id],
            graspable=(modes[b.id] is not None) if b.id in modes else None,
            grasp=modes.get(b.id),
        )
        for b in box_list
    ]
    return SelectionResult(
        w=w,
        boxes=scores,
        order=order,
        selected=selected,
        grasp=modes.get(selected) if selected is not None else None,
        graph=graph,
    )
