"""One episode of the paper's case studies: a pallet depalletized to the end in each modality.

An episode depalletizes one pallet to the end in each modality: the baseline s = h
(requests ignored) and s = w l + (1 − w) h. A :class:`StoringEngine` runs one
modality: it is asked to take a request into account and to store the next box
(Algorithm 1, then the store task, then the box is gone). :class:`DirectEngine` does
this by calling :func:`depal.selection.select`; an executive-driven engine provides the
same three methods. Both modalities advance in lock-step so that a request arriving at
step k names a case that is still on both pallets and reaches both at the same step.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from enum import StrEnum
from typing import Protocol

import numpy as np

from depal.selection.algorithm1 import select
from depal.selection.cases import Box
from depal.selection.grasping import GraspCheck, geometric_grasp
from depal.selection.pallet import Pallet
from depal.selection.stability import PillarCounter

__all__ = [
    "DirectEngine",
    "EpisodeResult",
    "Modality",
    "RequestSpec",
    "StoringEngine",
    "run_episode",
]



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
        self, pallet: Pallet, w: float, modality: Modality, grasp: GraspCheck = geometric_grasp,
        strategy: str = "h_plus_l",
    ) -> None:
        self._boxes: dict[str, Box] = {b.id: b for b in pallet.boxes}
        self._strategy = strategy if modality is Modality.H_PLUS_L else "h_only"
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
        chosen = select(list(self._boxes.values()), requests, self._w, self._grasp,
                        strategy=self._strategy).selected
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

    def arrivals(self, rng: np.random.Generator, n: int) -> list[int]:
        """The steps at which requests arrive in a run of ``n`` stores, in order."""
        horizon = max(1, round(self.window * n))
        count = rng.integers(self.count[0], self.count[1] + 1)
        return sorted(int(k) for k in rng.integers(0, horizon, size=count))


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
    arrivals = spec.arrivals(rng, n)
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
