"""An example test of a task file, as you would write one for your own tasks.

Run it with ``pytest examples/``: htnexec's pytest plugin gives the ``task_run``
fixture (an executive over the task files with scripted primitives, on a simulated
clock) and checks every ``.schema`` file it finds.
"""

from pathlib import Path

TASKS = Path(__file__).resolve().parents[1] / "tasks"


def test_a_case_whose_label_cannot_be_read_is_shown_to_the_reader(task_run):
    run = task_run(TASKS, {
        "kr60_grasp": {"ticks": 3, "set": {"{Box}.taken": True}},  # 3 ticks, then held
        "read_barcode": {"fail_on": [1]},                          # the first read fails
        "ask_target": {"set": {"{Box}.target": "trolley2/1"}},     # where it goes
    })
    run.assert_accomplished("store(b7)", within=200)
    run.assert_dispatched(["kr60_grasp", "read_barcode", "read_barcode", "ask_target",
                           "kr60_release"])
    assert run.world.get("b7", "target") == "trolley2/1"
