"""The stability measure in physics: collapses, the jolt test, cases left underhung."""

from __future__ import annotations

import pytest

from depal.experiments.load_physics import LoadPhysics

from .conftest import box


def test_taking_a_support_away_is_a_collapse() -> None:
    # G would never allow it: here the measure is tested, not the selection
    base = box("base", (1.0, 0.0, 0.0), (1.4, 0.4, 0.3))
    top = box("top", (1.0, 0.0, 0.3), (1.4, 0.4, 0.6))
    side = box("side", (1.0, 0.6, 0.0), (1.3, 0.9, 0.3))
    with LoadPhysics([base, top, side]) as load:
        assert load.remove("side").collapsed == ()
        assert load.remove("base").collapsed == ("top",)


def test_the_jolt_tips_a_slender_column_but_not_a_compact_block() -> None:
    column = [box(f"c{k}", (1.0, 0.0, 0.25 * k), (1.2, 0.2, 0.25 * (k + 1))) for k in range(4)]
    block = [box(f"k{k}", (1.0, -1.0, 0.25 * k), (1.6, -0.4, 0.25 * (k + 1))) for k in range(2)]
    with LoadPhysics(column + block) as load:
        fragile = load.jolt()
        assert set(fragile) >= {"c3"} and not set(fragile) & {"k0", "k1"}
        assert load.jolt() == fragile  # the world is restored after each test


def test_a_case_on_less_than_half_its_footprint_is_underhung() -> None:
    base = box("base", (1.0, 0.0, 0.0), (1.4, 0.4, 0.3))
    wide = box("wide", (1.0, 0.0, 0.0), (1.4, 0.4, 0.3))
    ledge = box("ledge", (1.0, 0.25, 0.3), (1.2, 0.55, 0.4))  # a third of it on the base
    with LoadPhysics([base]) as load:
        assert load.underhung() == []
    with LoadPhysics([wide, ledge]) as load:
        assert "ledge" in load.underhung() or load.poses()["ledge"][0][2] < 0.2


@pytest.mark.slow
def test_the_stability_experiment_in_physics_runs_every_arm() -> None:
    from depal.experiments.stability import default_arms, run_stability

    result = run_stability(runs=1, seed=0, arms=default_arms((0.9,)), jobs=1, jolt=None)
    data = result.to_json()
    assert [row["arm"] for row in data["arms"]] == ["h only", "h+l w=0.9", "stable"]
    for row in data["arms"]:
        assert row["collapses"]["total"] >= 0 and row["underhung_per_state"]["n"] == 1
