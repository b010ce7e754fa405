"""Algorithm 1 of the paper: score every perceived box and pick the first graspable one.

Build G over the boxes, score them (h, l, s), order by decreasing s (ties by id as
strings) and ask the grasp check box by box until one can be taken. Pure: no
simulator; the grasp check is pluggable (see :mod:`depal.selection.grasping`).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from pydantic import BaseModel, ConfigDict

from depal.errors import DataError
from depal.selection.cases import Box, GraspMode, Request, make_requests
from depal.selection.graph import DependencyGraph, build_graph
from depal.selection.grasping import GraspCheck, geometric_grasp
from depal.selection.pallet import Pallet
from depal.selection.scores import combined_score, position_priority, request_priority
from depal.selection.strategies import Strategy, stable_order
from depal.selection.validation import request_problems, weight_problems

__all__ = [
    "TIE_DECIMALS",
    "BoxScore",
    "BoxScoreJSON",
    "SelectionJSON",
    "SelectionResult",
    "score_order",
    "select",
]

@dataclass(frozen=True, slots=True)
class BoxScore:
    """One box's scores in one selection: h (position), l (requests), s (Eq. 3).

    A plain dataclass, not a pydantic model: Algorithm 1 makes one per box per call, and
    at 1,000 boxes pydantic's construction alone would cost half the 20 ms budget.
    """

    id: str
    h: float
    l: float  # noqa: E741  (the paper's name)
    s: float
    graspable: bool | None
    """None when Algorithm 1 stopped before checking this box."""
    grasp: GraspMode | None = None

    def to_json(self) -> dict[str, Any]:
        return {"id": self.id, "h": self.h, "l": self.l, "s": self.s, "graspable": self.graspable}


@dataclass(frozen=True, slots=True)
class SelectionResult:
    """One run of Algorithm 1; :meth:`to_json` is the ``depal select --json`` contract."""

    w: float
    boxes: list[BoxScore]
    order: list[str]
    """Every box by decreasing s, ties by id."""
    selected: str | None
    """The first graspable box in ``order``; None when none is."""
    grasp: GraspMode | None = None
    graph: DependencyGraph | None = field(default=None, repr=False, compare=False)
    """G over the boxes; its edges are listed only when asked for (sorting them costs)."""

    @property
    def edges(self) -> list[tuple[str, str]]:
        """G's edges ``(b1, b2)``, b2 on or in front of b1, sorted."""
        return self.graph.edges() if self.graph is not None else []

    def score(self, box_id: str) -> BoxScore:
        return next(b for b in self.boxes if b.id == box_id)

    def to_json(self) -> dict[str, Any]:
        return {
            "w": self.w,
            "boxes": [b.to_json() for b in self.boxes],
            "edges": [list(e) for e in self.edges],
            "order": list(self.order),
            "selected": self.selected,
        }


class BoxScoreJSON(BaseModel):
    """One entry of ``boxes`` in the ``depal select --json`` output."""

    model_config = ConfigDict(extra="forbid")

    id: str
    h: float
    l: float  # noqa: E741
    s: float
    graspable: bool | None


class SelectionJSON(BaseModel):
    """The ``depal select --json`` contract (docs/selection.md); ``depal schema selection``
    prints it."""

    model_config = ConfigDict(extra="forbid")

    w: float
    boxes: list[BoxScoreJSON]
    edges: list[tuple[str, str]]
    order: list[str]
    selected: str | None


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
    strategy: Strategy | str = Strategy.H_PLUS_L,
) -> SelectionResult:
    """One run of Algorithm 1 over the perceived ``boxes``.

    ``strategy`` (:mod:`depal.selection.strategies`) is the order the grasp check is asked
    in: the paper's Eq. 3 (``h_plus_l``, the default), h alone (``h_only``: requests are
    ignored, s = h) or ``stable`` (the blockers of open requests first, pillars avoided;
    s is still reported as Eq. 3 gives it).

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
    strategy = Strategy(strategy)
    weight = 0.0 if strategy is Strategy.H_ONLY else w
    s = {box_id: combined_score(h[box_id], l_of[box_id], weight) for box_id in h}
    order = (stable_order(box_list, graph, h, l_of) if strategy is Strategy.STABLE
             else score_order(s))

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
