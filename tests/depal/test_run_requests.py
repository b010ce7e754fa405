"""The run's request thread: a request made in another connection is in the run's world
while the tick under way has not ended, and a run whose requests come from inside it is
the same run with the thread or without."""

from __future__ import annotations

import time

import pytest

pytest.importorskip("pybullet")

from depal.logistics.database import LogisticsDB
from depal.run import DepalletizingRun, RunConfig, ScheduledRequest, builtin_pallet
from depal.run_requests import RequestWatch


def quiet(_text: str) -> None:
    pass


@pytest.mark.parametrize("watch_s", [0.02, None])
def test_a_request_reaches_the_world_in_the_middle_of_a_tick(tmp_path, watch_s) -> None:
    path = tmp_path / "run.sqlite"
    seen: dict[str, float | None] = {}

    def on_stored(record, job: DepalletizingRun) -> None:
        # the run's thread is inside a tick (the store primitive's step): no sensor runs
        # until this returns. Another connection makes a request, as `depal request` does.
        if seen:
            return
        pending = [b.id for b in job.pallet.boxes if b.id not in job.backend.stored]
        box = pending[-1]
        with LogisticsDB(path, mode="write") as other:
            other.request(box, 0.7)
        made = time.monotonic()
        world = job.executive.world
        while time.monotonic() - made < 0.5 and world.get(box, "requested") != 0.7:
            time.sleep(0.005)
        seen[box] = (time.monotonic() - made) if world.get(box, "requested") == 0.7 else None

    config = RunConfig(pallet=builtin_pallet(1, 3), seed=1, db=path, max_stores=2,
                       request_watch_s=watch_s)
    with DepalletizingRun(config, on_stored=on_stored, warn=quiet) as job:
        summary = job.run()
        assert job.watch is None  # stopped with the run
    (box, after), = seen.items()
    if watch_s is None:
        assert after is None  # it waits for the next tick's sensor
    else:
        assert after is not None and after < 0.5
        with LogisticsDB(path, mode="read") as db:
            (row,) = [r for r in db.request_log() if r["box"] == box]
        # the sensor stamped it when it reconciled; the request steered what came next
        assert row["priority"] == 0.7
    assert summary.stored == 2


def test_requests_from_inside_the_run_give_the_same_events_with_the_thread(tmp_path) -> None:
    logs = []
    for k, watch_s in enumerate((0.001, None)):
        events: list = []
        pallet = builtin_pallet(2, 4)
        config = RunConfig(pallet=pallet, seed=2, db=tmp_path / f"r{k}.sqlite",
                           request_watch_s=watch_s,
                           requests=[ScheduledRequest(box=pallet.boxes[-1].id, priority=0.9,
                                                      time=3.0)])
        with DepalletizingRun(config, on_event=events.append, warn=quiet) as job:
            summary = job.run()
        assert summary.ok
        logs.append([e.to_dict() for e in events])
    assert len(logs[0]) > 100 and logs[0] == logs[1]


def test_a_failing_step_is_tried_again_and_stop_ends_the_thread() -> None:
    calls: list[int] = []

    def flaky() -> None:
        calls.append(1)
        if len(calls) < 3:
            raise RuntimeError("busy for a moment")

    watch = RequestWatch([flaky], period=0.005).start()
    deadline = time.monotonic() + 2.0
    while len(calls) < 5 and time.monotonic() < deadline:
        time.sleep(0.005)
    watch.stop()
    assert len(calls) >= 5 and watch.errors == 2
    n = len(calls)
    time.sleep(0.05)
    assert len(calls) == n  # stopped
    with pytest.raises(ValueError, match="period must be positive"):
        RequestWatch([flaky], period=0)
