"""Case study 1 (the paper's Table I): how many stores a request waits, in each modality.

Random pallets of a fixed load volume, random requests arriving during the run; for each
weight w both modalities depalletize the same pallets with the same request sequences
(:func:`depal.experiments.episode.run_episode`), and the wait is the number of cases
stored after a request arrives and before the requested case is selected.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from depal.experiments.episode import (
    DirectEngine,
    EngineFactory,
    Modality,
    RequestSpec,
    run_episode,
)
from depal.selection.generator import PalletSpec, generate_pallet

__all__ = ["PAPER_TABLE1", "Table1Result", "run_table1"]

#: The paper's Table I: w → ((h-only avg, std), (h+l avg, std)).
PAPER_TABLE1: dict[float, tuple[tuple[float, float], tuple[float, float]]] = {
    0.1: ((12.74, 9.91), (11.14, 9.89)),
    0.3: ((13.10, 10.02), (9.18, 8.92)),
    0.5: ((12.81, 9.19), (7.81, 7.34)),
    0.7: ((13.03, 9.73), (7.69, 7.45)),
    0.9: ((12.84, 9.47), (7.34, 7.13)),
}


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
