"""Faults in what backends hand the executive fail one node's attempt, never the run."""

from __future__ import annotations

import asyncio
import logging

import numpy as np
import pytest

from htnexec import EventKind, EventRecorder, Executive, Repository, SimClock, World, primitive
from htnexec import executive as executive_module

TASKS = """
schema(make(X), <(put(X), true)>, X.done).
schema(put(X), <>, X.done).
schema(easy(X), <(tick(X), true)>, X.ticked).
schema(tick(X), <>, X.ticked).
"""


def _run(prims, tasks=("make(a)", "easy(b)"), retries=1, **run):
    ex = Executive(Repository.from_text(TASKS), backends=[prims], clock=SimClock(),
                   retries=retries)
    rec = EventRecorder()
    ex.subscribe(rec)
    for t in tasks:
        ex.allocate(t)
    result = ex.run(max_ticks=200, **run)
    return ex, rec, result


def _tick(ctx):
    ctx.world.set(ctx.args[0], "ticked", True)


class Untestable:
    def __bool__(self):
        raise RuntimeError("no truth here")


class Incomparable:
    def __eq__(self, other):
        raise RuntimeError("no equality here")

    __hash__ = object.__hash__


@pytest.mark.parametrize("value", [np.array([1, 2]), Untestable()], ids=["array", "bool-raises"])
def test_a_world_value_whose_truth_raises_fails_that_node_and_the_run_goes_on(value):
    def put(ctx):
        ctx.world.set(ctx.args[0], "done", value)

    ex, rec, result = _run({"put": put, "tick": _tick})
    assert result.accomplished == ["easy(b)"] and result.failed == ["make(a)"]
    bad = rec.of(EventKind.CONDITION_FAILED)
    assert bad and bad[0].path in ("make(a)/put(a)", "make(a)")
    assert "cannot evaluate a.done" in bad[0].reason and "counts as false" in bad[0].reason


def test_a_value_whose_equality_raises_is_written_as_a_change():
    w = World()
    w.set("a", "v", Incomparable())
    assert w.set("a", "v", Incomparable()) is True
    w.set("a", "arr", np.array([1, 2]))
    assert w.set("a", "arr", np.array([1, 2])) is True


def test_an_exception_whose_message_raises_is_still_reported():
    class Weird(Exception):
        def __str__(self):
            raise RuntimeError("nope")

    def put(ctx):
        raise Weird()

    ex, rec, result = _run({"put": put, "tick": _tick})
    assert result.failed == ["make(a)"] and result.accomplished == ["easy(b)"]
    reasons = [e.reason for e in rec.of(EventKind.FINISHED) if e.path.endswith("put(a)")]
    assert reasons[0] == "Weird (its message could not be shown)"


def test_a_return_value_whose_repr_raises_is_a_failed_attempt():
    class Odd:
        def __repr__(self):
            raise RuntimeError("nope")

    def put(ctx):
        return Odd()

    ex, rec, result = _run({"put": put, "tick": _tick})
    assert result.failed == ["make(a)"] and result.accomplished == ["easy(b)"]
    (first, *_) = [e.reason for e in rec.of(EventKind.FINISHED) if e.path.endswith("put(a)")]
    assert "primitive returned Odd <Odd object (its repr raised)>" in first


def test_a_generator_past_its_timeout_is_cancelled_and_retried():
    @primitive(timeout=5.0)
    def put(ctx):
        yield 1e9

    ex, rec, result = _run({"put": put, "tick": _tick}, retries=1)
    assert result.failed == ["make(a)"]
    assert result.time == pytest.approx(10.0)  # two attempts of 5 s each
    cancelled = rec.of(EventKind.CANCELLED)
    assert [e.reason for e in cancelled] == ["timed out after 5 s"] * 2
    (failed,) = rec.of(EventKind.FAILED)
    assert failed.reason == "put timed out after 5 s"


def test_a_coroutine_that_never_completes_under_a_simulated_clock_times_out_in_wall_time():
    @primitive(timeout=0.2)
    async def put(ctx):
        await asyncio.Event().wait()  # never set

    ex, rec, result = _run({"put": put, "tick": _tick}, retries=0)
    ex.close()
    assert result.failed == ["make(a)"] and result.accomplished == ["easy(b)"]
    assert [e.reason for e in rec.of(EventKind.CANCELLED)] == ["timed out after 0.2 s"]


def test_a_simulated_run_held_by_coroutines_alone_says_so(monkeypatch, caplog):
    monkeypatch.setattr(executive_module, "ASYNC_HOLD_WARNING", 0.1)

    async def put(ctx):
        await asyncio.Event().wait()

    import time

    t0 = time.monotonic()
    with caplog.at_level(logging.WARNING, logger="htnexec"):
        ex, rec, result = _run({"put": put, "tick": _tick}, tasks=("make(a)",),
                               until=lambda: time.monotonic() - t0 > 0.5)
    ex.close()
    assert result.remaining == ["make(a)"]
    assert any("waited" in r.message and "make(a)/put(a)" in r.message and "timeout" in r.message
               for r in caplog.records)


def test_a_primitive_timeout_must_be_positive():
    from htnexec import BackendError

    with pytest.raises(BackendError, match="timeout must be a number of seconds > 0"):
        primitive(timeout=0)(lambda ctx: None)
