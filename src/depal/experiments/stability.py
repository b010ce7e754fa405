"""``depal experiment stability``: requests served against a load left standing, in physics.

Case study 1's pallets and requests (:mod:`depal.experiments.table1`), each pallet taken
apart to the end by every *arm* — h only, h + l at each weight, the ``stable`` strategy —
in lock-step, so that a request arriving at step k names a case still on every arm's
pallet and reaches all of them at once. Each removal is replayed in physics
(:class:`~depal.experiments.load_physics.LoadPhysics`): collapses, fragile cases under
the jolt test, cases left underhung; and the pillars of the paper's Fig. 9. Runs fan out
over a process pool; run r draws its pallet from ``[seed, r, 0]`` and its requests from
``[seed, r, 1]``, so any run can be replayed alone and the figures do not depend on the
fan-out.
"""

from __future__ import annotations

from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from depal.experiments.episode import RequestSpec
from depal.selection.algorithm1 import select
from depal.selection.generator import PalletSpec, generate_pallet
from depal.selection.pallet import Pallet
from depal.selection.stability import PillarCounter
from depal.selection.strategies import Strategy

__all__ = ["WEIGHTS", "Arm", "StabilityResult", "default_arms", "run_stability"]

WEIGHTS = (0.1, 0.3, 0.5, 0.7, 0.9)


@dataclass(frozen=True, slots=True)
class Arm:
    """One way of choosing: a strategy and a weight."""

    strategy: Strategy
    w: float

    @property
    def name(self) -> str:
        if self.strategy is Strategy.H_ONLY:
            return "h only"
        if self.strategy is Strategy.STABLE:
            return "stable"
        return f"h+l w={self.w:g}"


def default_arms(weights: Sequence[float] = WEIGHTS) -> list[Arm]:
    return ([Arm(Strategy.H_ONLY, 0.0)] + [Arm(Strategy.H_PLUS_L, w) for w in weights]
            + [Arm(Strategy.STABLE, max(weights, default=0.9))])


@dataclass
class ArmRun:
    """What one arm did on one pallet."""

    waits: list[int] = field(default_factory=list)
    """Per request: cases stored after it arrived and before the requested one."""
    collapses: int = 0
    fragile: list[int] = field(default_factory=list)
    """Per state (after each removal): cases the jolt test moves."""
    underhung: list[int] = field(default_factory=list)
    pillars: list[int] = field(default_factory=list)
    collapsed: list[tuple[int, str]] = field(default_factory=list)
    """(step, case) of each collapse."""


def _one_run(job: tuple[int, int, Sequence[Arm], PalletSpec | None, RequestSpec | None,
                        bool, float | None]) -> list[ArmRun]:
    """Run ``r`` of ``seed``: one pallet, every arm, lock-step."""
    seed, r, arms, pallet_spec, request_spec, physics, jolt = job
    if physics:
        from depal.experiments.load_physics import LoadPhysics
    pallet: Pallet = generate_pallet(np.random.default_rng([seed, r, 0]), pallet_spec)
    rng = np.random.default_rng([seed, r, 1])
    spec = request_spec or RequestSpec()
    n = len(pallet.boxes)
    arrivals = spec.arrivals(rng, n)
    counter = PillarCounter(pallet.boxes)
    left = [{b.id: b for b in pallet.boxes} for _ in arms]
    pending: list[dict[str, float]] = [{} for _ in arms]
    asked: list[dict[str, int]] = [{} for _ in arms]
    out = [ArmRun() for _ in arms]
    worlds = [LoadPhysics(pallet.boxes) for _ in arms] if physics else []
    requested: set[str] = set()
    try:
        for step in range(n):
            while arrivals and arrivals[0] == step:
                arrivals.pop(0)
                on_all = set.intersection(*(set(k) for k in left)) - requested
                if not on_all:
                    continue
                box = sorted(on_all)[int(rng.integers(len(on_all)))]
                priority = float(rng.uniform(*spec.priority))
                requested.add(box)
                for k in range(len(arms)):
                    pending[k][box] = priority
                    asked[k][box] = step
            for k, arm in enumerate(arms):
                chosen = select(list(left[k].values()), pending[k], arm.w,
                                strategy=arm.strategy).selected
                if chosen is None:
                    raise RuntimeError(f"{arm.name}: no graspable case, {len(left[k])} left")
                del left[k][chosen]
                pending[k].pop(chosen, None)
                if chosen in asked[k]:
                    out[k].waits.append(step - asked[k].pop(chosen))
                out[k].pillars.append(counter.count(left[k]))
                if physics and left[k]:
                    report = worlds[k].remove(chosen, jolt=jolt)
                    out[k].collapses += len(report.collapsed)
                    out[k].collapsed += [(step, b) for b in report.collapsed]
                    out[k].fragile.append(len(report.fragile))
                    out[k].underhung.append(len(report.underhung))
    finally:
        for world in worlds:
            world.close()
    return out


def _stats(values: Sequence[float]) -> dict[str, float | int]:
    data = np.asarray(values, dtype=float)
    return {"avg": float(data.mean()) if data.size else 0.0,
            "std": float(data.std(ddof=1)) if data.size > 1 else 0.0, "n": int(data.size)}


@dataclass
class StabilityResult:
    runs: int
    seed: int
    arms: list[Arm]
    results: list[list[ArmRun]]
    """Per run, per arm."""
    physics: bool = True
    jolt: float | None = None

    def per_arm(self, k: int) -> list[ArmRun]:
        return [run[k] for run in self.results]

    def to_json(self) -> dict[str, Any]:
        rows = []
        for k, arm in enumerate(self.arms):
            runs = self.per_arm(k)
            rows.append({
                "arm": arm.name, "strategy": arm.strategy.value, "w": arm.w,
                "actions_to_request": _stats([x for r in runs for x in r.waits]),
                "collapses": {"total": sum(r.collapses for r in runs),
                              "runs_with_any": sum(1 for r in runs if r.collapses),
                              "per_run": _stats([r.collapses for r in runs])},
                "fragile_per_state": _stats([float(np.mean(r.fragile)) for r in runs
                                             if r.fragile]),
                "runs_with_fragile": sum(1 for r in runs if any(r.fragile)),
                "underhung_per_state": _stats([float(np.mean(r.underhung)) for r in runs
                                               if r.underhung]),
                "pillars_per_state": _stats([float(np.mean(r.pillars)) for r in runs]),
            })
        return {"runs": self.runs, "seed": self.seed, "physics": self.physics,
                "jolt_g": self.jolt, "arms": rows}


def run_stability(
    runs: int = 20,
    seed: int = 0,
    arms: Sequence[Arm] | None = None,
    *,
    jobs: int = 1,
    physics: bool = True,
    jolt: float | None = None,
    pallet_spec: PalletSpec | None = None,
    request_spec: RequestSpec | None = None,
) -> StabilityResult:
    """``runs`` pallets, every arm on each; ``jobs`` processes. ``jolt``: the jolt test's
    acceleration (g) after every removal, None for none (settling and support only)."""
    chosen = list(arms) if arms is not None else default_arms()
    work = [(seed, r, chosen, pallet_spec, request_spec, physics, jolt) for r in range(runs)]
    if jobs > 1 and runs > 1:
        with ProcessPoolExecutor(max_workers=jobs) as pool:
            results = list(pool.map(_one_run, work))
    else:
        results = [_one_run(job) for job in work]
    return StabilityResult(runs=runs, seed=seed, arms=chosen, results=results,
                           physics=physics, jolt=jolt)
