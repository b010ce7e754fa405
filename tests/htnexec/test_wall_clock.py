"""The executive on the wall clock: it sleeps when nothing can change, wakes when
something does, ends on a timeout, and says what holds a stalled task.

Assertions count ticks and check order, not durations: a slow machine must not fail
them. The figures (CPU, wake latency) are in benchmarks/bench_wall_clock.py.
"""

from __future__ import annotations

import asyncio
import itertools
import math
import subprocess
import sys
import threading
import time

import pytest

from htnexec import (
    BackendError,
    EventKind,
    EventRecorder,
    Executive,
    NodeState,
    Repository,
    SimClock,
    WallClock,
    primitive,
)
from htnexec.backends import PrimitiveSpec, load_backend
from htnexec.cli import main

WAIT_TASK = """
schema(go(X), <(move(X), X.ready)>, X.moved).
schema(move(X), <>, X.moved).
"""


def _mover(seconds: float):
    def move(ctx):
        yield seconds
        ctx.world.set(ctx.args[0], "moved", True)

    return move


def test_node_state_compares_equal_to_its_name():
    assert NodeState.ACCOMPLISHED == "accomplished"
    assert f"{NodeState.WAITING}" == "waiting"
    assert EventKind.STATE == "state"


def test_a_timed_wait_on_the_wall_clock_is_slept_not_spun():
    repo = Repository.from_text(WAIT_TASK)
    ex = Executive(repo, backends=[{"move": _mover(0.3)}], clock=WallClock())
    ex.world.set("a", "ready", True)
    tree = ex.allocate("go(a)")
    result = ex.run()
    assert result.ok and tree.root.state == "accomplished"
    assert result.ticks < 10  # a spinning loop takes hundreds of thousands
    assert result.time >= 0.3


def test_a_bare_yield_on_the_wall_clock_ticks_at_the_rate():
    def poll(ctx):
        for _ in range(10):
            yield
        ctx.world.set("a", "moved", True)

    ex = Executive(Repository.from_text(WAIT_TASK), backends=[{"move": poll}],
                   clock=WallClock(), rate=50.0)
    ex.world.set("a", "ready", True)
    ex.allocate("go(a)")
    t0 = time.monotonic()
    result = ex.run()
    assert result.ok
    assert result.ticks <= 15
    assert time.monotonic() - t0 >= 9 / 50  # ten steps, a fiftieth of a second apart


def test_a_write_from_another_thread_wakes_the_sleeping_executive():
    repo = Repository.from_text(WAIT_TASK)
    started: list[float] = []

    def move(ctx):
        started.append(time.monotonic())
        ctx.world.set(ctx.args[0], "moved", True)

    ex = Executive(repo, backends=[{"move": move}], clock=WallClock())
    ex.allocate("go(a)")
    wrote: list[float] = []

    def sensor_thread():
        time.sleep(0.2)
        wrote.append(time.monotonic())
        ex.world.set("a", "ready", True)

    th = threading.Thread(target=sensor_thread)
    th.start()
    result = ex.run(timeout=10.0, wait_for_world=True)
    th.join()
    assert result.ok and not result.timed_out
    assert result.ticks < 10
    assert started and started[0] >= wrote[0]


def test_without_writers_a_wall_clock_stall_ends_at_once_and_names_what_holds_it():
    ex = Executive(Repository.from_text(WAIT_TASK), backends=[{"move": _mover(0)}],
                   clock=WallClock())
    ex.allocate("go(a)")
    ex.world.set("a", "colour", "red")
    result = ex.run(timeout=30.0)
    assert result.stalled and result.reason == "stalled" and result.time < 5.0
    (b,) = result.blocked
    assert b.node == "go(a)" and b.postcondition == "a.moved"
    (p,) = b.pending
    assert p.node == "go(a)/move(a)" and p.precondition == "a.ready"
    assert p.reads == {"a.ready": "missing"}
    assert "precondition a.ready is false (a.ready = missing)" in b.lines()[1]


def test_an_async_primitive_is_awaited_while_the_executive_sleeps():
    async def move(ctx):
        await asyncio.sleep(0.2)
        ctx.world.set(ctx.args[0], "moved", True)

    ex = Executive(Repository.from_text(WAIT_TASK), backends=[{"move": move}],
                   clock=WallClock())
    ex.world.set("a", "ready", True)
    ex.allocate("go(a)")
    result = ex.run(timeout=10.0)
    ex.close()
    assert result.ok and result.ticks < 10


@pytest.mark.parametrize("clock", [SimClock, WallClock])
def test_a_run_ends_at_its_timeout(clock):
    ex = Executive(Repository.from_text(WAIT_TASK), backends=[{"move": _mover(60.0)}],
                   clock=clock())
    ex.world.set("a", "ready", True)
    ex.allocate("go(a)")
    result = ex.run(timeout=0.2)
    assert result.timed_out and result.reason == "timeout" and result.remaining == ["go(a)"]
    assert 0.2 <= result.time < 5.0
    if clock is SimClock:
        assert result.time == pytest.approx(0.2)


def test_a_primitive_with_a_wrong_signature_is_refused_when_the_backend_is_built():
    def grind(ctx, beans):
        ctx.world.set(beans, "ground", True)

    with pytest.raises(BackendError) as err:
        Executive(Repository.from_text(WAIT_TASK), backends=[{"move": grind}])
    msg = str(err.value)
    assert "grind(ctx, beans)" in msg and "def move(ctx)" in msg and "ctx.args" in msg


def test_a_wrong_call_found_only_when_made_fails_at_once_without_retries():
    class Opaque:  # its signature cannot be read up front
        @property
        def __signature__(self):
            raise ValueError("no signature")

        def __call__(self, ctx, beans):
            raise AssertionError("never reached")

    ex = Executive(Repository.from_text(WAIT_TASK), backends=[{"move": _mover(0)}],
                   clock=SimClock(), retries=3)
    ex.primitives["move"] = PrimitiveSpec("move", Opaque())
    rec = EventRecorder()
    ex.subscribe(rec)
    ex.world.set("a", "ready", True)
    ex.allocate("go(a)")
    result = ex.run(max_ticks=50)
    assert result.failed == ["go(a)"]
    assert len(rec.of(EventKind.STARTED)) == 1 and not rec.of(EventKind.RETRY)
    (failed,) = rec.of(EventKind.FAILED)
    assert "cannot be called with the context alone" in failed.reason


def test_a_failing_sensor_is_an_event_and_is_called_again_after_a_back_off():
    calls: list[float] = []

    class Flaky:
        @primitive
        def move(self, ctx):
            ctx.world.set(ctx.args[0], "moved", True)

        def sense(self, ex):
            calls.append(ex.clock.now())
            if len(calls) <= 3:
                raise RuntimeError("camera unplugged")
            ex.world.set("a", "ready", True)
            return None

    ex = Executive(Repository.from_text(WAIT_TASK), backends=[Flaky()], clock=SimClock())
    rec = EventRecorder()
    ex.subscribe(rec)
    ex.allocate("go(a)")
    result = ex.run(max_ticks=100)
    assert result.ok
    fails = rec.of(EventKind.SENSOR_FAILED)
    assert [e.data["failures"] for e in fails] == [1, 2, 3]
    assert fails[0].reason == "RuntimeError: camera unplugged"
    assert "Traceback" in fails[0].data["traceback"] and "camera unplugged" in fails[0].data[
        "traceback"]
    gaps = [b - a for a, b in itertools.pairwise(calls)]
    assert gaps[:3] == pytest.approx([0.05, 0.1, 0.2])  # the back-off doubles


def test_a_backend_class_that_needs_arguments_is_one_clear_error():
    with pytest.raises(BackendError) as err:
        load_backend("depal.primitives:KR60Backend")
    msg = str(err.value)
    assert "KR60Backend needs arguments" in msg and "robot" in msg and "\n" not in msg


def test_htnexec_run_reports_an_unbuildable_backend_without_a_traceback(tmp_path):
    (tmp_path / "t.schema").write_text(WAIT_TASK)
    proc = subprocess.run(
        [sys.executable, "-m", "htnexec.cli", "run", "t.schema", "--task", "go(a)",
         "--backend", "depal.primitives:KR60Backend"],
        cwd=tmp_path, capture_output=True, text=True,
    )
    assert proc.returncode == 1
    assert "Traceback" not in proc.stderr and "needs arguments" in proc.stderr


def test_htnexec_run_on_the_wall_clock_waits_for_slow_motions(tmp_path):
    (tmp_path / "t.schema").write_text(WAIT_TASK)
    (tmp_path / "slowarm.py").write_text(
        "def move(ctx):\n"
        "    yield 0.4\n"
        "    ctx.world.set(ctx.args[0], 'moved', True)\n"
        "primitives = {'move': move}\n"
    )
    (tmp_path / "w.json").write_text('{"a": {"ready": true}, "b": {"ready": true}}')
    proc = subprocess.run(
        [sys.executable, "-m", "htnexec.cli", "run", "t.schema", "--task", "go(a)",
         "--task", "go(b)", "--backend", "slowarm:primitives", "--world", "w.json"],
        cwd=tmp_path, capture_output=True, text=True,
    )
    assert proc.returncode == 0, proc.stderr
    assert "go(a): accomplished" in proc.stdout and "go(b): accomplished" in proc.stdout


def test_htnexec_run_names_the_false_precondition_of_a_stall(tmp_path, capsys):
    (tmp_path / "t.schema").write_text(WAIT_TASK)
    code = main(["run", str(tmp_path / "t.schema"), "--task", "go(a)", "--backend", "loopback",
                 "--clock", "sim"])
    err = capsys.readouterr().err
    assert code == 1
    assert "stalled" in err and "move(a): precondition a.ready is false (a.ready = missing)" in err


def test_htnexec_run_timeout_and_version(tmp_path, capsys):
    (tmp_path / "t.schema").write_text(WAIT_TASK)
    (tmp_path / "w.json").write_text('{"a": {"ready": true}}')
    (tmp_path / "stuck.py").write_text(
        "def move(ctx):\n    yield 3600\nprimitives = {'move': move}\n")
    proc = subprocess.run(
        [sys.executable, "-m", "htnexec.cli", "run", "t.schema", "--task", "go(a)",
         "--backend", "stuck:primitives", "--world", "w.json", "--timeout", "0.3"],
        cwd=tmp_path, capture_output=True, text=True,
    )
    assert proc.returncode == 1 and "--timeout of 0.3 s" in proc.stderr
    with pytest.raises(SystemExit) as ex:
        main(["--version"])
    assert ex.value.code == 0 and capsys.readouterr().out.startswith("htnexec ")


@pytest.mark.parametrize("clock", [SimClock, WallClock])
def test_a_sensor_that_wants_no_polling_returns_inf(clock):
    calls = []

    class Quiet:
        @primitive
        def move(self, ctx):
            yield 0.2
            ctx.world.set(ctx.args[0], "moved", True)

        def sense(self, ex):
            calls.append(ex.ticks)
            return math.inf

    ex = Executive(Repository.from_text(WAIT_TASK), backends=[Quiet()], clock=clock())
    ex.world.set("a", "ready", True)
    ex.allocate("go(a)")
    result = ex.run(timeout=10.0)
    assert result.ok and result.time < 5.0 and len(calls) < 10
