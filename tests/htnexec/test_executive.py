"""The executive's behaviour (docs/executive.md) on the paper's store task and small tasks."""

from __future__ import annotations

import gc
import sys

import pytest

from htnexec import (
    BackendError,
    EventKind,
    EventRecorder,
    Executive,
    NodeState,
    Repository,
    SimClock,
    TaskError,
    World,
    primitive,
)

from .cell_double import make_cell

S = NodeState


@pytest.fixture(scope="module")
def repo(tasks_dir=None):
    from pathlib import Path

    return Repository.load(Path(__file__).resolve().parents[2] / "tasks" / "store.schema")


def executive(repo, backends, world=None, seed=0):
    ex = Executive(repo, backends=backends, world=world, clock=SimClock(step=0.1), seed=seed)
    rec = EventRecorder()
    ex.subscribe(rec)
    return ex, rec


def test_store_recognised_box_runs_take_query_leave(repo):
    prims, log = make_cell(recognised={"b1"})
    ex, rec = executive(repo, [prims])
    ex.world.set("b1", "known", True)  # vision read the barcode at detection
    tree = ex.allocate("store(b1)")
    result = ex.run(max_ticks=200)
    assert result.ok and result.accomplished == ["store(b1)"]
    # query (a message) starts with the approach: it needs the network, not the arm
    assert rec.started() == [
        "kr60_approach(b1)", "ask_target(b1)", "kr60_grasp(b1)", "kr60_transfer(b1)",
        "kr60_release(b1)",
    ]
    # check(b1) is accomplished from the start (vision knew it): the reader never moves
    assert tree.find("check(b1)").state is S.ACCOMPLISHED
    assert "kr60_to_reader(b1)" not in log
    assert tree.root.state is S.ACCOMPLISHED


def test_store_unrecognised_box_goes_to_the_barcode_reader(repo):
    prims, log = make_cell(recognised=set())
    ex, rec = executive(repo, [prims])
    tree = ex.allocate("store(b1)")
    assert ex.run(max_ticks=200).ok
    assert rec.started() == [
        "kr60_approach(b1)", "kr60_grasp(b1)", "kr60_to_reader(b1)", "read_barcode(b1)",
        "ask_target(b1)", "kr60_transfer(b1)", "kr60_release(b1)",
    ]
    assert tree.find("check(b1)").state is S.ACCOMPLISHED


def test_no_second_take_after_leave(repo):
    """Releasing clears b1.taken; the root is accomplished in that same evaluation."""
    prims, log = make_cell(recognised={"b1"})
    ex, rec = executive(repo, [prims])
    ex.world.set("b1", "known", True)
    tree = ex.allocate("store(b1)")
    ex.run(max_ticks=200)
    assert rec.started().count("kr60_approach(b1)") == 1
    # take(b1)'s postcondition is false again (the case left the gripper), yet it is
    # disabled: its parent is accomplished, not enabled.
    assert ex.world.get("b1", "taken") is False
    assert tree.find("take(b1)").state is S.DISABLED
    kinds = [e.kind for e in rec.events]
    assert kinds.index(EventKind.ACCOMPLISHED) < kinds.index(EventKind.DEALLOCATED)
    assert not ex.trees


def test_preemption_when_a_precondition_flips_mid_motion(repo):
    prims, log = make_cell(recognised={"b1"}, steps=5)
    ex, rec = executive(repo, [prims])
    ex.world.update({"b1": {"known": True}})
    tree = ex.allocate("store(b1)")
    ex.run(until=lambda: tree.find("kr60_transfer(b1)").state is S.RUNNING, max_ticks=500)
    for _ in range(2):
        ex.tick()
    ex.world.unset("b1", "target")  # logistics withdraws the target while the case is carried
    ex.tick()
    cancelled = rec.of(EventKind.CANCELLED)
    assert [e.path for e in cancelled] == ["store(b1)/leave(b1)/kr60_transfer(b1)"]
    assert "precondition b1.taken and b1.target of leave(b1) is false" in cancelled[0].reason
    assert "cancelled kr60_transfer(b1)" in log  # the generator's finally ran
    assert "arm" not in ex.holders  # the arm was released
    assert tree.find("query(b1)").state in (S.ENABLED, S.ACCOMPLISHED)
    assert ex.run(max_ticks=500).ok  # asks again, then carries and releases
    assert rec.started().count("ask_target(b1)") == 2


def test_two_trees_arbitrate_the_arm_while_a_message_runs(repo):
    prims, log = make_cell(recognised={"b1", "b2"}, steps=3)
    ex, rec = executive(repo, [prims])
    ex.world.update({"b1": {"known": True}, "b2": {"known": True}})
    t1 = ex.allocate("store(b1)")
    t2 = ex.allocate("store(b2)")
    ex.tick()
    # older tree first: b1 gets the arm, b2's approach waits for it ...
    assert t1.find("kr60_approach(b1)").state is S.RUNNING
    waiting = t2.find("kr60_approach(b2)")
    assert waiting.state is S.WAITING and waiting.waiting_for == "arm"
    # ... while the network is shared too: b1 asks first, b2's question waits
    assert t1.find("ask_target(b1)").state is S.RUNNING
    assert t2.find("ask_target(b2)").state is S.WAITING
    assert ex.holders["arm"].startswith("store(b1)")
    assert ex.run(max_ticks=1000).ok
    # the arm never did two things at once
    active: set[str] = set()
    for e in rec.events:
        if e.kind is EventKind.STARTED and "arm" in e.data["resources"]:
            assert not active, f"{e.path} started while {active} held the arm"
            active.add(e.path)
        elif e.kind in (EventKind.FINISHED, EventKind.CANCELLED) and e.path in active:
            active.discard(e.path)
    # and a message overlapped a motion at least once
    started = {e.path: e.tick for e in rec.of(EventKind.STARTED)}
    assert started["store(b2)/query(b2)/ask_target(b2)"] < started[
        "store(b2)/take(b2)/kr60_approach(b2)"
    ]


TASKS = """
schema(fetch(X), <(grab(X), true)>, X.held).
schema(grab(X), <>, X.held).
schema(boom(X), <>, X.done).
schema(weird(X), <>, X.done).
"""


def test_retry_then_failure():
    repo = Repository.from_text(TASKS)
    calls = []

    @primitive(retries=2)
    def grab(ctx):
        calls.append(ctx.attempt)  # never manages to hold it

    ex, rec = executive(repo, [[grab]])
    tree = ex.allocate("fetch(x)")
    result = ex.run(max_ticks=100)
    assert calls == [1, 2, 3]
    assert [e.data["attempt"] for e in rec.of(EventKind.RETRY)] == [1, 2]
    (failed,) = rec.of(EventKind.FAILED)
    assert failed.path == "fetch(x)/grab(x)" and "x.held still false" in failed.reason
    assert result.failed == ["fetch(x)"] and not result.ok
    assert tree.status == "failed" and tree.find("grab(x)").state is S.FAILED
    assert rec.of(EventKind.TREE_FAILED)


def test_exception_in_a_primitive_fails_the_node_not_the_executive():
    repo = Repository.from_text(TASKS)

    def boom(ctx):
        raise RuntimeError("gripper vacuum lost")

    ex, rec = executive(repo, [{"boom": boom}])
    ex.allocate("boom(x)")
    result = ex.run(max_ticks=100)
    finished = rec.of(EventKind.FINISHED)
    assert finished[0].data["outcome"] == "error"
    assert finished[0].reason == "RuntimeError: gripper vacuum lost"
    assert rec.of(EventKind.FAILED)[0].reason == "RuntimeError: gripper vacuum lost"
    assert result.failed == ["boom(x)"]


def test_a_primitive_returning_nonsense_is_a_clear_failure():
    repo = Repository.from_text(TASKS)
    ex, rec = executive(repo, [{"weird": lambda ctx: {"done": True}}])
    ex.allocate("weird(x)")
    ex.run(max_ticks=50)
    reason = rec.of(EventKind.FINISHED)[0].reason
    assert "primitive returned dict" in reason and "return None, True or False" in reason

    def yields_text(ctx):
        yield "soon"

    ex, rec = executive(repo, [{"weird": yields_text}])
    ex.allocate("weird(x)")
    ex.run(max_ticks=50)
    assert "primitive yielded str 'soon'" in rec.of(EventKind.FINISHED)[0].reason


LOOP = """
% Algorithm 1 as a task: while the pallet is not empty, pick the next box and store it.
schema(depalletize(P), <(select_box(P), not P.storing)>, P.empty).
schema(select_box(P), <>, P.storing).
"""


def test_a_primitive_allocates_the_next_store_task(repo):
    from pathlib import Path

    store_text = Path(repo.schemata[("store", 1)].span.file).read_text()
    loop_repo = Repository.from_text(LOOP + store_text)
    prims, log = make_cell(recognised={"b1", "b2", "b3"})
    pallet = ["b1", "b2", "b3"]

    def select_box(ctx):
        box = pallet.pop(0)
        ctx.world.set(box, "known", True)
        ctx.world.set("pallet", "storing", True)
        ctx.world.set("pallet", "current", box)
        ctx.executive.allocate(f"store({box})")

    def stored(ex):  # a sensor: the cell tells when the current case is stored
        w = ex.world
        if w.get("pallet", "storing") and w.get(w.get("pallet", "current"), "stored"):
            w.set("pallet", "storing", False)
            w.set("pallet", "empty", not pallet)

    class Sensor:
        def sense(self, ex):
            stored(ex)

    ex, rec = executive(loop_repo, [prims, {"select_box": select_box}, Sensor()])
    ex.allocate("depalletize(pallet)")
    result = ex.run(max_ticks=2000)
    assert result.ok, result
    stores = [t.task for t in ex.finished_trees if t.task.startswith("store")]
    assert stores == ["store(b1)", "store(b2)", "store(b3)"]
    assert {t.task: t.status for t in ex.finished_trees}["depalletize(pallet)"] == "accomplished"
    assert rec.started().count("select_box(pallet)") == 3


RECURSIVE = """
% A loop as recursion: count(C, D) re-enables count(D, C), which loops back.
schema(count(A, B), <
    (bump(A), not A.odd),
    (count(B, A), A.odd)
>, A.n >= 10000).
schema(bump(A), <>, A.odd).
"""


def test_recursive_task_runs_ten_thousand_iterations_in_bounded_memory():
    repo = Repository.from_text(RECURSIVE)

    def bump(ctx):
        (a,) = ctx.args
        w = ctx.world
        w.set(a, "n", w.get(a, "n", 0) + 1)
        w.set(a, "odd", True)

    # The inner count(b, a) grows when a is odd; its bump(b) flips a back to even.
    def bump_b(ctx):
        bump(ctx)

    def reset(ex):
        if ex.world.get("a", "odd") and ex.world.get("b", "odd"):
            ex.world.set("a", "odd", False)
            ex.world.set("b", "odd", False)

    class Sensor:
        def sense(self, ex):
            reset(ex)

    ex = Executive(repo, backends=[{"bump": bump}, Sensor()], clock=SimClock())
    loops = [0]

    def count_loops(e):
        if e.kind is EventKind.LOOP:
            loops[0] += 1

    ex.subscribe(count_loops)
    tree = ex.allocate("count(a, b)")
    sizes = []
    for _ in range(20):
        ex.run(max_ticks=1000)
        gc.collect()
        # allocated memory blocks: a cheap, exact count of live Python allocations
        sizes.append((tree.size, sys.getallocatedblocks()))
    assert ex.world.get("a", "n") >= 5000 and ex.world.get("b", "n") >= 5000
    assert loops[0] >= 5000  # count(a, b) re-armed through its back-edge each round
    assert max(s for s, _ in sizes) <= 5  # never more than count/bump/count/bump/loop
    growth = sizes[-1][1] - sizes[2][1]
    assert growth < 500, f"{growth} more memory blocks after 17,000 more ticks"


def test_two_seeded_runs_give_identical_event_logs(repo):
    def run_once(seed):
        prims, _ = make_cell(recognised={"b2"}, steps=2)

        def shuffle(ctx):  # a primitive using the seeded generator
            ctx.world.set("cell", "order", ctx.random.sample(["b1", "b2", "b3"], 3))

        ex, rec = executive(repo, [prims, {"ask_target": prims[4]}], seed=seed)
        for b in ("b1", "b2", "b3"):
            ex.allocate(f"store({b})")
        ex.run(max_ticks=5000)
        return [e.to_json() for e in rec.events]

    a, b = run_once(7), run_once(7)
    assert a == b and len(a) > 100


def test_async_primitives_run_beside_generators():
    repo = Repository.from_text(TASKS)
    import asyncio

    async def grab(ctx):
        await asyncio.sleep(0)
        ctx.world.set(ctx.args[0], "held", True)

    ex, rec = executive(repo, [{"grab": grab}])
    ex.allocate("fetch(x)")
    assert ex.run(max_ticks=100).ok
    ex.close()


def test_non_preemptible_primitive_runs_to_its_end():
    repo = Repository.from_text("""
        schema(carry(X), <(move(X), X.go)>, X.there).
        schema(move(X), <>, X.there).
    """)
    steps = []

    @primitive(preemptible=False)
    def move(ctx):
        for i in range(4):
            steps.append(i)
            yield
        ctx.world.set("x", "there", True)

    ex, rec = executive(repo, [[move]])
    ex.world.set("x", "go", True)
    ex.allocate("carry(x)")
    ex.tick()
    ex.world.set("x", "go", False)  # would disable it; the transfer is not interrupted
    ex.run(max_ticks=50)
    assert steps == [0, 1, 2, 3] and not rec.of(EventKind.CANCELLED)
    assert ex.world.get("x", "there")


def test_sleeping_generators_jump_the_simulated_clock():
    repo = Repository.from_text(TASKS)

    def grab(ctx):
        yield 12.5  # seconds of simulated time
        ctx.world.set("x", "held", True)

    ex = Executive(repo, backends=[{"grab": grab}], clock=SimClock())
    ex.allocate("fetch(x)")
    r = ex.run(max_ticks=20)
    assert r.ok and r.ticks < 10 and r.time == pytest.approx(12.5)


def test_bad_allocations_are_clear_errors(repo):
    prims, _ = make_cell()
    ex = Executive(repo, backends=[prims])
    with pytest.raises(TaskError, match=r"no task named stor/1.*did you mean store"):
        ex.allocate("stor(b1)")
    with pytest.raises(TaskError, match="store takes 1 argument"):
        ex.allocate("store(b1, b2)")
    with pytest.raises(TaskError, match="variable"):
        ex.allocate("store(Box)")
    ex = Executive(repo, backends=[{"kr60_approach": prims[0]}])
    with pytest.raises(BackendError, match=r"no backend provides primitive 'kr60_grasp'.*searched"):
        ex.allocate("store(b1)")


def test_backend_forms():
    from htnexec.backends import load_backend

    with pytest.raises(BackendError, match="cannot import module 'nosuch'"):
        load_backend("nosuch:x")
    with pytest.raises(BackendError, match="has no attribute 'nope'"):
        load_backend("htnexec.loopback:nope")
    assert "grab" in load_backend("loopback").lookup("grab").name  # the entry-point plugin

    class Arm:
        @primitive(resources=("arm",))
        def grab(self, ctx):
            ctx.world.set(ctx.args[0], "held", True)

    repo = Repository.from_text(TASKS)
    ex = Executive(repo, backends=[Arm()], clock=SimClock())
    ex.allocate("fetch(x)")
    assert ex.run(max_ticks=10).ok


def test_world_round_trips_json_and_reports_bad_shapes(tmp_path):
    from htnexec import WorldError

    w = World({"b1": {"taken": True, "pose": {"x": 1.2}}})
    assert World.from_json(w.to_json()).data == w.data
    p = tmp_path / "w.json"
    p.write_text("[1, 2]")
    with pytest.raises(WorldError, match="a world is a JSON object"):
        World.load(p)
    p.write_text('{"b1": 3}')
    with pytest.raises(WorldError, match="entity 'b1': expected an object"):
        World.load(p)
    p.write_text("{nope")
    with pytest.raises(WorldError, match=r"w.json:1:2: not valid JSON"):
        World.load(p)


def test_a_sensor_with_a_wake_time_lets_the_simulated_clock_jump():
    repo = Repository.from_text("schema(serve(R), <(answer(R), R.asked)>, R.answered).\n"
                                "schema(answer(R), <>, R.answered).")

    class Requests:  # a request arrives at t = 30 s of simulated time
        def sense(self, ex):
            if ex.clock.now() >= 30.0:
                ex.world.set("r1", "asked", True)
                return None
            return 30.0

    def answer(ctx):
        ctx.world.set(ctx.args[0], "answered", True)

    ex = Executive(repo, backends=[Requests(), {"answer": answer}], clock=SimClock())
    ex.allocate("serve(r1)")
    result = ex.run(max_ticks=100)
    assert result.ok and result.ticks < 10
    assert result.time == pytest.approx(30.0)


def test_cancelling_closes_coroutines_and_calls_the_cancel_hook():
    import asyncio

    repo = Repository.from_text("""
        schema(job(X), <(talk(X), X.go), (move(X), X.go)>, X.done).
        schema(talk(X), <>, X.said).
        schema(move(X), <>, X.moved).
    """)
    seen = []

    async def talk(ctx):
        try:
            await asyncio.sleep(3600)
        except asyncio.CancelledError:
            seen.append("coroutine cancelled")
            raise

    def rest_arm(ctx):
        seen.append(f"arm at rest after {ctx.node.call}")

    @primitive(resources=("arm",), on_cancel=rest_arm)
    def move(ctx):
        while True:
            yield

    ex, rec = executive(repo, [{"talk": talk}, [move]])
    ex.world.set("x", "go", True)
    ex.allocate("job(x)")
    for _ in range(3):
        ex.tick()
    ex.world.set("x", "go", False)
    ex.tick()
    assert sorted(seen) == ["arm at rest after move(x)", "coroutine cancelled"]
    reasons = {e.path.rsplit("/", 1)[1]: e.reason for e in rec.of(EventKind.CANCELLED)}
    assert reasons == {
        "talk(x)": "disabled: precondition x.go of talk(x) is false",
        "move(x)": "disabled: precondition x.go of move(x) is false",
    }
    assert ex.holders == {}
    ex.close()


def test_full_reevaluation_agrees_with_the_incremental_path(repo):
    prims, _ = make_cell(recognised={"b1"}, steps=3)
    ex, rec = executive(repo, [prims])
    trees = [ex.allocate(f"store(b{i})") for i in range(1, 4)]
    for _ in range(6):
        ex.tick()
    before = {n.path: n.state for t in trees for n in t.nodes()}
    ex.reevaluate()  # nothing was missed: nothing changes
    assert {n.path: n.state for t in trees for n in t.nodes()} == before
    # A write behind the world's back (no change tracking) is seen only by a full pass.
    ex.world.data.setdefault("b3", {})["stored"] = True
    ex.tick()
    assert trees[2].root.state is not S.ACCOMPLISHED
    ex.reevaluate()
    assert trees[2].root.state is S.ACCOMPLISHED and trees[2].id not in ex.trees


def test_finished_trees_are_bounded_but_every_run_reports_all_of_its_own():
    repo = Repository.from_text("schema(ping(X), <>, X.done).")
    ex = Executive(repo, backends=[{"ping": lambda ctx: ctx.world.set(ctx.args[0], "done", True)}],
                   clock=SimClock(), keep_finished=50)
    for i in range(200):
        ex.allocate(f"ping(p{i})")
    result = ex.run(max_ticks=100)
    assert len(result.accomplished) == 200 and result.ok
    assert len(ex.finished_trees) == 50
    assert ex.finished_trees[-1].task == "ping(p199)"
