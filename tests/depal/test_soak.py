"""Soak: many seeded pallets with cases dropping in transit; no run ends in a traceback and
every case is accounted for — stored exactly once, or reported with a reason."""

from __future__ import annotations

import pytest

pytest.importorskip("pybullet")
pytest.importorskip("pinocchio")
pytest.importorskip("ompl")

from depal.run import DepalletizingRun, RunConfig

SEEDS = range(50)


@pytest.mark.slow
@pytest.mark.parametrize("seed", SEEDS)
def test_every_case_is_stored_once_or_reported_with_drops(seed: int) -> None:
    config = RunConfig(seed=seed, boxes=3, fault_drop=0.3)
    with DepalletizingRun(config, warn=lambda _t: None) as job:
        summary = job.run()
        stored_rows = job.db.show()["stored"]
        notices = job.db.notices()
    ids = {b.id for b in job.pallet.boxes}
    stored = [r.id for r in summary.per_box]
    failed = dict(summary.failed)
    assert len(stored) == len(set(stored)), "a case stored twice"
    assert [row["id"] for row in stored_rows] == stored
    assert set(stored) | set(failed) == ids and not set(stored) & set(failed)
    assert all(reason for reason in failed.values())
    # a case that fell where the arm cannot take it is reported for an operator
    for box, reason in failed.items():
        if "dropped in transit" in reason:
            assert any(n["kind"] == "operator" and n["box"] == box for n in notices)
