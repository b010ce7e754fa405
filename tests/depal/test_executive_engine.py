"""The executive-driven engine stores exactly what the direct one stores."""

from __future__ import annotations

import numpy as np
import pytest

from depal.experiments.episode import DirectEngine, Modality, RequestSpec, run_episode
from depal.selection.generator import generate_pallet

try:
    from depal.experiments.executive_engine import ExecutiveEngine
except ImportError as exc:  # htnexec's executive is not importable in this checkout
    pytest.skip(f"htnexec executive unavailable: {exc}", allow_module_level=True)


@pytest.mark.parametrize("seed", [1, 2])
def test_same_storing_sequences_and_waits_as_the_direct_engine(seed: int) -> None:
    pallet = generate_pallet(seed)
    spec = RequestSpec(count=(5, 5))
    direct = run_episode(pallet, 0.7, np.random.default_rng(seed), spec, DirectEngine)
    executed = run_episode(pallet, 0.7, np.random.default_rng(seed), spec, ExecutiveEngine)
    assert executed.requests == direct.requests
    for m in Modality:
        assert executed.sequences[m] == direct.sequences[m]
        assert executed.waits[m] == direct.waits[m]


def test_a_stored_box_went_through_the_store_task() -> None:
    pallet = generate_pallet(3)
    engine = ExecutiveEngine(pallet, 0.5, Modality.H_PLUS_L)
    stored = engine.store_next()
    world = engine.executive.world
    assert stored is not None and stored not in engine.remaining()
    assert (
        world.get(stored, "taken") and world.get(stored, "target") and world.get(stored, "stored")
    )
