"""Case study 2: ten cases in one frontal line, the last by position requested.

With w = 0.2 and b1 requested at p = 0.2, b1 is stored last by h alone and earlier with
the request: :func:`run_case2` gives both storing sequences with each case's h, l and s.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from depal.errors import DataError
from depal.experiments.episode import Modality
from depal.selection.algorithm1 import select
from depal.selection.cases import make_requests
from depal.selection.pallet import Pallet
from depal.selection.validation import request_problems

__all__ = ["Case2Result", "run_case2"]


@dataclass
class Case2Result:
    """Case study 2: one line of cases, one request, the two storing sequences."""

    w: float
    requests: dict[str, float]
    steps: dict[Modality, list[dict[str, float | str]]]
    """Per modality, per store: the box and its h, l, s when it was selected."""

    def order(self, modality: Modality) -> list[str]:
        return [str(step["id"]) for step in self.steps[modality]]

    def to_json(self) -> dict[str, Any]:
        """The ``depal experiment case2 --json`` contract (``steps`` added for the scores)."""
        return {
            "w": self.w,
            "requests": dict(self.requests),
            **{m.value: {"order": self.order(m), "steps": self.steps[m]} for m in Modality},
        }


def run_case2(
    pallet: Pallet, w: float = 0.2, requests: Mapping[str, float] | None = None
) -> Case2Result:
    """Store the whole pallet in both modalities, the requests known from the start."""
    requests = dict(requests if requests is not None else {"b1": 0.2})
    problems = request_problems(pallet.ids(), make_requests(requests))  # an empty pallet too
    if problems:
        raise DataError(problems)
    steps: dict[Modality, list[dict[str, float | str]]] = {}
    for m in Modality:
        boxes = {b.id: b for b in pallet.boxes}
        pending = dict(requests) if m is Modality.H_PLUS_L else {}
        weight = w if m is Modality.H_PLUS_L else 0.0
        steps[m] = []
        while boxes:
            result = select(list(boxes.values()), pending, weight)
            if result.selected is None:
                raise RuntimeError(f"{m}: no graspable box among {sorted(boxes)}")
            score = result.score(result.selected)
            steps[m].append({"id": score.id, "h": score.h, "l": score.l, "s": score.s})
            del boxes[result.selected]
            pending.pop(result.selected, None)
    return Case2Result(w=w, requests=requests, steps=steps)
