"""The paper's store task, tested as a task author tests it: scripted primitives, no robot.

Uses the ``task_run`` fixture of htnexec's pytest plugin over ``tasks/store.schema``.
"""

from __future__ import annotations

from pathlib import Path

import pytest

STORE = Path(__file__).resolve().parents[2] / "tasks" / "store.schema"
ARM = {"resources": ["arm"]}


def test_an_unknown_case_is_read_then_queried_then_stored(task_run):
    run = task_run(STORE, {"kr60_grasp": {"ticks": 3, **ARM}})
    run.assert_accomplished("store(b1)", within=100)
    run.assert_dispatched(["kr60_approach", "kr60_grasp", "kr60_to_reader", "read_barcode",
                           "ask_target", "kr60_transfer", "kr60_release"], exact=True)
    run.assert_state("store(b1)/take(b1)", "accomplished")


def test_a_case_known_from_vision_skips_the_reader(task_run):
    run = task_run(STORE, world={"b1": {"known": True}})
    run.assert_accomplished("store(b1)", within=100)
    assert "read_barcode(b1)" not in run.dispatched
    run.assert_state("check(b1)", "accomplished")  # its postcondition held from the start


def test_the_store_tree_mid_run(task_run):
    # Paper, Fig. 3: b1 taken, not yet known: check is enabled, query and leave are not.
    run = task_run(STORE, {"kr60_to_reader": {"ticks": 50}})
    run.allocate("store(b1)")
    run.tick(6)
    run.assert_state("store(b1)/take(b1)", "accomplished")
    run.assert_state("store(b1)/check(b1)", "enabled")
    run.assert_state("store(b1)/check(b1)/kr60_to_reader(b1)", "running")
    run.assert_state("store(b1)/query(b1)", "disabled")
    run.assert_state("store(b1)/leave(b1)", "disabled")


def test_a_failed_read_is_retried(task_run):
    run = task_run(STORE, {"read_barcode": {"fail_on": [1]}})
    run.assert_accomplished("store(b1)", within=100)
    assert [c.attempt for c in run.calls if c.name == "read_barcode"] == [1, 2]


def test_a_grasp_that_keeps_failing_fails_the_task_and_says_where(task_run):
    run = task_run(STORE, {"kr60_grasp": {"raise_on": {1: "vacuum lost", 2: "vacuum lost",
                                                       3: "vacuum lost"}}})
    run.assert_fails("store(b1)", within=100)
    with pytest.raises(AssertionError) as err:
        run.assert_accomplished("store(b1)", within=10)
    text = str(err.value)
    assert "not accomplished" in text
    assert "kr60_grasp(b1)  failed" in text and "◀" in text.split("kr60_grasp(b1)")[1][:80]


def test_a_transfer_is_preempted_when_the_case_is_dropped(task_run):
    def transfer(ctx):
        for _ in range(20):
            yield
        ctx.world.set(ctx.args[0], "at_target", True)

    run = task_run(STORE, {"kr60_transfer": transfer}, world={"b1": {"known": True}})
    run.allocate("store(b1)")
    for _ in range(100):
        run.tick()
        if run.state("kr60_transfer(b1)") == "running":
            break
    run.world.set("b1", "taken", False)  # the case fell: leave(b1) is no longer enabled
    run.tick(2)
    run.assert_preempted("store(b1)/leave(b1)/kr60_transfer(b1)")
