"""The executive on the wall clock: CPU while primitives sleep, and wake-up latency.

    .venv/bin/python benchmarks/bench_wall_clock.py [--samples 300] [--json OUT.json]

1. CPU: three store-like trees share one arm; each of their 4 motions takes 0.25 s
   of wall time (``yield 0.25``): a 3 s run. CPU seconds of the process per wall
   second, for htnexec and for py_trees 2.x ticked at 100 Hz (``tick()`` then a
   10 ms sleep, what ``BehaviourTree.tick_tock(period_ms=10)`` does).
2. Latency: another thread writes the world key a precondition reads, at a random
   moment; measured from just before the write to the first line of the primitive
   that write enables. py_trees: the same with a condition behaviour reading a flag
   written by the thread, and the action behaviour after it.
"""

from __future__ import annotations

import argparse
import json
import random
import statistics
import sys
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

from htnexec import Executive, Repository, WallClock, primitive  # noqa: E402

TASKS = """
schema(job(X), <
    (m1(X), true), (m2(X), X.m1), (m3(X), X.m2), (m4(X), X.m3)
>, X.m4).
schema(m1(X), <>, X.m1).
schema(m2(X), <>, X.m2).
schema(m3(X), <>, X.m3).
schema(m4(X), <>, X.m4).
schema(react(X), <(start(X), X.go)>, X.started).
schema(start(X), <>, X.started).
"""


def _motion(name: str, seconds: float):
    @primitive(name=name, resources=("arm",))
    def move(ctx):
        yield seconds
        ctx.world.set(ctx.args[0], name, True)

    return move


def cpu_htnexec(seconds: float = 0.25) -> dict[str, float]:
    prims = [_motion(f"m{i}", seconds) for i in range(1, 5)]
    ex = Executive(Repository.from_text(TASKS), backends=[prims], clock=WallClock())
    for k in range(3):
        ex.allocate(f"job(j{k})")
    w0, c0 = time.perf_counter(), time.process_time()
    result = ex.run(timeout=60)
    wall, cpu = time.perf_counter() - w0, time.process_time() - c0
    assert result.ok, result
    return {"wall_s": wall, "cpu_s": cpu, "cpu_percent": 100 * cpu / wall, "ticks": result.ticks}


def cpu_py_trees(wall_s: float) -> dict[str, float]:
    import py_trees

    class Sleeper(py_trees.behaviour.Behaviour):
        def __init__(self, name: str, seconds: float) -> None:
            super().__init__(name)
            self.seconds = seconds
            self.until = 0.0

        def initialise(self) -> None:
            self.until = time.monotonic() + self.seconds

        def update(self) -> py_trees.common.Status:
            if time.monotonic() < self.until:
                return py_trees.common.Status.RUNNING
            return py_trees.common.Status.SUCCESS

    root = py_trees.composites.Sequence("jobs", memory=True, children=[
        Sleeper(f"j{k}m{i}", 0.25) for k in range(3) for i in range(1, 5)
    ])
    tree = py_trees.trees.BehaviourTree(root)
    w0, c0 = time.perf_counter(), time.process_time()
    ticks = 0
    while root.status != py_trees.common.Status.SUCCESS and time.perf_counter() - w0 < 60:
        tree.tick()
        ticks += 1
        time.sleep(0.01)
    wall, cpu = time.perf_counter() - w0, time.process_time() - c0
    return {"wall_s": wall, "cpu_s": cpu, "cpu_percent": 100 * cpu / wall, "ticks": ticks}


def _stats(ms: list[float]) -> dict[str, float]:
    ms = sorted(ms)
    return {"median_ms": statistics.median(ms), "p99_ms": ms[int(0.99 * (len(ms) - 1))],
            "max_ms": ms[-1], "samples": len(ms)}


def latency_htnexec(samples: int, rng: random.Random) -> dict[str, float]:
    started: dict[str, float] = {}

    def start(ctx):
        started[ctx.args[0]] = time.perf_counter()
        ctx.world.set(ctx.args[0], "started", True)

    ex = Executive(Repository.from_text(TASKS), backends=[{"start": start}], clock=WallClock())
    out: list[float] = []
    for k in range(samples):
        box = f"x{k}"
        ex.allocate(f"react({box})")
        delay = rng.uniform(0.002, 0.012)
        wrote: list[float] = []

        def writer(box: str = box, delay: float = delay, wrote: list[float] = wrote) -> None:
            time.sleep(delay)
            wrote.append(time.perf_counter())
            ex.world.set(box, "go", True)

        th = threading.Thread(target=writer)
        th.start()
        result = ex.run(timeout=5, wait_for_world=True)
        th.join()
        assert result.ok, result
        out.append(1000 * (started[box] - wrote[0]))
    return _stats(out)


def latency_py_trees(samples: int, rng: random.Random) -> dict[str, float]:
    import py_trees

    flag = {"go": False}
    started: list[float] = []

    class Go(py_trees.behaviour.Behaviour):
        def update(self) -> py_trees.common.Status:
            return py_trees.common.Status.SUCCESS if flag["go"] else py_trees.common.Status.FAILURE

    class Start(py_trees.behaviour.Behaviour):
        def update(self) -> py_trees.common.Status:
            started.append(time.perf_counter())
            return py_trees.common.Status.SUCCESS

    out: list[float] = []
    for _ in range(samples):
        flag["go"] = False
        started.clear()
        root = py_trees.composites.Sequence("react", memory=False, children=[Go("go"),
                                                                              Start("start")])
        tree = py_trees.trees.BehaviourTree(root)
        wrote: list[float] = []
        delay = rng.uniform(0.002, 0.012)

        def writer(delay: float = delay, wrote: list[float] = wrote) -> None:
            time.sleep(delay)
            wrote.append(time.perf_counter())
            flag["go"] = True

        th = threading.Thread(target=writer)
        th.start()
        while not started:
            tree.tick()
            if not started:
                time.sleep(0.01)
        th.join()
        out.append(1000 * (started[0] - wrote[0]))
    return _stats(out)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=300, help="latency samples per executive")
    ap.add_argument("--seed", type=int, default=0, help="seed of the writers' delays")
    ap.add_argument("--json", metavar="OUT.json", help="also write the figures there")
    args = ap.parse_args()
    ours = cpu_htnexec()
    figures = {
        "cpu": {"htnexec": ours, "py_trees_100hz": cpu_py_trees(ours["wall_s"])},
        "latency": {"htnexec": latency_htnexec(args.samples, random.Random(args.seed)),
                    "py_trees_100hz": latency_py_trees(args.samples, random.Random(args.seed))},
    }
    for what, rows in figures.items():
        for who, f in rows.items():
            shown = ", ".join(f"{k} {v:.3g}" for k, v in f.items())
            print(f"{what:8s} {who:15s} {shown}")
    if args.json:
        Path(args.json).write_text(json.dumps(figures, indent=2) + "\n")


if __name__ == "__main__":
    main()
