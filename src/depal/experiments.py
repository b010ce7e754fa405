"""The paper's case studies (§III-B/C) as reproducible, seeded experiments.

An episode depalletizes one pallet to the end in each modality: the baseline s = h
(requests ignored) and s = w l + (1 − w) h. A :class:`StoringEngine` runs one
modality: it is asked to take a request into account and to store the next box
(Algorithm 1, then the store task, then the box is gone). :class:`DirectEngine` does
this by calling :func:`depal.selection.select`; an executive-driven engine provides the
same three methods. Both modalities advance in lock-step so that a request arriving at
step k names a case that is still on both pallets and reaches both at the same step.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from enum import StrEnum
from typing import Any, Protocol

import numpy as np

from depal.generator import PalletSpec, generate_pallet
from depal.grasping import GraspCheck, geometric_grasp
from depal.models import Box, Pallet
from depal.selection import select
from depal.stability import PillarCounter

__all__ = [
    "PAPER_TABLE1",
    "Case2Result",
    "DirectEngine",
    "EpisodeResult",
    "Modality",
    "RequestSpec",
    "StoringEngine",
    "Table1Result",
    "run_case2",
    "run_episode",
    "run_table1",
]

#: The paper's Table I: w → ((h-only avg, std), (h+l avg, std)).
PAPER_TABLE1: dict[float, tuple[tuple[float, float], tuple[float, float]]] = {
    0.1: ((12.74, 9.91), (11.14, 9.89)),
    0.3: ((13.10, 10.02), (9.18, 8.92)),
    0.5: ((12.81, 9.19), (7.81, 7.34)),
    0.7: ((13.03, 9.73), (7.69, 7.45)),
    0.9: ((12.84, 9.47), (7.34, 7.13)),
}


class Modality(StrEnum):
    """Which score Algorithm 1 orders by."""

    H_ONLY = "h_only"
    """The baseline: s = h; requests do not change the order."""
    H_PLUS_L = "h_plus_l"
    """Eq. 3: s = w l + (1 − w) h."""


class StoringEngine(Protocol):
    """One modality's run over one pallet: requests come in, boxes go out one at a time."""

    def remaining(self) -> list[str]:
        """Ids of the boxes still on the pallet."""
        ...

    def request(self, box: str, priority: float) -> None:
        """A logistic request arrives (a world change); it holds until the box is stored."""
        ...

    def store_next(self) -> str | None:
        """Select a box (Algorithm 1), store it, remove it; its id, or None when stuck."""
        ...


EngineFactory = Callable[[Pallet, float, Modality], StoringEngine]


class DirectEngine:
    """Algorithm 1 called directly; storing is instant and always succeeds."""

    def __init__(
        self, pallet: Pallet, w: float, modality: Modality, grasp: GraspCheck = geometric_grasp
    ) -> None:
        self._boxes: dict[str, Box] = {b.id: b for b in pallet.boxes}
        self._pending: dict[str, float] = {}
        self._w = w if modality is Modality.H_PLUS_L else 0.0
        self._use_requests = modality is Modality.H_PLUS_L
        self._grasp = grasp

    def remaining(self) -> list[str]:
        return list(self._boxes)

    def request(self, box: str, priority: float) -> None:
        self._pending[box] = max(priority, self._pending.get(box, 0.0))

    def store_next(self) -> str | None:
        if not self._boxes:
            return None
        requests = self._pending if self._use_requests else {}
        chosen = select(list(self._boxes.values()), requests, self._w, self._grasp).selected
        if chosen is not None:
            del self._boxes[chosen]
            self._pending.pop(chosen, None)
        return chosen


@dataclass(frozen=True, slots=True)
class RequestSpec:
    """How requests arise during a run (choices and reasons in docs/results.md)."""

    count: tuple[int, int] = (4, 7)
    """Smallest and largest number of requests in one run (uniform)."""
    priority: tuple[float, float] = (0.0, 1.0)
    """Range of a request's priority (uniform)."""
    window: float = 0.8
    """Requests arrive at a step drawn uniformly from the first ``window`` of the run."""


@dataclass
class EpisodeResult:
    """What one pallet gave in both modalities."""

    requests: list[tuple[int, str, float]]
    """(arrival step, box, priority): the step is the number of boxes stored before it came."""
    waits: dict[Modality, dict[str, int]] = field(default_factory=dict)
    """Per requested box: boxes stored after the request arrived and before that box."""
    sequences: dict[Modality, list[str]] = field(default_factory=dict)
    pillars: dict[Modality, list[int]] = field(default_factory=dict)
    """Pillars standing after each store."""


def run_episode(
    pallet: Pallet,
    w: float,
    rng: np.random.Generator,
    requests: RequestSpec | None = None,
    engine: EngineFactory = DirectEngine,
    pillars: PillarCounter | None = None,
) -> EpisodeResult:
    """Depalletize ``pallet`` in both modalities, with the same requests at the same steps."""
    spec = requests or RequestSpec()
    n = len(pallet.boxes)
    horizon = max(1, round(spec.window * n))
    arrivals = sorted(rng.integers(0, horizon, size=rng.integers(spec.count[0], spec.count[1] + 1)))
    engines = {m: engine(pallet, w, m) for m in Modality}
    asked: dict[Modality, dict[str, int]] = {m: {} for m in Modality}
    result = EpisodeResult(requests=[])
    for m in Modality:
        result.waits[m], result.sequences[m], result.pillars[m] = {}, [], []
    counter = pillars if pillars is not None else PillarCounter(pallet.boxes)
    pending = list(arrivals)
    for step in range(n):
        while pending and pending[0] == step:
            pending.pop(0)
            on_both = set.intersection(*(set(e.remaining()) for e in engines.values()))
            free = sorted(on_both - set().union(*(a.keys() for a in asked.values())))
            if not free:
                continue
            box = free[int(rng.integers(len(free)))]
            priority = float(rng.uniform(*spec.priority))
            result.requests.append((step, box, priority))
            for m, e in engines.items():
                e.request(box, priority)
                asked[m][box] = step
        for m, e in engines.items():
            stored = e.store_next()
            if stored is None:
                raise RuntimeError(f"{m}: no graspable box with {len(e.remaining())} left")
            result.sequences[m].append(stored)
            if stored in asked[m]:
                result.waits[m][stored] = step - asked[m].pop(stored)
            result.pillars[m].append(counter.count(e.remaining()))
    return result


# --- case study 1 -----------------------------------------------------------------------


def _stats(values: Sequence[float]) -> dict[str, float | int]:
    data = np.asarray(values, dtype=float)
    std = float(data.std(ddof=1)) if data.size > 1 else 0.0
    return {"avg": float(data.mean()) if data.size else 0.0, "std": std, "n": int(data.size)}


@dataclass
class Table1Result:
    """Case study 1: per weight, the waits of both modalities and the pillars they leave."""

    runs: int
    seed: int
    waits: dict[float, dict[Modality, list[int]]]
    """Per weight and modality, one wait per request; the two modalities' lists are paired."""
    pillars: dict[float, dict[Modality, list[float]]]
    """Per run: mean number of pillars standing after a store."""

    def reductions(self, w: float) -> np.ndarray:
        """Per request at weight ``w``: how many fewer boxes h+l stored before it than h-only."""
        by_mod = self.waits[w]
        return np.subtract(by_mod[Modality.H_ONLY], by_mod[Modality.H_PLUS_L], dtype=float)

    def to_json(self) -> dict[str, Any]:
        """The ``depal experiment table1 --json`` contract, plus a ``stability`` section."""
        rows = [
            {"w": w, **{m.value: _stats(by_mod[m]) for m in Modality}}
            for w, by_mod in self.waits.items()
        ]
        stability = [
            {
                "w": w,
                **{
                    m.value: {
                        "pillars_per_state": float(np.mean(by_mod[m])),
                        "runs_with_pillars": int(np.count_nonzero(np.asarray(by_mod[m]) > 0)),
                    }
                    for m in Modality
                },
            }
            for w, by_mod in self.pillars.items()
        ]
        return {"rows": rows, "runs": self.runs, "seed": self.seed, "stability": stability}


def run_table1(
    runs: int = 50,
    weights: Sequence[float] = (0.1, 0.3, 0.5, 0.7, 0.9),
    seed: int = 0,
    pallet_spec: PalletSpec | None = None,
    request_spec: RequestSpec | None = None,
    engine: EngineFactory = DirectEngine,
) -> Table1Result:
    """``runs`` random pallets and request sequences per weight, each run in both modalities.

    Run r at weight index k draws its pallet from seed ``[seed, k, r, 0]`` and its
    requests from ``[seed, k, r, 1]``: any single run can be replayed on its own.
    """
    result = Table1Result(runs=runs, seed=seed, waits={}, pillars={})
    for k, w in enumerate(weights):
        waits: dict[Modality, list[int]] = {m: [] for m in Modality}
        pillars: dict[Modality, list[float]] = {m: [] for m in Modality}
        for r in range(runs):
            pallet = generate_pallet(np.random.default_rng([seed, k, r, 0]), pallet_spec)
            rng = np.random.default_rng([seed, k, r, 1])
            episode = run_episode(pallet, w, rng, request_spec, engine)
            for m in Modality:
                waits[m] += [episode.waits[m][box] for _, box, _ in episode.requests]
                pillars[m].append(float(np.mean(episode.pillars[m])))
        result.waits[w], result.pillars[w] = waits, pillars
    return result


# --- case study 2 -----------------------------------------------------------------------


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
